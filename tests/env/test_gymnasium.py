import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from auvplan.env import FleetEnv
from auvplan.env.gymnasium import JointFleetEnv
from tests.env.conftest import make_field, scenario, varied_field

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 8.0}],
             "dynamic": [{"lon": [113.0, 113.2], "lat": [17.5, 17.7], "layers": [1, 6], "velocity_kmh": [2.0, 1.0]}]}
STARTS = [[112.5, 18.0, 5], [113.0, 18.6, 3]]


def fleet_scenario(**overrides):
    return scenario(STARTS, currents=True, obstacles=OBSTACLES, **overrides)


def test_gymnasium_env_checker():
    check_env(JointFleetEnv(varied_field(), fleet_scenario(start_jitter_km=10.0)), skip_render_check=True)


def test_the_wrapper_is_one_fleet_env_with_the_fleet_reward():
    env = JointFleetEnv(make_field(u=0.2), fleet_scenario(start_jitter_km=10.0))
    reference = FleetEnv(make_field(u=0.2), fleet_scenario(start_jitter_km=10.0), seed=3)
    obs, _ = env.reset(seed=3)
    expected, _ = reference.reset()
    np.testing.assert_array_equal(obs["self"], expected["self"][0])  # the start jitter comes from the seed
    env.action_space.seed(0)
    for _ in range(20):
        action = env.action_space.sample(mask=tuple(env.action_masks().reshape(2, -1).astype(np.int8)))
        np.testing.assert_array_equal(env.action_masks(), reference.action_mask().ravel())
        obs, reward, terminated, truncated, info = env.step(action)
        expected, rewards, *_ = reference.step(action[None])
        np.testing.assert_array_equal(obs["local"], expected["local"][0])
        assert reward == pytest.approx(rewards.sum()) and info["rewards"].tolist() == rewards[0].tolist()
    assert terminated and not truncated and info["lon"].shape == (2,)


def test_the_environment_takes_an_opened_field_and_reads_no_file(tmp_path):
    with pytest.raises(TypeError, match=r"field: expected an opened field .*auvplan.loaders.load_field.*got PosixPath"):
        JointFleetEnv(tmp_path / "field.nc", scenario(STARTS))


def test_render_mode_is_refused():
    with pytest.raises(ValueError, match="render_mode"):
        JointFleetEnv(make_field(), scenario(STARTS), render_mode="human")


def test_stable_baselines3_ppo_learns_through_the_wrapper(tmp_path, monkeypatch):
    sb3 = pytest.importorskip("stable_baselines3")
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))  # SB3's logger makes a folder there (by default in /tmp)
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from auvplan.agents.trainer import torch_threads

    env = JointFleetEnv(varied_field(), fleet_scenario())
    with torch_threads(1):  # a tiny network: one thread is faster, and the same on any machine
        model = sb3.PPO("MultiInputPolicy", env, n_steps=40, batch_size=40, n_epochs=1, seed=0, device="cpu")
        model.learn(total_timesteps=240)
    assert model.num_timesteps == 240
    assert [episode["l"] for episode in model.ep_info_buffer] == [20] * 12  # 12 whole episodes: termination seen
    mean, _ = evaluate_policy(model, Monitor(env), n_eval_episodes=1, deterministic=True)
    obs, _ = env.reset()  # the same episode by hand: no jitter, the same starts
    total, terminated = 0.0, False
    while not terminated:
        obs, reward, terminated, _, _ = env.step(model.predict(obs, deterministic=True)[0])
        total += reward
    assert mean == pytest.approx(total, rel=1e-6)
