"""Experiment-only planning with the full ensemble (and the truth): a serial square-root ensemble
update, and the oracle planner built on it (issue #22). Not in the package's planner table.

:class:`auvplan.da.serial.SerialEnsemble` (the serial ensemble square-root update, localised with the
filters' Gaspari–Cohn taper; info-greedy runs it on the field's EOF tables) is run here on the **full**
ensemble (no EOF truncation), with the truth.

Two scores of a candidate sample: :meth:`SerialEnsemble.variance_drop` (the expected drop of the
summed error variance, °C², prior-only) and :meth:`SerialEnsemble.error_drop` (the drop of the
mean's squared error against the truth when the sample's true value is assimilated, °C²).

:class:`OraclePlanner`: each AUV in turn takes the move whose sample (the true value at the
arrival cell) lowers the mean's squared error against the truth most, then the ensemble is
updated with that sample's true innovation before the next AUV chooses; the starts are
assimilated first. Without the truth the same planner is the prior-only serial greedy.
"""

from __future__ import annotations

import contextlib
import functools
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import planners
from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.planners.info_rollout import _best


class OraclePlanner:
    """Truth-aware sequential greedy on the serial ensemble update (the module docstring); one environment only.

    Without a ``truth`` it is the prior-only serial greedy (``name = "serial-greedy"``): each move scored by
    the expected variance drop (:meth:`SerialEnsemble.variance_drop`), the anomalies updated in turn —
    the plain sequential greedy that issue #22 asks info-greedy to match.
    """

    def __init__(self, seed: int | None = None, *, members: np.ndarray, truth: np.ndarray | None, grid: tuple, radius_km: float = 50.0,
                 radius_m: float = 100.0, obs_error: float = 0.1):
        del seed  # deterministic
        self.name = "oracle" if truth is not None else "serial-greedy"
        self._args = (members, *grid)
        self._options = {"radius_km": radius_km, "radius_m": radius_m, "obs_error": obs_error, "truth": truth}
        self.state: SerialEnsemble | None = None

    def reset(self, env: FleetEnv) -> None:
        if env.n_envs != 1:
            raise ValueError("the oracle plans one environment")
        self.state = SerialEnsemble(*self._args, **self._options)
        for cell in np.stack(env.grid.nearest_cell(env.pos[0]), axis=-1):  # the starts, AUV by AUV
            self.state.assimilate(cell, 0)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(1, n_auv)``: each AUV's move with the largest drop of the squared error, the ensemble updated in turn."""
        chosen = np.zeros((1, env.n_auv), int)
        arrival = env.transition(env.pos[:, :, None, :], env.heading[..., None], np.arange(N_ACTIONS), env.t)["pos"][0]  # [A, 81, 3]
        for i in range(env.n_auv):
            drop, cells = _drops(self.state, env, arrival[i], env.t + 1)
            chosen[0, i] = int(drop.argmax())
            self.state.assimilate(cells[chosen[0, i]], env.t + 1)
        return chosen


class OracleRolloutPlanner(OraclePlanner):
    """The oracle made non-myopic: a policy-improvement rollout of the greedy oracle on its own objective.

    Each AUV in turn tries its ``candidates`` best moves by the oracle's score; from each, on a copy of
    the serial ensemble, the AUVs after it take this step's greedy moves and the whole fleet then moves
    greedily for ``horizon`` more steps (kinematics from :meth:`FleetEnv.transition`, cut at the window's
    end); the candidate whose rollout drops the squared error (or, without a truth, the variance) most
    is kept, the greedy move first and winning ties. Costs about ``candidates · (horizon + 1)`` times the
    greedy oracle.
    """

    def __init__(self, seed: int | None = None, *, horizon: int = 2, candidates: int = 3, **options):
        super().__init__(seed, **options)
        self.name += "-rollout"
        self.horizon, self.candidates = int(horizon), int(candidates)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(1, n_auv)``: each AUV's candidate with the best rollout, the ensemble updated in turn."""
        A, t = env.n_auv, env.t
        move = _moves(env, env.pos[0], env.heading[0], t)
        chosen = np.zeros(A, int)
        for i in range(A):
            drops, cells = _drops(self.state, env, move["pos"][i], t + 1)
            tried = np.argsort(-drops, kind="stable")[: self.candidates]
            values = np.array([[self._value(env, move, chosen, i, int(a)) for a in tried]])
            chosen[i] = tried[_best(values)[0]]
            self.state.assimilate(cells[chosen[i]], t + 1)
        return chosen[None]

    def _value(self, env: FleetEnv, move: dict, chosen: np.ndarray, i: int, action: int) -> float:
        """The summed drop of AUV ``i`` taking ``action`` and the greedy rollout after it (°C²), on a copy of the state."""
        state, actions, t = self.state.copy(), chosen.copy(), env.t
        drops, cells = _drops(state, env, move["pos"][i], t + 1)
        total = float(drops[action])
        state.assimilate(cells[action], t + 1)
        actions[i] = action
        total += _greedy(state, env, move, actions, range(i + 1, env.n_auv), t + 1)
        for frame in range(t + 1, min(t + 1 + self.horizon, env.steps)):
            pick = np.arange(env.n_auv)
            move = _moves(env, move["pos"][pick, actions], move["heading"][pick, actions], frame)
            total += _greedy(state, env, move, actions, range(env.n_auv), frame + 1)
        return total


