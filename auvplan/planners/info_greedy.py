"""Sequential greedy targeting on the value of information: each AUV in turn takes the action
whose sample reduces the prior ensemble's error variance most (``r_info``) given every sample
taken so far and those the AUVs before it chose this step — the classic targeting baseline
(Bishop et al. 2001; greedy mutual information, Krause et al. 2008). It scores every move by
``r_info`` on its own (:func:`information_only`: no ``(1 + r_cur)`` factor, no distance term in
``r_collab``; the penalties for a blocked move or an AUV closer than ``d_min_km`` stay), whatever
the scenario's own reward: on three tuning oceans this composition gained +10.1 % over random
paths against +3.9 % with Eq. 9's (docs/results.md). Needs a field prepped with ``--ensemble``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from auvplan.env import FleetEnv
from auvplan.env.scenario import Rewards
from auvplan.errors import ConfigError

INFO_ONLY = {"gradient": 0.0, "info": 1.0}


def information_only(cfg: Rewards) -> Rewards:
    """The rewards block the information planners score with: ``r_info`` alone as the sampling term, paid without
    the current factor and without the cooperation's distance term; ``cfg``'s penalties and ``d_min_km``."""
    return replace(cfg, sampling="info", current_factor=False, k_collab=0.0)


class InfoGreedyPlanner:
    """Sequential greedy on ``r_info`` (and the penalties); ties go to the lowest action index."""

    name = "info-greedy"
    sampling = "info"  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None):
        del seed  # deterministic

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            raise ConfigError("--planner info-greedy needs a field prepped with --ensemble ENSEMBLE.nc")
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return env.candidate_rewards(sequential=True, cfg=information_only(env.scenario.rewards)).argmax(axis=-1)
