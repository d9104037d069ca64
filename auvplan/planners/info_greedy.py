"""Sequential greedy targeting on the value of information: each AUV in turn takes the action
whose sample reduces the prior ensemble's error variance most (``r_info``) given every sample
taken so far and those the AUVs before it chose this step — the classic targeting baseline
(Bishop et al. 2001; greedy mutual information, Krause et al. 2008). It is the greedy planner
on Eq. 9 with ``r_info`` as the sampling term (currents, cooperation and penalties as in the
scenario), whatever the scenario's own sampling term. Needs a field prepped with ``--ensemble``.
"""

from __future__ import annotations

import numpy as np

from auvplan.env import FleetEnv
from auvplan.errors import ConfigError

INFO_ONLY = {"gradient": 0.0, "info": 1.0}


class InfoGreedyPlanner:
    """Sequential greedy on Eq. 9 with ``r_info``; ties go to the lowest action index."""

    name = "info-greedy"
    sampling = "info"  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None):
        del seed  # deterministic

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            raise ConfigError("--planner info-greedy needs a field prepped with --ensemble ENSEMBLE.nc")
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return env.candidate_rewards(INFO_ONLY, sequential=True).argmax(axis=-1)
