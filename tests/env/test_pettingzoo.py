import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test  # noqa: E402

from auvplan.env.kinematics import STRAIGHT_ON  # noqa: E402
from auvplan.env.pettingzoo import ParallelFleetEnv, parallel_env  # noqa: E402
from tests.env.conftest import info_field, make_field, scenario, varied_field  # noqa: E402

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 8.0}],
             "dynamic": [{"lon": [113.0, 113.2], "lat": [17.5, 17.7], "layers": [1, 6], "velocity_kmh": [2.0, 1.0]}]}
STARTS = [[112.5, 18.0, 5], [113.0, 18.6, 3]]


def make_env(field=None, observation="global", **overrides):
    field = make_field(u=0.2) if field is None else field
    return parallel_env(field, scenario(STARTS, currents=True, obstacles=OBSTACLES, **overrides), seed=0, observation=observation)


def test_pettingzoo_parallel_api():
    parallel_api_test(make_env(varied_field(), start_jitter_km=10.0), num_cycles=30)


def test_the_factory_builds_the_adapter_and_refuses_rendering():
    env = make_env()
    assert isinstance(env, ParallelFleetEnv) and env.metadata["name"] == "auvplan_fleet_v0"
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env(make_field(), scenario(STARTS), render_mode="human")


def test_adapter_matches_the_fleet_env():
    env = make_env()
    obs, _ = env.reset(seed=1)
    assert env.agents == ["auv_0", "auv_1"]
    assert np.shares_memory(obs["auv_0"]["observation"]["global"], env.fleet.global_frames)
    rewards = []
    for _ in range(20):
        obs, reward, terminations, truncations, infos = env.step({agent: STRAIGHT_ON for agent in env.agents})
        rewards.append([reward["auv_0"], reward["auv_1"]])
    assert all(terminations.values()) and not any(truncations.values()) and env.agents == []
    assert infos["auv_0"]["distance_km"] >= 0.0
    reference = make_env().fleet
    reference.reset()
    expected = [reference.step(np.full((1, 2), STRAIGHT_ON))[1][0] for _ in range(20)]
    np.testing.assert_allclose(rewards, expected)


def test_the_action_mask_is_the_fleets_in_each_observation():
    env = make_env(region={"lon": [112.0, 113.4]})
    obs, _ = env.reset(seed=0)
    mask = env.fleet.action_mask()[0]
    assert not mask.all()  # the region's east edge is within one move of auv_1
    for i, agent in enumerate(env.agents):
        assert obs[agent]["action_mask"].dtype == np.int8 and env.observation_space(agent).contains(obs[agent])
        np.testing.assert_array_equal(obs[agent]["action_mask"], mask[i])


def test_state_is_the_global_frame_and_every_self_state():
    env = make_env(varied_field())
    with pytest.raises(RuntimeError, match="reset"):
        env.state()
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for frame in range(1, 21):
        masks = {agent: obs[agent]["action_mask"] for agent in env.agents}
        obs, *_ = env.step({agent: int(rng.choice(np.flatnonzero(m))) for agent, m in masks.items()})
        state = env.state()
        assert state.dtype == np.float32 and env.state_space.contains(state)
        n = env.fleet.global_frames[0].size
        np.testing.assert_array_equal(state[:n].reshape(env.fleet.global_frames.shape[1:]), env.fleet.global_frames[frame])
        np.testing.assert_array_equal(state[n:].reshape(2, 7), np.stack([obs[a]["observation"]["self"] for a in env.possible_agents]))


def test_observation_bounds_are_tight():
    field = varied_field()
    space = make_env(field).observation_space("auv_0")["observation"]
    assert space["global"].low[0].min() == pytest.approx(field.temp_rg.min()) and space["global"].high[1].max() == pytest.approx(field.dtemp_rg.max())
    assert all(np.isfinite(box.low).all() and np.isfinite(box.high).all() for box in space.values())


def test_adapter_with_the_info_reward():
    env = ParallelFleetEnv(info_field(), scenario([[112.5, 18.0, 5], [112.5, 18.0, 5]], rewards={"sampling": "info"}), seed=0)
    parallel_api_test(env, num_cycles=5)
    env.reset(seed=0)
    _, reward, _, _, infos = env.step({agent: STRAIGHT_ON for agent in env.agents})
    assert infos["auv_0"]["r_info"] > 0 and infos["auv_1"]["r_info"] < infos["auv_0"]["r_info"]  # same water: shared
    assert reward["auv_0"] == pytest.approx(infos["auv_0"]["r_info"] + infos["auv_0"]["r_collab"])


@pytest.mark.parametrize("view", ["local", "summary"])
def test_the_small_observations_leave_the_field_to_the_state(view):
    field = varied_field()
    parallel_api_test(parallel_env(field, scenario(STARTS, currents=True, obstacles=OBSTACLES), seed=0, observation=view), num_cycles=25)
    small, full = make_env(field, observation=view), make_env(field)
    obs, _ = small.reset(seed=0)
    expected, _ = full.reset(seed=0)
    for _ in range(3):
        for agent in small.agents:
            mine, theirs = obs[agent]["observation"], expected[agent]["observation"]
            assert set(mine) == {"frame", "local", "self"} | ({"summary"} if view == "summary" else set())
            np.testing.assert_array_equal(small.fleet.global_frames[mine["frame"]], theirs["global"])  # the frame by index
            np.testing.assert_array_equal(mine["local"], theirs["local"])
            assert sum(np.size(value) for value in mine.values()) == (383 if view == "local" else 575)
        np.testing.assert_array_equal(small.state(), full.state())
        obs, *_ = small.step({agent: STRAIGHT_ON for agent in small.agents})
        expected, *_ = full.step({agent: STRAIGHT_ON for agent in full.agents})
    with pytest.raises(ValueError, match="observation: 'all' is not one of global, local, summary"):
        make_env(field, observation="all")
