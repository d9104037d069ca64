"""The experiment-only planners of experiments/oracle.py: the truth-aware oracle and the prior-only serial greedy."""

import numpy as np
import xarray as xr

from auvplan import planners
from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.planners import rollout
from experiments.oracle import OraclePlanner, OracleRolloutPlanner
from experiments.twins import twin_oracles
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


def test_a_twins_oracle_plans_on_the_other_members_with_the_twin_truth(tmp_path):
    field, members, truth = ensemble(n=6)
    field.to_netcdf(tmp_path / "field.nc")
    dims = ("member", "time", "depth", "lat", "lon")
    xr.Dataset({"temp": (dims, members[1:])}, coords=field.temp.coords).to_netcdf(tmp_path / "prior.nc")
    xr.Dataset({"temp": (dims[1:], members[0])}, coords=field.temp.coords).to_netcdf(tmp_path / "truth.nc")
    with twin_oracles(tmp_path, tmp_path, 5, {"oracle": {}, "serial-greedy": {}, "info-greedy": {}}):
        oracle, serial = planners.BASELINES["oracle"](seed=0), planners.BASELINES["serial-greedy"](seed=0)
    np.testing.assert_array_equal(oracle._args[0], members[1:])  # the prior: the members other than the truth
    np.testing.assert_array_equal(oracle._options["truth"], members[0])
    assert serial.name == "serial-greedy" and serial._options["truth"] is None
    assert "oracle" not in planners.BASELINES and "serial-greedy" not in planners.BASELINES  # registered for the twin only
