"""A PettingZoo ``ParallelEnv`` over one :class:`~auvplan.env.fleet.FleetEnv` environment.

Lets other multi-agent libraries drive the fleet: agents ``auv_0 … auv_{n-1}``, each with a
``Discrete(81)`` action and, in PettingZoo's action-mask convention (that of its classic games and
its API test, which TorchRL's ``PettingZooWrapper`` and Mava's wrappers read), the observation
``{"observation": {"global", "local", "self"}, "action_mask"}``: ``global`` is the current frame of
the global field (a view, not a copy), ``action_mask`` the agent's row of
:meth:`~auvplan.env.fleet.FleetEnv.action_mask` as int8 (1 = the move is neither blocked nor
leaves the region). :meth:`ParallelFleetEnv.state` is the global state of centralised critics
and value mixers (MAPPO, QMIX). Bounds are tight (:mod:`auvplan.env.spaces`). Build one with
:func:`parallel_env`, PettingZoo's factory name. Needs the optional extra ``pip install 'auvplan[marl]'``.

``observation="local"`` (or ``"summary"``) leaves the field out of the agents' observations: each
carries ``frame`` (the index into ``fleet.global_frames``), its patch and self state (and a coarse
summary of the frame), 383 (575) numbers instead of 92,639 on the demo grid, which is what
multi-agent libraries copy into every agent's tensors and replay buffers; the field is then
in :meth:`ParallelFleetEnv.state` once, or read by index (:mod:`auvplan.env.views`).
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from gymnasium import spaces
from pettingzoo import ParallelEnv

from auvplan.env.fleet import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.scenario import Scenario
from auvplan.env.spaces import global_space, local_space, self_bounds, self_space
from auvplan.env.views import VIEWS, SummaryView, checked_view


class ParallelFleetEnv(ParallelEnv):
    """The fleet as a PettingZoo parallel environment (one environment, ``n_auv`` agents).

    Parameters
    ----------
    field, scenario, seed
        As for :class:`~auvplan.env.fleet.FleetEnv` (``seed``: the start jitter's generator).
    observation
        What an agent's ``observation`` holds besides ``local`` and ``self``: ``"global"`` (the current frame of the field,
        the default), ``"local"`` (``frame``, its index) or ``"summary"`` (``frame`` and the coarse ``summary``
        ``(3, 4, 4, 4)``); see :mod:`auvplan.env.views`.
    render_mode
        PettingZoo's argument; nothing is rendered, so only ``None`` is accepted.

    Notes
    -----
    Every agent acts at every step and all end together after the scenario's last move, as
    terminated (the mission's end, not a time limit: docs/environment.md, "Episode"); each
    agent's ``infos`` carry its reward components and track (the per-AUV keys of
    :meth:`~auvplan.env.fleet.FleetEnv.step`'s info).
    """

    metadata = {"name": "auvplan_fleet_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(self, field: xr.Dataset, scenario: Scenario, seed: int | None = None, render_mode: str | None = None,
                 observation: str = "global"):
        if render_mode is not None:
            raise ValueError(f"render_mode: the fleet environment renders nothing, got {render_mode!r}")
        self.fleet = FleetEnv(field, scenario, n_envs=1, seed=seed)
        self.view = checked_view(observation, VIEWS)
        self.summary = SummaryView(self.fleet.global_frames, self.view == "summary")
        self.possible_agents = [f"auv_{i}" for i in range(self.fleet.n_auv)]
        self.agents: list[str] = []
        self.render_mode = None
        self.observation_spaces = {agent: self._observation_space() for agent in self.possible_agents}
        self.action_spaces = {agent: spaces.Discrete(N_ACTIONS) for agent in self.possible_agents}
        self.state_space = self._state_space()
        self._obs: dict[str, np.ndarray] | None = None

    def _observation_space(self) -> spaces.Dict:
        observer, pitch = self.fleet.observer, self.fleet.scenario.fleet.pitch_deg
        own = {"local": local_space(observer), "self": self_space(observer, pitch)}
        if self.view == "global":
            observation = spaces.Dict({"global": global_space(observer), **own})
        else:
            observation = self.summary.space(spaces.Dict({"frame": spaces.Discrete(self.fleet.steps + 1), **own}))
        return spaces.Dict({"observation": observation, "action_mask": spaces.Box(0, 1, (N_ACTIONS,), np.int8)})

    def _state_space(self) -> spaces.Box:
        """The bounds of :meth:`state`: the global frame's, then each AUV's self features'."""
        frame, (low, high) = global_space(self.fleet.observer), self_bounds(self.fleet.observer, self.fleet.scenario.fleet.pitch_deg)
        n = self.fleet.n_auv
        return spaces.Box(np.concatenate([frame.low.ravel(), np.tile(low, n)]).astype(np.float32),
                          np.concatenate([frame.high.ravel(), np.tile(high, n)]).astype(np.float32), dtype=np.float32)

    def observation_space(self, agent: str) -> spaces.Dict:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self.action_spaces[agent]

    def state(self) -> np.ndarray:
        """The global state, ``(3 · L · H · W + 7 · n_auv,)`` float32: the current frame of ``global_frames``
        (channels temperature, gradient, water mask; C order over (channel, layer, lat, lon)), then the
        self features of ``auv_0``, ``auv_1``, … (:data:`~auvplan.env.observation.SELF_FEATURES`)."""
        if self._obs is None:
            raise RuntimeError("no state before reset()")
        frame = self.fleet.global_frames[self._obs["frame"][0]]
        return np.concatenate([frame.ravel(), self._obs["self"][0].ravel()])

    def _split(self, obs: dict[str, np.ndarray]) -> dict[str, dict]:
        self._obs = obs
        if self.view == "global":
            shared = {"global": self.fleet.global_frames[obs["frame"][0]]}
        else:
            shared = {key: value[0] for key, value in self.summary({"frame": obs["frame"]}).items()}
        mask = self.fleet.action_mask()[0].astype(np.int8)
        return {
            agent: {"observation": {**shared, "local": obs["local"][0, i], "self": obs["self"][0, i]}, "action_mask": mask[i]}
            for i, agent in enumerate(self.possible_agents)
            if agent in self.agents
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Gymnasium's ``options`` are accepted and ignored (none is defined)."""
        self.agents = list(self.possible_agents)
        obs, _ = self.fleet.reset(seed=seed)
        return self._split(obs), {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, int]):
        chosen = np.array([[int(actions[agent]) for agent in self.possible_agents]])
        obs, reward, terminated, truncated, info = self.fleet.step(chosen)
        observations = self._split(obs)
        rewards = {agent: float(reward[0, i]) for i, agent in enumerate(self.possible_agents)}
        terminations = {agent: bool(terminated[0]) for agent in self.agents}
        truncations = {agent: bool(truncated[0]) for agent in self.agents}
        infos = {
            agent: {key: value[0, i] for key, value in info.items() if np.ndim(value) == 2}
            for i, agent in enumerate(self.possible_agents)
        }
        if terminated[0] or truncated[0]:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None


def parallel_env(field: xr.Dataset, scenario: Scenario, seed: int | None = None, **kw) -> ParallelFleetEnv:
    """PettingZoo's factory: ``parallel_env(field, scenario, seed)`` is ``ParallelFleetEnv(field, scenario, seed, **kw)``."""
    return ParallelFleetEnv(field, scenario, seed=seed, **kw)
