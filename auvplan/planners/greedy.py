"""Myopic planning: each AUV takes the action with the best immediate reward (Eq. 9), the others
staying where they are — the baseline a learned policy must beat to show it plans ahead. When
the scenario's sampling term includes ``r_info``, the AUVs choose in turn (each one's value of
information conditioned on the samples the AUVs before it chose)."""

from __future__ import annotations

import numpy as np

from auvplan.env import FleetEnv


class GreedyPlanner:
    """Best one-step reward for every AUV; ties go to the lowest action index."""

    name = "greedy"
    sampling = None  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None):
        del seed  # deterministic

    def reset(self, env: FleetEnv) -> None:
        return None

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return env.candidate_rewards(sequential=env.term_weights["r_info"] > 0).argmax(axis=-1)
