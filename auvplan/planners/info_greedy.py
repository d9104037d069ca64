"""Sequential greedy targeting on the value of information: each AUV in turn takes the action
whose sample reduces the prior ensemble's error variance most (``r_info``) given every sample
taken so far and those the AUVs before it chose this step — the classic targeting baseline
(Bishop et al. 2001; greedy mutual information, Krause et al. 2008). The penalties and currents
of Eq. 9 count as in the scenario, with ``r_info`` as the sampling term; of ``r_collab`` only
its penalty below ``d_min_km``: ``r_info`` already shares the value of one place between AUVs,
and the distance reward (which counts a layer as a cell's km) would send AUVs that see no
information nearby diving away from the others.
Needs a field prepped with ``--ensemble``.

A one-step greedy sees no value in a move that only brings it closer to informative water
(an AUV at 470 m sees ``r_info`` ≈ 0 for all 81 actions). Ties and near-ties are broken by a
look-ahead: :data:`LOOKAHEAD` × the best first-sample gain within about three moves
(±3 layers, ±2 cells), in reward units."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from auvplan.env import FleetEnv

INFO_ONLY = {"gradient": 0.0, "info": 1.0}
LOOKAHEAD = 0.1
REACH = (1, 7, 5, 5)  # frames, layers, lat, lon


class InfoGreedyPlanner:
    """Sequential greedy on ``r_info``; ties go to the lowest action index."""

    name = "info-greedy"

    def __init__(self, seed: int | None = None):
        del seed  # deterministic
        self.bonus: np.ndarray | None = None

    def reset(self, env: FleetEnv) -> None:
        if env.memory is None:
            from auvplan.errors import ConfigError

            raise ConfigError("--planner info-greedy needs a field prepped with --ensemble ENSEMBLE.nc")
        env.score_info = True  # report r_info in the paths even when the scenario samples the gradient
        self.bonus = LOOKAHEAD * env.info_scale * ndimage.maximum_filter(env.memory.tables.gain, size=REACH, mode="nearest")

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return env.candidate_rewards(INFO_ONLY, sequential=True, bonus=self.bonus, spread=False).argmax(axis=-1)
