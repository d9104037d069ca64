"""A single-agent ``gymnasium.Env`` over one :class:`~auvplan.env.fleet.FleetEnv` environment.

The whole fleet is one agent: the action is the joint ``MultiDiscrete`` ``(n_auv,)`` of 81 moves,
the reward the fleet's (the paper's R_t, the sum over the AUVs), the observation one environment's
``{"frame", "local", "self"}`` (:attr:`FleetEnv.single_observation_space`). Off-the-shelf
single-agent learners (Stable-Baselines3's PPO or A2C with ``MultiInputPolicy``, TorchRL's
``GymWrapper``) take it as it is; sb3-contrib's ``MaskablePPO`` reads :meth:`JointFleetEnv.action_masks`.

Importing this module registers ``auvplan/Fleet-v0`` with Gymnasium: ``gymnasium.make("auvplan/Fleet-v0",
field=..., scenario=...)`` makes a :class:`JointFleetEnv` and ``gymnasium.make_vec("auvplan/Fleet-v0",
num_envs=64, ...)`` a :class:`~auvplan.env.vector.FleetVectorEnv` (field: a dataset, e.g. ``auvplan.loaders.load_field(path)``;
scenario: a :class:`Scenario` or a YAML path).
Without the import, ``gymnasium.make("auvplan.env.gymnasium:auvplan/Fleet-v0", ...)`` imports it.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import xarray as xr

from auvplan.env.fleet import FleetEnv
from auvplan.env.scenario import Scenario
from auvplan.env.views import SummaryView, checked_view

ENV_ID = "auvplan/Fleet-v0"


def opened(field: xr.Dataset, scenario: Scenario | str | Path) -> tuple[xr.Dataset, Scenario]:
    """``field`` (an opened field: the environment reads no data files) and ``scenario`` as a :class:`Scenario` (a YAML path is read)."""
    if not isinstance(field, xr.Dataset):
        raise TypeError(f"field: expected an opened field (an xarray.Dataset; auvplan.loaders.load_field opens and checks a field.nc), "
                        f"got {type(field).__name__}")
    if isinstance(scenario, str | Path):
        scenario = Scenario.from_yaml(scenario)
    return field, scenario


class JointFleetEnv(gymnasium.Env):
    """One environment of the fleet, stepped with the joint action of its AUVs.

    Parameters
    ----------
    field, scenario
        As for :class:`~auvplan.env.fleet.FleetEnv` (the scenario may also be the path of a scenario YAML).
    observation
        ``"local"`` (``{frame, local, self}``) or ``"summary"`` (with ``summary`` ``(3, 4, 4, 4)``, the coarse
        global frame: :mod:`auvplan.env.views`).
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

    def __init__(self, field: xr.Dataset, scenario: Scenario | str | Path, render_mode: str | None = None,
                 observation: str = "local"):
        if render_mode is not None:
            raise ValueError(f"render_mode: the fleet environment renders nothing, got {render_mode!r}")
        self.fleet = FleetEnv(*opened(field, scenario), n_envs=1)
        self.view = SummaryView(self.fleet.global_frames, checked_view(observation, ("local", "summary")) == "summary")
        self.observation_space = self.view.space(self.fleet.single_observation_space)
        self.action_space = self.fleet.single_action_space

    def _single(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {key: value[0] for key, value in self.view(obs).items()}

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


if ENV_ID not in gymnasium.registry:
    gymnasium.register(ENV_ID, entry_point="auvplan.env.gymnasium:JointFleetEnv", vector_entry_point="auvplan.env.vector:FleetVectorEnv")
