"""Uniformly random actions: the paper's "random sampling" baseline."""

from __future__ import annotations

import numpy as np

from auvplan.env import FleetEnv
from auvplan.env.kinematics import N_ACTIONS


class RandomPlanner:
    """Each AUV draws each action uniformly from the 81, from its own generator."""

    name = "random"
    sampling = None  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None):
        self.rng = np.random.default_rng(seed)

    def reset(self, env: FleetEnv) -> None:
        return None

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return self.rng.integers(0, N_ACTIONS, (env.n_envs, env.n_auv))
