import numpy as np
import pytest
from gymnasium import spaces

from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from tests.env.conftest import N_LAYER, make_field, scenario, varied_field

OBSTACLES = {"spheres": [{"centre": [113.5, 18.0, 5], "radius_km": 8.0}],
             "dynamic": [{"lon": [113.0, 113.2], "lat": [17.5, 17.7], "layers": [1, 6], "velocity_kmh": [2.0, 1.0]}]}
STARTS = [[112.5, 18.0, 5], [113.0, 18.6, 3]]


def test_spaces_are_batched_over_the_environments():
    env = FleetEnv(varied_field(), scenario(STARTS, currents=True), n_envs=3)
    assert env.num_envs == 3
    assert env.single_action_space == spaces.MultiDiscrete(np.full(2, N_ACTIONS))
    assert env.action_space == spaces.MultiDiscrete(np.full((3, 2), N_ACTIONS))
    single, batched = env.single_observation_space, env.observation_space
    assert single["frame"] == spaces.Discrete(21) and batched["frame"] == spaces.MultiDiscrete(np.full(3, 21))
    assert single["local"].shape == (2, 3, 5, 5, 5) and batched["local"].shape == (3, 2, 3, 5, 5, 5)
    assert single["self"].shape == (2, 7) and batched["self"].shape == (3, 2, 7)
    other = env.resized(5)
    assert other.action_space.shape == (5, 2) and other.observation_space["self"].shape == (5, 2, 7)
    assert env.action_space.shape == (3, 2)  # the original keeps its own


def test_field_bounds_are_the_fields_own_range_with_zero():
    field = varied_field()
    space = FleetEnv(field, scenario(STARTS)).single_observation_space["local"]
    temp, grad = field.temp_rg.values, field.dtemp_rg.values
    assert space.low[0, 0].min() == pytest.approx(min(temp.min(), 0.0)) and space.high[0, 0].max() == pytest.approx(temp.max())
    assert space.low[0, 1].min() == pytest.approx(grad.min()) and space.high[0, 1].max() == pytest.approx(grad.max())
    assert (space.low[0, 2] == 0).all() and (space.high[0, 2] == 1).all()
    assert np.isfinite(space.low).all() and np.abs(space.high).max() < 6.0  # RankGauss: about ±5.2, not ±inf


def test_self_bounds_follow_the_region_and_the_features():
    region = {"lon": [112.2, 114.0], "lat": [17.5, 18.8], "layers": [2, 8]}
    env = FleetEnv(make_field(), scenario(STARTS, region=region, fleet={"pitch_deg": 45.0}))
    box = env.single_observation_space["self"]
    # x, y over 29 and 19 cells of 0.1°, z over 9 layers; cos, sin; pitch / 30° reaches the initial 45°; progress
    np.testing.assert_allclose(box.low[0], [2 / 29, 5 / 19, 1 / 9, -1, -1, -1.5, 0], rtol=1e-6)
    np.testing.assert_allclose(box.high[0], [20 / 29, 18 / 19, 7 / 9, 1, 1, 1.5, 1], rtol=1e-6)


@pytest.mark.parametrize("jitter", [0.0, 20.0])
def test_every_observation_lies_in_the_space(jitter):
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[6:, :, 20:] = False  # a seabed step in the east
    field = varied_field().assign(mask=(("depth", "lat", "lon"), mask.astype(np.int8)))
    field["temp_rg"] = field.temp_rg.where(mask)
    env = FleetEnv(field, scenario(STARTS, currents=True, obstacles=OBSTACLES, start_jitter_km=jitter), n_envs=8, seed=0)
    env.action_space.seed(0)
    obs, _ = env.reset()
    assert env.observation_space.contains(obs)
    terminated = np.zeros(8, bool)
    while not terminated.all():
        obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and not truncated.any()
    assert env.observation_space["self"].high[..., 6].max() == obs["self"][..., 6].max() == 1.0  # progress reaches its bound
