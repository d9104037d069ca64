"""r_info: the first sample is the serial update's (and, unlocalised, the Kalman filter's) reduction; repeats and distant
samples behave as promised; the compiled conditioning is the plain serial update."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from auvplan.da.localize import gaspari_cohn
from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.env.grid import FieldGrid
from auvplan.env.info import InfoSettings, InfoTables, SampleMemory, first_sample_gain, info_variables, reduced_anomalies
from auvplan.errors import ConfigError
from auvplan.geo import KM_PER_DEG
from tests.env.conftest import info_field, make_field, scenario

T, L, H, W, N = 3, 3, 4, 5, 6
LON, LAT, DEPTH = 112.0 + 0.1 * np.arange(W), 17.0 + 0.1 * np.arange(H), np.array([0.0, 10.0, 50.0])
R = 0.1**2


@pytest.fixture
def members() -> np.ndarray:
    """Six members of a correlated Gaussian field ``(N, T, L, H, W)``."""
    rng = np.random.default_rng(0)
    base = rng.normal(size=(N, 1, L, H, W)) + 0.5 * rng.normal(size=(N, T, L, H, W))
    return 20.0 + base.cumsum(axis=3)


def exact_reduction(members, k, cell, box) -> float:
    """Kalman reduction of the error variance summed over frames ≥ k and the cells of ``box`` (a boolean (L, H, W))."""
    X = members.reshape(N, -1)
    P = np.cov(X, rowvar=False)
    flat = np.ravel_multi_index((k, *cell), (T, L, H, W))
    target = np.zeros((T, L, H, W), bool)
    target[k:] = box
    return float(np.sum(P[target.ravel(), flat] ** 2) / (P[flat, flat] + R))


def memory_for(anomaly, radius_km=1e4, radius_m=1e4, gain=None) -> SampleMemory:
    field = xr.Dataset(coords={"lon": LON, "lat": LAT, "depth": DEPTH})
    gain = first_sample_gain(anomaly, LON, LAT, DEPTH, InfoSettings(radius_km, radius_m)) if gain is None else gain
    return SampleMemory(InfoTables(anomaly, gain, radius_km, radius_m, R), FieldGrid.from_field(field), 1, 8)


def test_anomalies_keep_the_ensemble_covariance(members):
    a = reduced_anomalies(members, N - 1).reshape(-1, N - 1)
    np.testing.assert_allclose(a @ a.T, np.cov(members.reshape(N, -1), rowvar=False), rtol=1e-4, atol=1e-4)


def test_first_sample_reward_is_the_exact_kalman_reduction(members):
    """Linear-Gaussian prior (the ensemble's covariance), one observation of error R: everything in the box and frames ≥ k."""
    anomaly = reduced_anomalies(members, N - 1)
    gain = first_sample_gain(anomaly, LON, LAT, DEPTH, InfoSettings(1e4, 1e4))
    for k, cell in ((0, (1, 2, 3)), (1, (0, 0, 0)), (2, (2, 3, 4))):
        assert gain[k][cell] == pytest.approx(exact_reduction(members, k, cell, np.ones((L, H, W), bool)), rel=1e-4)
    memory = memory_for(anomaly)
    where, a, index = memory.locate(np.array([[[3.0, 2.0, 1.0]]]), 1)  # x, y, z = lon 3, lat 2, layer 1
    assert memory.reward(where, a, index)[0, 0] == pytest.approx(exact_reduction(members, 1, (1, 2, 3), np.ones((L, H, W), bool)), rel=1e-4)


def taper_of(cell, radius_km, radius_m) -> np.ndarray:
    """``(L, H, W)``: the filters' taper between ``cell`` (z, y, x) and every cell, east–west at the mean latitude."""
    z, y, x = cell
    north = (LAT[:, None] - LAT[y]) * KM_PER_DEG
    east = (LON[None, :] - LON[x]) * KM_PER_DEG * np.cos(np.deg2rad(0.5 * (LAT[:, None] + LAT[y])))
    return gaspari_cohn(DEPTH - DEPTH[z], radius_m)[:, None, None] * gaspari_cohn(np.hypot(east, north), radius_km)[None]


def test_a_first_sample_earns_the_serial_updates_localised_drop(members):
    """Radii of ~2 cells and 40 m: ``Σ_{t ≥ k} Σ_g ρ cov² / (ρ σ̄² + R) · (σ̄² + R) / (σ² + R)``, and, where the cell's prior
    variance is the same in every frame (σ̄² = σ²), exactly the serial update's drop ``Σ ρ cov² / (ρ σ² + R)``."""
    anomaly = reduced_anomalies(members, N - 1).astype(np.float64)
    gain = first_sample_gain(anomaly.astype(np.float32), LON, LAT, DEPTH, InfoSettings(25.0, 40.0))
    for k, cell in ((0, (1, 2, 3)), (1, (0, 0, 0)), (2, (2, 3, 4))):
        a = anomaly[(k, *cell)]
        rho = taper_of(cell, 25.0, 40.0)
        sbar, s2 = np.mean([anomaly[(t, *cell)] @ anomaly[(t, *cell)] for t in range(T)]), a @ a
        cov2 = (anomaly[k:] @ a) ** 2
        expected = np.sum(rho * cov2 / (rho * sbar + R)) * (sbar + R) / (s2 + R)
        assert gain[(k, *cell)] == pytest.approx(expected, rel=1e-4)
        assert 0 < rho[cell] and np.any(rho == 0)  # the support is local
    steady = np.repeat(anomaly[:1], T, axis=0).astype(np.float32)
    gain = first_sample_gain(steady, LON, LAT, DEPTH, InfoSettings(25.0, 40.0))
    tables = InfoTables(steady, gain, 25.0, 40.0, R)
    serial = SerialEnsemble.from_tables(tables, LON, LAT, DEPTH, np.ones((L, H, W), bool))
    for k, cell in ((0, (1, 2, 3)), (2, (0, 1, 1))):
        assert gain[(k, *cell)] == pytest.approx(serial.variance_drop(np.array([cell]), k)[0], rel=1e-4)


def test_repeat_sample_earns_at_most_R_over_sigma2_plus_R(members):
    anomaly = reduced_anomalies(members, N - 1)
    memory = memory_for(anomaly)
    where, a, index = memory.locate(np.array([[[1.0, 1.0, 0.0]]]), 0)
    first = memory.reward(where, a, index)[0, 0]
    memory.add(where[:, 0], a[:, 0])
    second = memory.reward(where, a, index)[0, 0]
    sigma2 = float(a[0, 0] @ a[0, 0])
    assert 0 < second <= R / (sigma2 + R) * first
    assert second == pytest.approx(R / (2 * sigma2 + R) * first, rel=1e-3)  # the exact Kalman ratio of a repeat


def test_samples_beyond_the_radius_add_up_and_within_it_follow_the_serial_update(members):
    anomaly = reduced_anomalies(members, N - 1)
    memory = memory_for(anomaly, radius_km=15.0, radius_m=1e4)  # one cell (~11 km) reaches, three do not
    here = memory.locate(np.array([[[0.0, 0.0, 0.0]]]), 0)
    there = memory.locate(np.array([[[3.0, 3.0, 0.0]]]), 0)
    alone = [memory.reward(*s)[0, 0] for s in (here, there)]
    memory.add(here[0][:, 0], here[1][:, 0])
    assert memory.reward(*there)[0, 0] == pytest.approx(alone[1], rel=1e-9)
    # within the radius the earlier sample changes the reward as it changes the serial update's drop (here it raises
    # both: the neighbour explains part of the point's variance that is unrelated to its support)
    for radius_km in (25.0, 40.0):
        wide = memory_for(anomaly, radius_km=radius_km, radius_m=1e4)
        serial = SerialEnsemble.from_tables(wide.tables, LON, LAT, DEPTH, np.ones((L, H, W), bool))
        near = wide.locate(np.array([[[1.0, 0.0, 0.0]]]), 0)
        alone, serial_alone = wide.reward(*near)[0, 0], serial.variance_drop(np.array([[0, 0, 1]]), 0)[0]
        wide.add(*(x[:, 0] for x in wide.locate(np.array([[[0.0, 0.0, 0.0]]]), 0)[:2]))
        serial.assimilate(np.array([0, 0, 0]), 0)
        after, serial_after = wide.reward(*near)[0, 0], serial.variance_drop(np.array([[0, 0, 1]]), 0)[0]
        assert after == pytest.approx(serial_after, rel=0.05) and alone == pytest.approx(serial_alone, rel=0.05)
        assert after / alone == pytest.approx(serial_after / serial_alone, abs=0.01) and abs(after / alone - 1) > 0.02


def test_fleet_shares_the_value_of_one_place():
    field = info_field()
    env = FleetEnv(field, scenario([[113.0, 18.0, 3], [113.0, 18.0, 3]], rewards={"sampling": "info"}), n_envs=2)
    env.reset()
    _, reward, _, _, info = env.step(np.full((2, 2), 40))
    assert np.all(info["r_info"][:, 0] > 0)
    assert np.all(info["r_info"][:, 1] < 0.2 * info["r_info"][:, 0])  # the second AUV samples the same water
    np.testing.assert_allclose(reward, (1 + info["r_cur"]) * info["r_info"] + info["r_collab"] + info["r_obst"] + info["r_range"])


def test_mixed_sampling_weights_both_terms():
    field = info_field()
    env = FleetEnv(field, scenario([[113.0, 18.0, 3]], rewards={"sampling": "0.25 gradient + 2 info"}), n_envs=1)
    env.reset()
    _, reward, _, _, info = env.step(np.full((1, 1), 40))
    np.testing.assert_allclose(reward, (1 + info["r_cur"]) * (0.25 * info["r_grad"] + 2 * info["r_info"]) + info["r_collab"])


def test_info_sampling_needs_ensemble_tables():
    with pytest.raises(ConfigError, match="rewards.sampling: 'info' needs the ensemble tables"):
        FleetEnv(make_field(), scenario([[113.0, 18.0, 3]], rewards={"sampling": "info"}))


def test_info_variables_reject_a_bad_ensemble():
    from auvplan.errors import InputError

    field = make_field()
    members = xr.DataArray(np.zeros((1,) + field.temp.shape), dims=("member",) + field.temp.dims, coords={d: field[d] for d in field.temp.dims})
    with pytest.raises(InputError, match="at least 2"):
        info_variables(members, field)
    two = xr.concat([members, members], "member")
    with pytest.raises(InputError, match="lon grid"):
        info_variables(two.assign_coords(lon=two.lon + 0.05), field)
    with pytest.raises(InputError, match="no frame at 11"):
        info_variables(two.isel(time=slice(0, 10)), field)


def test_info_settings_follow_the_validation_convention():
    from auvplan.schema import validated
    from auvplan.steps.prep import PrepOptions

    assert InfoSettings().problems() == []
    assert InfoSettings(obs_error=0.0, modes=0).problems() == ["obs_error: must be a positive number, got 0.0", "modes: must be at least 1, got 0"]
    with pytest.raises(ConfigError, match=r"^prep options: info.localization_km: must be a positive number, got nan$"):
        validated(PrepOptions(info=InfoSettings(localization_km=float("nan"))), "prep options")


def test_fleet_scored_at_once_equals_auv_by_auv():
    """``sample_info`` scores the whole fleet in one pass (AUV i seeing the memory up to AUV i − 1 of the frame):
    the same rewards as adding and scoring one AUV after another, over an episode of random moves."""
    field = info_field()
    starts = [[113.0 + 0.05 * i, 18.0 + 0.03 * i, 2 + i % 2] for i in range(4)]
    env = FleetEnv(field, scenario(starts, rewards={"sampling": "info"}), n_envs=3)
    twin = FleetEnv(field, scenario(starts, rewards={"sampling": "info"}), n_envs=3)
    env.reset(), twin.reset()
    rng = np.random.default_rng(1)
    for _ in range(6):
        actions = rng.integers(0, 81, (3, 4))
        _, _, _, _, info = env.step(actions)
        move = twin.transition(twin.pos, twin.heading, actions, twin.t)
        one_by_one = []
        for i in range(4):
            where, anomaly, index = twin.memory.locate(move["pos"][:, i : i + 1], twin.t + 1)
            one_by_one.append(twin.memory.reward(where, anomaly, index)[:, 0] * twin.info_scale)
            twin.memory.add(where[:, 0], anomaly[:, 0])
        twin.step(actions)
        twin.memory.count -= 4  # the step recorded the same samples again
        np.testing.assert_allclose(info["r_info"], np.stack(one_by_one, axis=1), rtol=1e-6, atol=1e-9)
        assert np.any(info["r_info"][:, 1:] != info["r_info"][:, :1])


def plain_serial(a, past_where, past_post, where, max_local):
    """The serial square-root updates of the (up to ``max_local``, largest taper, earlier first on ties) earlier samples at a
    point, in time order: ``x = a Π`` and ``y = x Πᵀ``, written out in numpy."""
    dist = np.hypot((where[0] - past_where[:, 0]) * where[3], where[1] - past_where[:, 1])
    rho = gaspari_cohn(dist, 1.0) * gaspari_cohn(where[2] - past_where[:, 2], 1.0)
    near = sorted(sorted((j for j in range(len(rho)) if rho[j] > 0), key=lambda j: (-rho[j], j))[:max_local])
    x, steps = a.copy(), []
    for j in near:
        u = past_post[j]
        r = R / rho[j]
        beta = 1.0 / (1.0 + np.sqrt(r / (u @ u + r))) / (u @ u + r)
        x = x - beta * (x @ u) * u
        steps.append((beta, u))
    y = x.copy()
    for beta, u in steps[::-1]:
        y = y - beta * (y @ u) * u
    return x, y, len(rho[rho > 0]) > max_local


def test_conditioning_is_the_serial_update_of_the_most_tapered_samples():
    """The compiled conditioning equals the serial update written out in numpy on the (up to MAX_LOCAL) earlier samples
    with the largest taper, each point seeing only the first ``seen`` samples; and, unlocalised, ``y = a P`` with ``P``
    the Kalman posterior covariance in mode space."""
    from auvplan.env.info import MAX_LOCAL

    rng = np.random.default_rng(3)
    E, M, B, K = 2, 14, 6, 5
    memory = SampleMemory(InfoTables(np.zeros((1, 1, 1, 1, K), np.float32), np.zeros((1, 1, 1, 1)), 1.0, 1.0, R), None, E, M)
    memory.where[:] = np.concatenate([rng.uniform(-0.6, 0.6, (E, M, 3)), rng.uniform(0.8, 1.0, (E, M, 1))], -1)
    memory.post[:] = rng.normal(size=(E, M, K))
    memory.count = M
    where = np.concatenate([rng.uniform(-0.3, 0.3, (E, B, 3)), rng.uniform(0.8, 1.0, (E, B, 1))], -1).astype(np.float32)
    anomaly = rng.normal(size=(E, B, K)).astype(np.float32)
    seen = np.array([0, 3, 9, 14, 14, 11])
    x, y = memory.conditioned(where, anomaly, seen)
    crowded = 0
    for e in range(E):
        for b in range(B):
            past = memory.where[e, : seen[b]].astype(float), memory.post[e, : seen[b]].astype(float)
            ex, ey, full = plain_serial(anomaly[e, b].astype(float), *past, where[e, b].astype(float), MAX_LOCAL)
            np.testing.assert_allclose(x[e, b], ex, rtol=1e-5, atol=1e-6)
            np.testing.assert_allclose(y[e, b], ey, rtol=1e-5, atol=1e-6)
            crowded += full
    np.testing.assert_allclose(x[0, 0], anomaly[0, 0], rtol=1e-6)  # seeing nothing: the prior
    assert crowded > 0  # some supports hold more than MAX_LOCAL samples: the most tapered are chosen
    # unlocalised: samples added in turn keep their serial anomalies, and y is a P with P = I − Aᵀ (A Aᵀ + R)⁻¹ A
    prior = rng.normal(size=(1, 4, K)).astype(np.float32)
    far = SampleMemory(InfoTables(np.zeros((1, 1, 1, 1, K), np.float32), np.zeros((1, 1, 1, 1)), 1e6, 1e6, R), None, 1, 4)
    far.add(np.zeros((1, 3, 4), np.float32) + [0, 0, 0, 1], prior[:, :3])
    _, y = far.conditioned(np.array([[[0, 0, 0, 1]]], np.float32), prior[:, 3:])
    A = prior[0, :3].astype(float)
    P = np.eye(K) - A.T @ np.linalg.solve(A @ A.T + R * np.eye(3), A)
    np.testing.assert_allclose(y[0, 0], prior[0, 3] @ P, rtol=1e-4, atol=1e-6)
