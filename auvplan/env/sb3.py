"""A Stable-Baselines3 ``VecEnv`` over :class:`~auvplan.env.vector.FleetVectorEnv`: ``num_envs`` fleets in one step.

What ``DummyVecEnv`` of :class:`~auvplan.env.gymnasium.JointFleetEnv` does one environment at a time,
done for all at once: the same observations, fleet rewards and episodes, with SB3's conventions —
auto-reset with ``infos[i]["terminal_observation"]`` and ``"TimeLimit.truncated"`` (False: the end
of the mission is terminal, docs/environment.md, "Episode"), and the action masks that sb3-contrib's
``MaskablePPO`` asks for as ``env_method("action_masks")``. Needs stable-baselines3 (the ``test`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from auvplan.env.scenario import Scenario
from auvplan.env.vector import FleetVectorEnv


class FleetVecEnv(VecEnv):
    """``num_envs`` environments of one fleet as an SB3 vectorised environment.

    Parameters
    ----------
    field, scenario, num_envs, seed, observation
        As for :class:`~auvplan.env.vector.FleetVectorEnv`. SB3's :meth:`seed` sets ``seed + i`` for environment i at the
        next reset; the fleet's one generator takes the first.

    Notes
    -----
    ``step_wait`` returns the observation batch (after the auto-reset at an episode's end), the fleet rewards
    ``(num_envs,)`` float32, ``dones`` and per environment an ``info`` with ``rewards``, the AUVs' own ``(n_auv,)``.
    The environments run in lock-step: attributes and methods are the vector environment's, one value per
    environment asked for; ``env_method("action_masks")`` gives each environment's ``(n_auv · 81,)`` mask.
    """

    def __init__(self, field: xr.Dataset, scenario: Scenario | str | Path, num_envs: int = 8, seed: int | None = None,
                 observation: str = "local"):
        self.vector = FleetVectorEnv(field, scenario, num_envs, seed=seed, autoreset_mode=AutoresetMode.SAME_STEP, observation=observation)
        super().__init__(self.vector.num_envs, self.vector.single_observation_space, self.vector.single_action_space)
        self._actions: np.ndarray | None = None

    def reset(self):
        seed = self._seeds[0]
        obs, _ = self.vector.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.vector.step(self._actions)
        dones = terminated | truncated
        step_info = info.get("final_info", info)  # at an episode's end, info is the new episode's
        infos: list[dict[str, Any]] = [{"rewards": r} for r in step_info["rewards"]]
        if dones.any():
            for i, final in enumerate(info["final_obs"]):
                infos[i] |= {"terminal_observation": final, "TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
        return obs, reward.astype(np.float32), dones, infos

    def action_masks(self) -> np.ndarray:
        """``(num_envs, n_auv · 81)`` bool, the masks of the coming step (:meth:`FleetVectorEnv.action_masks`)."""
        return self.vector.action_masks()

    def close(self) -> None:
        self.vector.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        value = getattr(self.vector, attr_name)  # AttributeError for a name it does not have, as has_attr expects
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.vector, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """``action_masks``: each environment's row of :meth:`action_masks`; any other method is the vector environment's,
        called once, its result given for each environment asked for."""
        which = list(self._get_indices(indices))
        if method_name == "action_masks":
            return list(self.action_masks()[which])
        result = getattr(self.vector, method_name)(*method_args, **method_kwargs)
        return [result for _ in which]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
