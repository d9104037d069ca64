import numpy as np
import pytest

from auvplan.env import FleetEnv
from auvplan.planners import BASELINES, Rollout, rollout
from auvplan.planners.greedy import GreedyPlanner
from auvplan.planners.info_greedy import InfoGreedyPlanner, cells_of, serial_ensembles
from auvplan.planners.lawnmower import LawnmowerPlanner
from auvplan.planners.metrics import path_metrics
from auvplan.planners.random import RandomPlanner
from tests.env.conftest import N_LAYER, make_field, scenario, with_ensemble

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 12.0}],
             "cuboids": [{"lon": [112.9, 113.0], "lat": [17.4, 17.8], "layers": [1, 10]}],
             "dynamic": [{"lon": [114.0, 114.2], "lat": [18.3, 18.5], "layers": [1, 10], "velocity_kmh": [-4.0, 0.0]}]}


def island_field(grad=None):
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[:, 8:11, 18:21] = False  # an island
    mask[7:, :, :6] = False  # shallow in the west
    field = make_field(u=0.15, v=-0.05, mask=mask)
    if grad is not None:
        field["dtemp_rg"].values[:] = np.where(mask, grad, np.nan)[None]
    return field


def fleet(**overrides):
    starts = [[112.6, 17.3, 4], [112.6, 18.2, 5], [112.6, 18.8, 3]]
    return scenario(starts, currents=True, obstacles=OBSTACLES, **overrides)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_planners_respect_kinematics_and_never_enter_obstacles(name):
    env = FleetEnv(with_ensemble(island_field()), fleet())
    result = rollout(env, BASELINES[name](seed=1))
    track = result.track
    assert track["lon"].shape == (3, 21) and (track["action"][:, 1:] >= 0).all()
    pos = env.grid.to_index(track["lon"], track["lat"], track["layer"])  # [3, 21, 3]
    for step in range(21):
        assert not env.obstacles.occupied(pos[:, step], step * env.dt_h).any(), f"in an obstacle at step {step}"
    # each move is either blocked (stays put) or at most speed·Δt plus the current
    step_km = env.grid.km_between(pos[:, 1:], pos[:, :-1])
    blocked = (track["collided"][:, 1:] > 0) | (track["out_of_range"][:, 1:] > 0)
    assert np.all(step_km[blocked] < 1e-9)
    # (km_between measures east-west at the mid-latitude, the move at the start latitude: ~0.01 km apart)
    assert np.all(step_km[~blocked] <= (42.0 + np.hypot(0.15, 0.05) * 3.6 * 6) * 1.001)
    np.testing.assert_allclose(track["distance_km"][:, 1:], np.where(blocked, 0.0, step_km), rtol=1e-3, atol=1e-9)


def test_greedy_beats_random_on_the_demo_field(scs_field_small):
    env = FleetEnv(scs_field_small[0], scs_field_small[1])
    greedy = np.nansum(rollout(env, GreedyPlanner()).track["reward"])
    randoms = [np.nansum(rollout(env, RandomPlanner(seed)).track["reward"]) for seed in range(5)]
    assert greedy >= max(randoms)


def test_greedy_takes_the_best_immediate_reward():
    grad = np.full((N_LAYER, 20, 30), -2.5)
    grad[:, 14:, :] = 3.5  # north is rewarding
    env = FleetEnv(island_field(grad), scenario([[113.0, 18.0, 5]], currents=False))
    env.reset()
    rewards = env.candidate_rewards()[0, 0]
    action = GreedyPlanner().act(env, env.observe())[0, 0]
    assert rewards[action] == rewards.max()
    _, reward, *_ = env.step(np.array([[action]]))
    assert reward[0, 0] == pytest.approx(rewards.max())  # with one AUV, the preview is exact


def test_info_greedy_on_the_reward_takes_the_best_sample_in_turn():
    env = FleetEnv(with_ensemble(island_field()), scenario([[113.0, 18.0, 5], [113.0, 18.0, 5]], currents=False))
    env.reset()
    planner = InfoGreedyPlanner(score="reward")
    planner.reset(env)
    actions = planner.act(env, env.observe())[0]
    assert actions[0] != actions[1]  # the second AUV does not take the water the first one samples
    before = env.memory.count
    alone = env.candidate_rewards({"gradient": 0.0, "info": 1.0})[0]
    assert env.memory.count == before  # previews leave the memory as it was
    assert actions[0] == alone[0].argmax()  # AUV 0 is conditioned on the past only, as in the simultaneous preview
    arrival = env.transition(env.pos[:, :1], env.heading[:, :1], actions[None, :1], env.t)["pos"]
    expected = env.memory.reward(*env.memory.locate(arrival, 1))[0, 0] * env.info_scale
    *_, info = env.step(actions[None])
    assert info["r_info"][0, 0] == pytest.approx(expected) and expected > 0


