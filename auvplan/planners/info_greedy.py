"""Sequential greedy targeting on the value of information: each AUV in turn takes the move whose
sample lowers the prior ensemble's error variance most given every sample taken so far and those
the AUVs before it chose this step — the classic targeting baseline (Bishop et al. 2001; greedy
mutual information, Krause et al. 2008).

Two scores of a move's sample (``score``):

* ``"serial"`` (default): the exact drop of the summed error variance by the serial square-root update
  (:class:`auvplan.da.serial.SerialEnsemble`) on the field's EOF anomalies, localised with the
  filters' taper; each chosen sample is assimilated before the next AUV chooses. It equals the
  Kalman filter's reduction without localisation and ranks path sets as the lpf's variance drop does
  (Spearman ρ 0.98 against 0.77 for the sum of ``r_info``, ``experiments/info_fidelity.py``). In expectation
  over twin truths (``experiments/twins.py``) it plans for the lpf better than ``r_info`` and at least as
  well as the experiments' serial greedy on the full ensemble (docs/history/serial-score-default.md).
* ``"reward"``: the environment's ``r_info`` (the learner's reward; its support overlap is approximate), as fast
  as a step on any number of environments — info-rollout's base policy.

Either way the move is scored by the information alone (:func:`information_only`: no ``(1 + r_cur)``
factor, no distance term in ``r_collab``); the penalties for a blocked move or an AUV closer than
``d_min_km`` stay, whatever the scenario's own reward. Needs a field prepped with ``--ensemble``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from auvplan import choices
from auvplan.da.serial import SerialEnsemble
from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.scenario import Rewards
from auvplan.errors import ConfigError, planner_spelled

INFO_ONLY = {"gradient": 0.0, "info": 1.0}
NO_SAMPLING = {"gradient": 0.0, "info": 0.0}
SCORES = choices.INFO_SCORES  # InfoGreedyPlanner's and InfoRolloutPlanner's ``score``


def information_only(cfg: Rewards) -> Rewards:
    """The rewards block the information planners score with: ``r_info`` alone as the sampling term, paid without
    the current factor and without the cooperation's distance term; ``cfg``'s penalties and ``d_min_km``."""
    return replace(cfg, sampling="info", current_factor=False, k_collab=0.0)


def checked_score(score: str) -> str:
    """``score`` if it is one of :data:`SCORES`, else a one-line ConfigError naming ``--score``."""
    if score not in SCORES:
        raise ConfigError(f"--score: must be one of {', '.join(SCORES)}, got {score!r}")
    return score


def serial_ensembles(env: FleetEnv) -> list[SerialEnsemble]:
    """One prior-only :class:`SerialEnsemble` per environment on ``env``'s ensemble tables, the fleet's starts assimilated."""
    grid = env.grid
    states = []
    for starts in cells_of(env, env.pos):
        state = SerialEnsemble.from_tables(env.memory.tables, grid.lon, grid.lat, grid.depth, env.obstacles.water)
        for cell in starts:
            state.assimilate(cell, 0)
        states.append(state)
    return states


def cells_of(env: FleetEnv, pos: np.ndarray) -> np.ndarray:
    """``(..., 3)`` (z, y, x) cells of index positions ``(..., 3)``."""
    return np.stack(env.grid.nearest_cell(pos), axis=-1)


class InfoGreedyPlanner:
    """Sequential greedy on the information of a move's sample (and the penalties); ties go to the lowest action index.

    Parameters
    ----------
    seed
        Unused (the planner is deterministic); accepted like every baseline's.
    score
        ``"serial"`` (the default) or ``"reward"`` (the module docstring).
    """

    name = "info-greedy"
    sampling = "info"  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None, score: str = "serial"):
        del seed  # deterministic
        self.score = checked_score(score)
        self._states: list[SerialEnsemble] = []

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            raise ConfigError.naming("{planner} needs a field prepped with {ensemble}", planner=planner_spelled(self.name))
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient
        self._states = serial_ensembles(env) if self.score == "serial" else []

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(n_envs, n_auv)`` actions."""
        cfg = information_only(env.scenario.rewards)
        if self.score == "reward":
            return env.candidate_rewards(sequential=True, cfg=cfg).argmax(axis=-1)
        penalties = env.candidate_rewards(NO_SAMPLING, cfg=cfg)  # [E, A, 81]: the score without its sampling term
        arrival = cells_of(env, env.transition(env.pos[:, :, None, :], env.heading[..., None], np.arange(N_ACTIONS), env.t)["pos"])
        chosen = np.zeros((env.n_envs, env.n_auv), int)
        for e, state in enumerate(self._states):
            for i in range(env.n_auv):
                score = penalties[e, i] + env.info_scale * state.variance_drop(arrival[e, i], env.t + 1)
                chosen[e, i] = int(score.argmax())
                state.assimilate(arrival[e, i, chosen[e, i]], env.t + 1)
        return chosen
