"""A PettingZoo ``ParallelEnv`` over one :class:`~auvplan.env.fleet.FleetEnv` environment.

Lets other multi-agent libraries drive the fleet: agents ``auv_0 … auv_{n-1}``, each with a
``Dict`` observation (``global``: the current frame of the global field, a view, not a copy;
``local``; ``self``) and a ``Discrete(81)`` action. Needs the optional extra
``pip install 'auvplan[marl]'``.
"""

from __future__ import annotations

import functools

import numpy as np
import xarray as xr
from gymnasium import spaces
from pettingzoo import ParallelEnv

from auvplan.env.fleet import PATCH, SELF_FEATURES, FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.scenario import Scenario


class ParallelFleetEnv(ParallelEnv):
    """The fleet as a PettingZoo parallel environment (one environment, ``n_auv`` agents)."""

    metadata = {"name": "auvplan_fleet_v0", "render_modes": []}

    def __init__(self, field: xr.Dataset, scenario: Scenario, seed: int | None = None):
        self.fleet = FleetEnv(field, scenario, n_envs=1, seed=seed)
        self.possible_agents = [f"auv_{i}" for i in range(self.fleet.n_auv)]
        self.agents: list[str] = []
        self.render_mode = None
        unbounded = functools.partial(spaces.Box, low=-np.inf, high=np.inf, dtype=np.float32)
        observation = spaces.Dict({
            "global": unbounded(shape=self.fleet.global_frames.shape[1:]),
            "local": unbounded(shape=(3, PATCH, PATCH, PATCH)),
            "self": unbounded(shape=(len(SELF_FEATURES),)),
        })
        self._spaces = {agent: (observation, spaces.Discrete(N_ACTIONS)) for agent in self.possible_agents}

    def observation_space(self, agent: str) -> spaces.Dict:
        return self._spaces[agent][0]

    def action_space(self, agent: str) -> spaces.Discrete:
        return self._spaces[agent][1]

    def _split(self, obs: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
        frame = self.fleet.global_frames[obs["frame"][0]]
        return {
            agent: {"global": frame, "local": obs["local"][0, i], "self": obs["self"][0, i]}
            for i, agent in enumerate(self.possible_agents)
            if agent in self.agents
        }

    def reset(self, seed: int | None = None, options: dict | None = None):
        self.agents = list(self.possible_agents)
        obs = self._split(self.fleet.reset(seed=seed))
        return obs, {agent: {} for agent in self.agents}

    def step(self, actions: dict[str, int]):
        chosen = np.array([[int(actions[agent]) for agent in self.possible_agents]])
        obs, reward, done, info = self.fleet.step(chosen)
        observations = self._split(obs)
        rewards = {agent: float(reward[0, i]) for i, agent in enumerate(self.possible_agents)}
        terminations = {agent: bool(done) for agent in self.agents}
        truncations = {agent: False for agent in self.agents}
        infos = {
            agent: {key: value[0, i] for key, value in info.items() if np.ndim(value) == 2}
            for i, agent in enumerate(self.possible_agents)
        }
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None
