"""r_info: the first sample is the exact Kalman reduction; repeats and distant samples behave as promised."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from auvplan.env import FleetEnv
from auvplan.env.grid import FieldGrid
from auvplan.env.info import InfoSettings, InfoTables, SampleMemory, box_sum, first_sample_gain, info_variables, reduced_anomalies
from auvplan.errors import ConfigError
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


def test_the_box_is_the_localisation(members):
    """Radii of one cell (~11 km) and 10 m: the box is the cell's neighbours; beyond it nothing is informed."""
    anomaly = reduced_anomalies(members, N - 1)
    gain = first_sample_gain(anomaly, LON, LAT, DEPTH, InfoSettings(12.0, 10.0))
    box = np.zeros((L, H, W), bool)
    box[0:2, 1:4, 2:5] = True  # layers 0 m and 10 m; lat 1..3, lon 2..4 around (1, 2, 3)
    assert gain[0][1, 2, 3] == pytest.approx(exact_reduction(members, 0, (1, 2, 3), box), rel=1e-4)
    ones = box_sum(np.ones((L, H, W)), LON, LAT, DEPTH, 12.0, 10.0)
    assert ones[1, 2, 3] == box.sum() and ones[2, 0, 0] == 1 * 2 * 2  # 50 m is alone; a corner has 2 × 2 columns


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


def test_samples_beyond_the_radius_add_up(members):
    anomaly = reduced_anomalies(members, N - 1)
    memory = memory_for(anomaly, radius_km=15.0, radius_m=1e4)  # one cell (~11 km) reaches, three do not
    here = memory.locate(np.array([[[0.0, 0.0, 0.0]]]), 0)
    there = memory.locate(np.array([[[3.0, 3.0, 0.0]]]), 0)
    alone = [memory.reward(*s)[0, 0] for s in (here, there)]
    memory.add(here[0][:, 0], here[1][:, 0])
    assert memory.reward(*there)[0, 0] == pytest.approx(alone[1], rel=1e-9)
    near = memory.locate(np.array([[[1.0, 0.0, 0.0]]]), 0)
    assert memory.reward(*near)[0, 0] < memory_for(anomaly, 15.0, 1e4).reward(*near)[0, 0]  # within the radius: shared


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


def test_posterior_variance_conditions_on_the_nearest_samples_in_the_box():
    """The compiled posterior variance equals a plain dense solve on the (up to MAX_LOCAL) nearest earlier samples in
    each point's box, each point seeing only the first ``seen`` samples."""
    from auvplan.env.info import MAX_LOCAL

    rng = np.random.default_rng(3)
    E, M, B, K = 2, 14, 6, 5
    memory = SampleMemory(InfoTables(np.zeros((1, 1, 1, 1, K), np.float32), np.zeros((1, 1, 1, 1)), 1.0, 1.0, R), None, E, M)
    memory.add(np.concatenate([rng.uniform(-1.2, 1.2, (E, M, 3)), rng.uniform(0.8, 1.0, (E, M, 1))], -1).astype(np.float32),
               rng.normal(size=(E, M, K)).astype(np.float32))
    where = np.concatenate([rng.uniform(-0.5, 0.5, (E, B, 3)), rng.uniform(0.8, 1.0, (E, B, 1))], -1).astype(np.float32)
    anomaly = rng.normal(size=(E, B, K)).astype(np.float32)
    seen = np.array([0, 3, 9, 14, 14, 11])
    got = memory.posterior_variance(where, anomaly, seen)
    crowded = 0
    for e in range(E):
        for b in range(B):
            x, past = where[e, b].astype(float), memory.where[e, : seen[b]].astype(float)
            reach = np.maximum.reduce([np.abs(x[0] - past[:, 0]) * x[3], np.abs(x[1] - past[:, 1]), np.abs(x[2] - past[:, 2])])
            inside = [j for j in np.argsort(reach, kind="stable") if reach[j] <= 1.0 + 1e-6]
            near, crowded = inside[:MAX_LOCAL], crowded + (len(inside) > MAX_LOCAL)
            a, A = anomaly[e, b].astype(float), memory.anomaly[e, near].astype(float)
            expected = a @ a - (A @ a) @ np.linalg.solve(A @ A.T + R * np.eye(len(near)), A @ a) if near else a @ a
            np.testing.assert_allclose(got[e, b], max(expected, 0.0), rtol=1e-5, atol=1e-7)
    assert got[0, 0] == pytest.approx(float(anomaly[0, 0] @ anomaly[0, 0]), rel=1e-6)  # seeing nothing: the prior
    assert crowded > 0  # some boxes hold more than MAX_LOCAL samples: the nearest are chosen
