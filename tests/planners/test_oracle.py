"""The benchmark-only planners of benchmarks/oracle.py: the truth-aware oracle and the prior-only serial greedy."""

import numpy as np

from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.planners import rollout
from benchmarks.oracle import OraclePlanner, OracleRolloutPlanner
from tests.env.conftest import make_field, scenario

STARTS = [[112.6, 17.4, 4], [112.6, 18.2, 5]]


def ensemble(seed: int = 2, n: int = 8):
    field = make_field(u=0.1)
    rng = np.random.default_rng(seed)
    members = 25.0 + 0.2 * rng.normal(size=(n,) + field.temp.shape).cumsum(axis=3).cumsum(axis=4)
    return field, members, members.mean(axis=0) + 1.5 * (members[0] - members.mean(axis=0))


def test_the_oracle_takes_the_largest_drop_of_the_squared_error_in_turn():
    field, members, truth = ensemble()
    grid = (field.lon.values, field.lat.values, field.depth.values)
    env = FleetEnv(field, scenario(STARTS, currents=True, steps=3))
    oracle = OraclePlanner(members=members, truth=truth, grid=grid)
    env.reset()
    oracle.reset(env)
    before = SerialEnsemble(members, *grid, truth=truth)
    for cell in np.stack(env.grid.nearest_cell(env.pos[0]), axis=-1):
        before.assimilate(cell, 0)
    actions = oracle.act(env, env.observe())
    arrival = env.transition(env.pos[:, :1, None, :], env.heading[:, :1, None], np.arange(81), env.t)["pos"][0, 0]
    drops = before.error_drop(np.stack(env.grid.nearest_cell(arrival), axis=-1), 1)
    assert drops[actions[0, 0]] == drops.max() > 0  # AUV 0: the best move given the starts
    error = np.sum(oracle.state.error**2)
    assert error < np.sum(before.error**2)  # the chosen samples lowered the error


def test_the_oracle_and_the_serial_greedy_plan_whole_episodes():
    field, members, truth = ensemble()
    grid = (field.lon.values, field.lat.values, field.depth.values)
    env = FleetEnv(field, scenario(STARTS, currents=True, steps=3))
    oracle = rollout(env, OraclePlanner(members=members, truth=truth, grid=grid))
    serial = rollout(env, OraclePlanner(members=members, truth=None, grid=grid))
    assert oracle.planner == "oracle" and serial.planner == "serial-greedy"
    assert oracle.track["lon"].shape == serial.track["lon"].shape == (2, 4)


def test_the_oracle_rollout_does_at_least_as_well_as_the_oracle_on_its_own_objective():
    field, members, truth = ensemble()
    grid = (field.lon.values, field.lat.values, field.depth.values)
    env = FleetEnv(field, scenario(STARTS, currents=True, steps=3))
    greedy, improved = OraclePlanner(members=members, truth=truth, grid=grid), OracleRolloutPlanner(members=members, truth=truth, grid=grid,
                                                                                                  horizon=2, candidates=3)
    for planner in (greedy, improved):
        result = rollout(env, planner)
        assert result.planner == planner.name
    # with the horizon to the window's end, the rollout's squared error is at most the greedy oracle's
    assert np.sum(improved.state.error**2) <= np.sum(greedy.state.error**2) * (1 + 1e-9)
