"""A ``gymnasium.vector.VectorEnv`` over :class:`~auvplan.env.fleet.FleetEnv`: ``num_envs`` fleets stepped as one.

The fleet's joint action per environment (``MultiDiscrete`` ``(num_envs, n_auv)`` of 81), the fleet
reward (the paper's R_t, summed over the AUVs) as ``(num_envs,)`` float64, and the observation
``{frame, local, self}`` batched (with ``observation="summary"`` also ``summary``: :mod:`auvplan.env.views`),
without copying the field per environment or stepping them one by one as ``SyncVectorEnv`` of
:class:`~auvplan.env.gymnasium.JointFleetEnv` would. All environments run in lock-step, so they
end (terminated) and reset together. Stable-Baselines3's ``VecEnv`` over it is :mod:`auvplan.env.sb3`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auvplan.env.fleet import FleetEnv
from auvplan.env.gymnasium import opened
from auvplan.env.scenario import Scenario
from auvplan.env.views import SummaryView, checked_view


class FleetVectorEnv(VectorEnv):
    """``num_envs`` environments of one fleet as a Gymnasium vector environment.

    Parameters
    ----------
    field, scenario
        As for :class:`~auvplan.env.fleet.FleetEnv` (the scenario may also be the path of a scenario YAML).
    num_envs
        Number of environments.
    seed
        Seed of the start jitter's generator (``reset(seed=)`` re-seeds it).
    autoreset_mode
        Gymnasium's :class:`~gymnasium.vector.AutoresetMode` (or its value): ``NEXT_STEP`` (Gymnasium's default: the
        step after the last move resets, ignores its actions and returns rewards 0), ``SAME_STEP`` (the last move returns
        the new episode's first observation, the final one in ``info["final_obs"]``) or ``DISABLED`` (call ``reset``).
    observation
        ``"local"`` or ``"summary"`` (:mod:`auvplan.env.views`).
    render_mode
        Gymnasium's argument; nothing is rendered, so only ``None`` is accepted.

    Notes
    -----
    ``info`` holds, batched, the per-AUV arrays of :meth:`FleetEnv.step` ``(num_envs, n_auv)``, ``rewards`` (the AUVs'
    own rewards) and ``fleet_reward`` ``(num_envs,)``, each with its ``_key`` mask (Gymnasium's vector-info layout);
    with ``SAME_STEP``, the last move's ``info`` is the new episode's (empty) with ``final_obs`` (an object array of each
    environment's last observation) and ``final_info`` (that move's info), as ``SyncVectorEnv`` gives them.
    Partial resets (``options={"reset_mask": ...}`` not all True) are refused: the environments run in lock-step.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, field: xr.Dataset, scenario: Scenario | str | Path, num_envs: int = 8, seed: int | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, observation: str = "local", render_mode: str | None = None):
        if render_mode is not None:
            raise ValueError(f"render_mode: the fleet environment renders nothing, got {render_mode!r}")
        if int(num_envs) < 1:
            raise ValueError(f"num_envs: at least 1 environment, got {num_envs}")
        self.fleet = FleetEnv(*opened(field, scenario), n_envs=int(num_envs), seed=seed)
        self.num_envs = self.fleet.n_envs
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.view = SummaryView(self.fleet.global_frames, checked_view(observation, ("local", "summary")) == "summary")
        self.single_observation_space = self.view.space(self.fleet.single_observation_space)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.single_action_space = self.fleet.single_action_space
        self.action_space = self.fleet.action_space
        self._ended = False  # the last move was made (NEXT_STEP: the next step resets)
        self._started = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Every environment back at its start; ``seed`` (an int, or Gymnasium's list of one per environment, of which the
        first is used) re-seeds the start jitter. ``info`` is empty."""
        if isinstance(seed, list | tuple):
            seed = seed[0]
        mask = (options or {}).get("reset_mask")
        if mask is not None and not np.all(mask):
            raise ValueError("reset_mask: the environments run in lock-step; reset all of them or none")
        obs, info = self.fleet.reset(seed=seed)
        self._ended, self._started = False, True
        return self.view(obs), info

    def step(self, actions: np.ndarray):
        """``actions`` ``(num_envs, n_auv)`` in 0..80; returns ``(obs, fleet reward, terminated, truncated, info)``, batched."""
        if not self._started:
            raise RuntimeError("step() before reset()")
        n = self.num_envs
        if self._ended and self.autoreset_mode == AutoresetMode.NEXT_STEP:
            obs, info = self.reset()
            return obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info
        obs, reward, terminated, truncated, step_info = self.fleet.step(np.asarray(actions).reshape(n, self.fleet.n_auv))
        info = with_masks(step_info | {"rewards": reward})
        obs = self.view(obs)
        self._ended = bool((terminated | truncated).all())
        if self._ended and self.autoreset_mode == AutoresetMode.SAME_STEP:
            final = np.empty(n, dtype=object)
            final[:] = [{key: value[i] for key, value in obs.items()} for i in range(n)]
            obs, reset_info = self.reset()  # Gymnasium's layout: the new episode's info, the last step's in final_info
            info = reset_info | {"final_obs": final, "_final_obs": np.ones(n, bool), "final_info": info, "_final_info": np.ones(n, bool)}
        return obs, reward.sum(axis=-1), terminated, truncated, info

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_auv · 81)`` bool: :meth:`FleetEnv.action_mask` of the coming step, AUV after AUV per environment
        (sb3-contrib's layout). After the last move (``NEXT_STEP``, whose next step ignores the actions): those of
        the AUVs where they ended, as ``SyncVectorEnv`` of JointFleetEnv gives them."""
        return self.fleet.action_mask().reshape(self.num_envs, -1)

    def close_extras(self, **kwargs) -> None:
        return None


def with_masks(info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Gymnasium's vector-info layout: each key's array beside ``_key``, True for every environment."""
    out = {}
    for key, value in info.items():
        out[key] = value
        out[f"_{key}"] = np.ones(len(value), bool)
    return out
