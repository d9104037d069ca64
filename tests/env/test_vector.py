"""The vectorised adapters (issue #26, item 3): Gymnasium's VectorEnv and SB3's VecEnv over FleetEnv, and
``auvplan/Fleet-v0``: each behaves as the library's own vectorisation of JointFleetEnv does, step for step."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from auvplan.env.gymnasium import ENV_ID, JointFleetEnv
from auvplan.env.observation import summary_frames
from auvplan.env.vector import FleetVectorEnv
from tests.env.conftest import scenario, varied_field

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 8.0}]}
STARTS = [[112.5, 18.0, 5], [113.0, 18.6, 3]]
N = 3


@pytest.fixture(scope="module")
def field():
    return varied_field()


def fleet_scenario(**overrides):
    return scenario(STARTS, currents=True, obstacles=OBSTACLES, **overrides)


def assert_same_obs(ours, theirs):
    assert ours.keys() == theirs.keys()
    for key in ours:
        np.testing.assert_array_equal(ours[key], theirs[key], err_msg=key)


def actions(rng, masks: np.ndarray) -> np.ndarray:
    """A random allowed move per AUV of each environment, from masks ``(N, n_auv · 81)``."""
    masks = masks.reshape(masks.shape[0], -1, 81)
    return (rng.random(masks.shape) * masks).argmax(axis=-1)


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_the_vector_env_is_a_sync_vector_env_of_joint_envs(field, mode):
    ours = FleetVectorEnv(field, fleet_scenario(), num_envs=N, autoreset_mode=mode, observation="summary")
    theirs = SyncVectorEnv([lambda: JointFleetEnv(field, fleet_scenario(), observation="summary")] * N, autoreset_mode=mode)
    assert ours.single_observation_space == theirs.single_observation_space and ours.observation_space == theirs.observation_space
    assert ours.single_action_space == theirs.single_action_space and ours.metadata["autoreset_mode"] == mode
    obs, _ = ours.reset(seed=0)
    expected, _ = theirs.reset(seed=0)
    assert_same_obs(obs, expected)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(45):  # two episodes and a bit: NEXT_STEP's reset steps included
        masks = ours.action_masks()
        np.testing.assert_array_equal(masks, np.stack(theirs.call("action_masks")))
        chosen = actions(rng, masks)
        obs, reward, terminated, truncated, info = ours.step(chosen)
        expected, expected_reward, expected_terminated, expected_truncated, expected_info = theirs.step(chosen)
        assert ours.observation_space.contains(obs)
        assert_same_obs(obs, expected)
        np.testing.assert_allclose(reward, expected_reward)
        np.testing.assert_array_equal(terminated, expected_terminated)
        np.testing.assert_array_equal(truncated, expected_truncated)
        assert bool(info) == bool(expected_info)  # NEXT_STEP's reset step: no info
        if mode == AutoresetMode.SAME_STEP and terminated.all():
            ends += 1
            for i in range(N):
                assert_same_obs(info["final_obs"][i], expected_info["final_obs"][i])
            info, expected_info = info["final_info"], expected_info["final_info"]
            assert obs["frame"].tolist() == [0] * N  # already the next episode
        for key in ("rewards", "lon", "collided", "_rewards") if info else ():
            np.testing.assert_array_equal(info[key], expected_info[key], err_msg=key)
    assert ends == (2 if mode == AutoresetMode.SAME_STEP else 0)


def test_disabled_autoreset_and_partial_resets_are_refused(field):
    env = FleetVectorEnv(field, fleet_scenario(), num_envs=2, autoreset_mode="Disabled")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((2, 2), int))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="lock-step"):
        env.reset(options={"reset_mask": np.array([True, False])})
    for _ in range(20):
        *_, terminated, _, _ = env.step(np.full((2, 2), 40))
    assert terminated.all()
    with pytest.raises(RuntimeError, match="episode is over"):
        env.step(np.full((2, 2), 40))
    with pytest.raises(ValueError, match="observation: 'global' is not one of local, summary"):
        FleetVectorEnv(field, fleet_scenario(), observation="global")
    with pytest.raises(ValueError, match="num_envs: at least 1"):
        FleetVectorEnv(field, fleet_scenario(), num_envs=0)


def test_fleet_v0_is_registered_for_make_and_make_vec(field, tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text("fleet:\n  starts: [[112.5, 18.0, 5], [113.0, 18.6, 3]]\n")
    env = gymnasium.make(ENV_ID, field=field, scenario=path)
    assert isinstance(env.unwrapped, JointFleetEnv) and env.unwrapped.fleet.n_auv == 2
    check_env(env.unwrapped, skip_render_check=True)
    vector = gymnasium.make_vec(ENV_ID, num_envs=4, field=field, scenario=path)
    assert isinstance(vector, FleetVectorEnv) and vector.num_envs == 4
    obs, _ = vector.reset(seed=1)
    assert vector.observation_space.contains(obs)
    assert gymnasium.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync", field=field, scenario=path).num_envs == 2


def test_the_summary_is_the_block_mean_of_the_frame(field):
    env = JointFleetEnv(field, fleet_scenario(), observation="summary")
    obs, _ = env.reset()
    frame = env.fleet.global_frames[0]  # (3, 10, 20, 30): blocks of 3, 3, 2, 2 layers, 5 latitudes, 8, 8, 7, 7 longitudes
    assert obs["summary"].shape == (3, 4, 4, 4) and env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["summary"][:, 0, 0, 0], frame[:, :3, :5, :8].mean(axis=(1, 2, 3)), rtol=1e-6)
    np.testing.assert_allclose(obs["summary"][:, 3, 3, 3], frame[:, 8:, 15:, 23:].mean(axis=(1, 2, 3)), rtol=1e-6)
    assert obs["summary"][2].max() == pytest.approx(1.0)  # the mask channel: the water fraction (all water here)
    with pytest.raises(ValueError, match="summary cells: 11 blocks along an axis of 10 cells"):
        summary_frames(env.fleet.global_frames, (11, 4, 4))


def test_the_sb3_vec_env_is_a_dummy_vec_env_of_joint_envs(field):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from auvplan.env.sb3 import FleetVecEnv

    ours = FleetVecEnv(field, fleet_scenario(), num_envs=N)
    theirs = DummyVecEnv([lambda: JointFleetEnv(field, fleet_scenario())] * N)
    assert ours.observation_space == theirs.observation_space and ours.action_space == theirs.action_space
    assert ours.has_attr("action_masks") and not ours.has_attr("no_such_thing") and ours.env_is_wrapped(gymnasium.Wrapper) == [False] * N
    ours.seed(5)
    theirs.seed(5)
    assert_same_obs(ours.reset(), theirs.reset())
    rng, dones = np.random.default_rng(1), 0
    for _ in range(41):
        masks = np.stack(ours.env_method("action_masks"))
        np.testing.assert_array_equal(masks, np.stack(theirs.env_method("action_masks")))
        assert len(ours.env_method("action_masks", indices=[1])) == 1
        chosen = actions(rng, masks)
        obs, reward, done, infos = ours.step(chosen)
        expected, expected_reward, expected_done, expected_infos = theirs.step(chosen)
        assert reward.dtype == np.float32 and reward.shape == (N,) and done.shape == (N,) and len(infos) == N
        assert_same_obs(obs, expected)
        np.testing.assert_allclose(reward, expected_reward, rtol=1e-6)
        np.testing.assert_array_equal(done, expected_done)
        for info, expected_info in zip(infos, expected_infos):
            np.testing.assert_array_equal(info["rewards"], expected_info["rewards"])
            if "terminal_observation" in expected_info:
                assert_same_obs(info["terminal_observation"], expected_info["terminal_observation"])
                assert info["TimeLimit.truncated"] is False
        dones += int(done.all())
    assert dones == 2


def test_maskable_ppo_learns_through_the_sb3_vec_env(field, tmp_path, monkeypatch):
    pytest.importorskip("sb3_contrib")
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))
    from sb3_contrib import MaskablePPO
    from sb3_contrib.common.maskable.utils import get_action_masks
    from stable_baselines3.common.vec_env import VecMonitor

    from auvplan.agents.trainer import torch_threads
    from auvplan.env.sb3 import FleetVecEnv

    env = VecMonitor(FleetVecEnv(field, fleet_scenario(), num_envs=4, seed=0))
    assert get_action_masks(env).shape == (4, 2 * 81)
    with torch_threads(1):
        model = MaskablePPO("MultiInputPolicy", env, n_steps=40, batch_size=80, n_epochs=2, seed=0, device="cpu").learn(320)
    assert model.num_timesteps == 320 and [episode["l"] for episode in model.ep_info_buffer] == [20] * 16
    obs = env.reset()
    masks = get_action_masks(env)
    chosen, _ = model.predict(obs, action_masks=masks, deterministic=True)
    assert masks.reshape(4, 2, 81)[np.arange(4)[:, None], np.arange(2)[None], chosen].all()  # only allowed moves