def test_info_greedy_on_the_serial_score_takes_the_largest_variance_drop_in_turn():
    env = FleetEnv(with_ensemble(island_field()), scenario([[113.0, 18.0, 5], [113.0, 18.0, 5]], currents=False))
    env.reset()
    planner = InfoGreedyPlanner(score="serial")
    planner.reset(env)
    state = serial_ensembles(env)[0]  # the same prior, the starts assimilated
    actions = planner.act(env, env.observe())[0]
    arrival = cells_of(env, env.transition(env.pos[:, :, None], env.heading[..., None], np.arange(81), env.t)["pos"])[0]
    first = state.variance_drop(arrival[0], 1)
    assert first[actions[0]] == pytest.approx(first.max()) and first.max() > 0
    state.assimilate(arrival[0, actions[0]], 1)
    second = state.variance_drop(arrival[1], 1)
    assert second[actions[1]] == pytest.approx(second.max())
    assert second[actions[0]] < first[actions[0]]  # the first AUV's sample is worth less once it is taken
    state.assimilate(arrival[1, actions[1]], 1)
    assert np.allclose(planner._states[0].anomaly, state.anomaly)  # the planner assimilated both samples


def test_info_greedy_s_score_is_chosen_on_the_command_line(tmp_path):
    import json

    import xarray as xr
    from typer.testing import CliRunner

    from auvplan.cli import app

    field, yaml = tmp_path / "field.nc", tmp_path / "fleet.yaml"
    with_ensemble(island_field()).to_netcdf(field)
    yaml.write_text("currents: false\nsteps: 4\nfleet:\n  starts: [[113.0, 18.0, 5], [113.2, 18.1, 5]]\n")
    base = ["plan", "--field", str(field), "--scenario", str(yaml), "--planner", "info-greedy"]
    actions = {}
    for score in ("serial", "reward"):
        out = tmp_path / f"{score}.nc"
        result = CliRunner().invoke(app, base + ["--score", score, "-o", str(out)])
        assert result.exit_code == 0, result.output
        with xr.open_dataset(out) as paths:
            assert paths.attrs["planner"] == "info-greedy" and json.loads(paths.attrs["auvplan_options"])["score"] == score
            actions[score] = paths.action.values
    env = FleetEnv(with_ensemble(island_field()), scenario([[113.0, 18.0, 5], [113.2, 18.1, 5]], currents=False, steps=4))
    assert (rollout(env, InfoGreedyPlanner()).track["action"] == actions["serial"]).all()  # the default
    assert (rollout(env, InfoGreedyPlanner(score="reward")).track["action"] == actions["reward"]).all()
    bad = CliRunner().invoke(app, base + ["--score", "exact", "-o", str(tmp_path / "bad.nc")])
    assert bad.exit_code == 2 and "--score" in bad.output and not (tmp_path / "bad.nc").exists()
    other = CliRunner().invoke(app, ["plan", "--field", str(field), "--scenario", str(yaml), "--planner", "greedy", "--score", "serial",
                                     "-o", str(tmp_path / "other.nc")])
    assert other.exit_code == 2 and "--score: not an option of --planner greedy" in other.output


def test_info_greedy_needs_the_ensemble_tables():
    from auvplan.errors import ConfigError

    env = FleetEnv(island_field(), fleet())
    env.reset()
    with pytest.raises(ConfigError, match="--ensemble"):
        InfoGreedyPlanner().reset(env)


def test_lawnmower_covers_the_region():
    env = FleetEnv(make_field(), scenario([[112.2, 17.3, 4], [112.2, 18.3, 5]]))
    result = rollout(env, LawnmowerPlanner())
    lon, lat = result.track["lon"], result.track["lat"]
    span = lambda values, lo, hi: (values.max() - values.min()) / (hi - lo)  # noqa: E731
    assert span(lon, 112.0, 114.9) > 0.8 and span(lat, 17.0, 18.9) > 0.6
    assert np.median(lat[0]) < 17.95 < np.median(lat[1])  # the lanes are split between the AUVs
    assert result.track["collided"].sum() == 0


def test_metrics_equal_a_hand_computation():
    track = {
        key: np.zeros((2, 3))
        for key in ("lon", "lat", "depth", "layer", "heading", "r_grad", "r_collab", "r_cur", "r_obst", "r_range", "ground_speed_kmh")
    }
    track["reward"] = np.array([[np.nan, 4.0, 6.0], [np.nan, -10.0, 8.0]])
    track["distance_km"] = np.array([[0.0, 42.0, 45.0], [0.0, 0.0, 40.0]])
    track["collided"] = np.array([[0, 0, 0], [0, 1, 0]])
    track["out_of_range"] = np.zeros((2, 3))
    track["action"] = np.array([[-1, 40, 40], [-1, 40, 40]])
    metrics = path_metrics(Rollout("hand", track, np.arange(3), compute_seconds=0.5), dt_h=6.0)
    assert metrics["auv_0"] == pytest.approx({"reward": 10.0, "travel_length_km": 87.0, "avg_speed_kmh": 87 / 12, "travel_time_h": 12.0,
                                              "reward_per_hour": 10 / 12, "computation_time_s": 0.25})
    assert metrics["auv_1"]["travel_time_h"] == 6.0 and metrics["auv_1"]["avg_speed_kmh"] == pytest.approx(40 / 6)
    assert metrics["fleet"] == pytest.approx({"reward": 8.0, "travel_length_km": 63.5, "avg_speed_kmh": 127 / 18, "travel_time_h": 9.0,
                                              "reward_per_hour": 8 / 9, "computation_time_s": 0.5})


def test_random_planner_is_seeded():
    env = FleetEnv(make_field(), scenario([[113.0, 18.0, 5]]))
    a, b, c = (rollout(env, RandomPlanner(seed)).track["action"] for seed in (3, 3, 4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