def _moves(env: FleetEnv, pos: np.ndarray, heading: np.ndarray, frame: int) -> dict[str, np.ndarray]:
    """Every move of AUVs at ``pos`` ``(A, 3)`` with ``heading`` ``(A,)`` from ``frame``: arrivals ``(A, 81, 3)``, headings ``(A, 81)``."""
    move = env.transition(pos[None, :, None, :], heading[None, :, None], np.arange(N_ACTIONS), frame)
    return {"pos": move["pos"][0], "heading": np.broadcast_to(move["heading"], (1, pos.shape[0], N_ACTIONS))[0]}


def _drops(state: SerialEnsemble, env: FleetEnv, arrival: np.ndarray, frame: int) -> tuple[np.ndarray, np.ndarray]:
    """``(81,)`` the oracle's score (error drop with a truth, else variance drop, °C²) of arrivals ``(81, 3)`` and their cells."""
    cells = np.stack(env.grid.nearest_cell(arrival), axis=-1)
    score = state.error_drop if state.error is not None else state.variance_drop
    return score(cells, frame), cells


def _greedy(state: SerialEnsemble, env: FleetEnv, move: dict, actions: np.ndarray, auvs, frame: int) -> float:
    """The AUVs ``auvs`` in turn take their best move of ``move`` (``actions`` set in place); the summed drop, °C²."""
    total = 0.0
    for j in auvs:
        drops, cells = _drops(state, env, move["pos"][j], frame)
        actions[j] = int(drops.argmax())
        total += float(drops[actions[j]])
        state.assimilate(cells[actions[j]], frame)
    return total


def ensemble_and_truth(folder: Path, field: xr.Dataset, members: int = 32, ensemble: str = "ensemble.nc") -> tuple[np.ndarray, np.ndarray]:
    """The first ``members`` members ``(N, T, L, H, W)`` of ``folder/ensemble`` and the truth ``(T, L, H, W)`` of ``folder/truth.nc``
    (an ``auvplan synth`` folder, or a twin's: prior.nc and truth.nc) on ``field``'s frames."""
    times = field.time.values
    with xr.open_dataset(folder / ensemble) as ens, xr.open_dataset(folder / "truth.nc") as truth:
        prior = ens.temp.isel(member=slice(members)).sel(time=times).transpose("member", "time", "depth", "lat", "lon").values
        true = truth.temp.sel(time=times).transpose("time", "depth", "lat", "lon").values
    return prior, true


BENCHMARK_PLANNERS = {"oracle": {}, "serial-greedy": {"truth": False}, "oracle-rollout": {"rollout": True}}  # name → oracle_factory options


def oracle_factory(folder: Path, field: xr.Dataset, members: int = 32, truth: bool = True, rollout: bool = False,
                   ensemble: str = "ensemble.nc", **options):
    """A constructor ``(seed=) → OraclePlanner`` for ``auvplan.planners.BASELINES`` (registered at run time by the experiments):
    the oracle, or with ``truth=False`` the prior-only serial greedy; with ``rollout`` their :class:`OracleRolloutPlanner`.
    The prior is ``folder/ensemble``'s first ``members`` members, the truth ``folder/truth.nc``."""
    return _constructor(*ensemble_and_truth(folder, field, members, ensemble), field, truth, rollout, **options)


def _constructor(prior: np.ndarray, true: np.ndarray, field: xr.Dataset, truth: bool = True, rollout: bool = False, **options):
    grid = (field.lon.values, field.lat.values, field.depth.values)
    cls = OracleRolloutPlanner if rollout else OraclePlanner
    return functools.partial(cls, members=prior, truth=true if truth else None, grid=grid, **options)


@contextlib.contextmanager
def registered(folder: Path, field: xr.Dataset, names, members: int = 32, ensemble: str = "ensemble.nc"):
    """Register those of :data:`BENCHMARK_PLANNERS` among ``names`` in ``auvplan.planners.BASELINES`` for the block,
    on one load of ``folder/ensemble``'s first ``members`` members and ``folder/truth.nc`` (:func:`ensemble_and_truth`)."""
    wanted = [name for name in BENCHMARK_PLANNERS if name in names]
    if wanted:
        prior, true = ensemble_and_truth(folder, field, members, ensemble)
        for name in wanted:
            planners.BASELINES[name] = _constructor(prior, true, field, **BENCHMARK_PLANNERS[name])
    try:
        yield
    finally:
        for name in wanted:
            planners.BASELINES.pop(name, None)
