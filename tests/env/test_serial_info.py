"""auvplan.env.serial_info: the exact r_info equals the serial square-root update's drop, sample by sample, and is
what the environment pays with ``rewards.info_score: serial``."""

import pickle

import numpy as np
import pytest

from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.env.serial_info import SerialInfo
from auvplan.errors import ConfigError
from tests.env.conftest import N_LAYER, make_field, scenario, with_ensemble

STARTS = [[112.5, 17.6, 3], [112.5, 18.4, 5]]
INFO = {"sampling": "info", "k_collab": 0.0, "current_factor": False}


@pytest.fixture(scope="module")
def coastal_field():
    mask = np.ones((N_LAYER, 20, 30), bool)
    mask[:, 8:11, 18:21] = False  # an island
    mask[7:, :, :6] = False  # shallow in the west
    return with_ensemble(make_field(u=0.1, v=0.05, mask=mask), n_members=8)


def reference_states(env: FleetEnv, n: int) -> list[SerialEnsemble]:
    """``n`` prior-only serial updates on ``env``'s ensemble tables (:mod:`auvplan.da.serial`, the reference)."""
    grid, tables = env.grid, env.memory.tables
    return [SerialEnsemble.from_tables(tables, grid.lon, grid.lat, grid.depth, env.obstacles.water) for _ in range(n)]


def test_each_sample_s_drop_and_the_anomalies_equal_the_serial_update_s(coastal_field):
    env = FleetEnv(coastal_field, scenario(STARTS, rewards=INFO))
    grid = env.grid
    exact = SerialInfo(env.memory.tables, grid.lon, grid.lat, grid.depth, env.obstacles.water, n_envs=3)
    exact.reset()
    states = reference_states(env, 3)
    water, rng = np.argwhere(env.obstacles.water), np.random.default_rng(0)
    for frame in (0, 3, 3, 10, 20):
        cells = water[rng.integers(0, len(water), (3, 4))]  # 3 environments, 4 samples each, some supports overlapping
        drops = exact.assimilate(cells, frame)
        expected = [[state.assimilate(cell, frame) for cell in row] for state, row in zip(states, cells)]
        np.testing.assert_allclose(drops, expected, rtol=1e-9)
        assert (drops > 0).all()
    for e, state in enumerate(states):
        np.testing.assert_allclose(exact.state[e], np.moveaxis(state.anomaly, 0, -1), atol=1e-6)
    exact.reset()
    np.testing.assert_array_equal(exact.state[1], env.memory.tables.anomaly)  # back to the prior
    assert pickle.loads(pickle.dumps(exact)).state is None  # the anomalies are not pickled


def test_the_environment_pays_the_exact_drop_with_info_score_serial(coastal_field):
    env = FleetEnv(coastal_field, scenario(STARTS, currents=True, rewards={**INFO, "info_score": "serial"}), n_envs=2)
    tables = FleetEnv(coastal_field, scenario(STARTS, currents=True, rewards=INFO), n_envs=2)
    rng = np.random.default_rng(3)
    for _ in range(2):  # the second episode starts from the prior again
        env.reset(), tables.reset()
        states = reference_states(env, env.n_envs)
        for state, starts in zip(states, np.stack(env.grid.nearest_cell(env.pos), axis=-1)):
            for cell in starts:
                state.assimilate(cell, 0)
        paid, approximate = [], []
        for _step in range(6):
            actions = rng.integers(0, 81, (2, 2))
            _, _, _, _, info = env.step(actions)
            approximate.append(tables.step(actions)[4]["r_info"])
            cells = np.stack(env.grid.nearest_cell(env.pos), axis=-1)
            expected = [[state.assimilate(cell, env.t) for cell in row] for state, row in zip(states, cells)]
            np.testing.assert_allclose(info["r_info"], np.array(expected) * env.info_scale, rtol=1e-9)
            paid.append(info["r_info"])
        assert not np.allclose(paid, approximate)  # the tables' r_info is another (approximate) number


def test_copies_can_pay_the_tables_and_evaluations_keep_the_exact_reward(coastal_field):
    env = FleetEnv(coastal_field, scenario(STARTS, rewards={**INFO, "info_score": "serial"}), n_envs=2)
    assert env.resized(1).serial_info is not None and env.resized(3, serial_info=False).serial_info is None
    assert FleetEnv(coastal_field, scenario(STARTS, rewards=INFO)).serial_info is None  # the default: the tables


def test_a_serial_info_score_without_the_info_reward_costs_nothing_and_a_bad_value_is_refused(coastal_field):
    assert FleetEnv(coastal_field, scenario(STARTS, rewards={"info_score": "serial"})).serial_info is None  # gradient sampling
    with pytest.raises(ConfigError, match="rewards.info_score: must be one of tables, serial, got 'exact'"):
        scenario(STARTS, rewards={**INFO, "info_score": "exact"})
