import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test  # noqa: E402

from auvplan.env.kinematics import STRAIGHT_ON  # noqa: E402
from auvplan.env.pettingzoo import ParallelFleetEnv  # noqa: E402
from tests.env.conftest import make_field, scenario  # noqa: E402

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 8.0}],
             "dynamic": [{"lon": [113.0, 113.2], "lat": [17.5, 17.7], "layers": [1, 6], "velocity_kmh": [2.0, 1.0]}]}


def make_env():
    return ParallelFleetEnv(make_field(u=0.2), scenario([[112.5, 18.0, 5], [113.0, 18.6, 3]], currents=True, obstacles=OBSTACLES), seed=0)


def test_pettingzoo_parallel_api():
    parallel_api_test(make_env(), num_cycles=30)


def test_adapter_matches_the_fleet_env():
    env = make_env()
    obs, _ = env.reset(seed=1)
    assert env.agents == ["auv_0", "auv_1"]
    assert obs["auv_1"]["global"] is not None and np.shares_memory(obs["auv_0"]["global"], env.fleet.global_frames)
    rewards = []
    for _ in range(20):
        obs, reward, terminations, truncations, infos = env.step({agent: STRAIGHT_ON for agent in env.agents})
        rewards.append([reward["auv_0"], reward["auv_1"]])
    assert all(terminations.values()) and env.agents == []
    assert infos["auv_0"]["distance_km"] >= 0.0
    reference = make_env().fleet
    reference.reset()
    expected = [reference.step(np.full((1, 2), STRAIGHT_ON))[1][0] for _ in range(20)]
    np.testing.assert_allclose(rewards, expected)


def test_adapter_with_the_info_reward():
    from tests.env.conftest import info_field

    env = ParallelFleetEnv(info_field(), scenario([[112.5, 18.0, 5], [112.5, 18.0, 5]], rewards={"sampling": "info"}), seed=0)
    parallel_api_test(env, num_cycles=5)
    env.reset(seed=0)
    _, reward, _, _, infos = env.step({agent: STRAIGHT_ON for agent in env.agents})
    assert infos["auv_0"]["r_info"] > 0 and infos["auv_1"]["r_info"] < infos["auv_0"]["r_info"]  # same water: shared
    assert reward["auv_0"] == pytest.approx(infos["auv_0"]["r_info"] + infos["auv_0"]["r_collab"])
