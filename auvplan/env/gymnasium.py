"""A single-agent ``gymnasium.Env`` over one :class:`~auvplan.env.fleet.FleetEnv` environment.

The whole fleet is one agent: the action is the joint ``MultiDiscrete`` ``(n_auv,)`` of 81 moves,
the reward the fleet's (the paper's R_t, the sum over the AUVs), the observation one environment's
``{"frame", "local", "self"}`` (:attr:`FleetEnv.single_observation_space`). Off-the-shelf
single-agent learners (Stable-Baselines3's PPO or A2C with ``MultiInputPolicy``, TorchRL's
``GymWrapper``) take it as it is; sb3-contrib's ``MaskablePPO`` reads :meth:`JointFleetEnv.action_masks`.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import xarray as xr

from auvplan.env.fleet import FleetEnv
from auvplan.env.scenario import Scenario


class JointFleetEnv(gymnasium.Env):
    """One environment of the fleet, stepped with the joint action of its AUVs.

    Parameters
    ----------
    field, scenario
        As for :class:`~auvplan.env.fleet.FleetEnv`.
    render_mode
        Gymnasium's argument; nothing is rendered, so only ``None`` is accepted.

    Notes
    -----
    ``reset(seed=)`` seeds Gymnasium's ``np_random``, which also draws the start jitter. ``step``
    returns the fleet reward as a float, ``terminated`` True after the scenario's last move (the
    mission's end: docs/environment.md, "Episode"), ``truncated`` False, and in ``info`` the
    per-AUV arrays of :meth:`FleetEnv.step` ``(n_auv,)`` with ``rewards``, the AUVs' own rewards.
    """

    metadata = {"render_modes": []}

    def __init__(self, field: xr.Dataset, scenario: Scenario, render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"render_mode: the fleet environment renders nothing, got {render_mode!r}")
        self.fleet = FleetEnv(field, scenario, n_envs=1)
        self.observation_space = self.fleet.single_observation_space
        self.action_space = self.fleet.single_action_space

    def _single(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {"frame": obs["frame"][0], "local": obs["local"][0], "self": obs["self"][0]}

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Gymnasium's ``options`` are accepted and ignored (none is defined); ``info`` is empty."""
        super().reset(seed=seed)
        self.fleet.rng = self.np_random
        obs, info = self.fleet.reset()
        return self._single(obs), info

    def step(self, action: np.ndarray):
        obs, reward, terminated, truncated, info = self.fleet.step(np.asarray(action)[None])
        info = {key: value[0] for key, value in info.items() if np.ndim(value) == 2} | {"rewards": reward[0]}
        return self._single(obs), float(reward[0].sum()), bool(terminated[0]), bool(truncated[0]), info

    def action_masks(self) -> np.ndarray:
        """``(n_auv · 81,)`` bool: :meth:`FleetEnv.action_mask` of the coming step, AUV after AUV (sb3-contrib's layout)."""
        return self.fleet.action_mask()[0].ravel()
