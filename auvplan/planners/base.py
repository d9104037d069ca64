"""The planner interface and the rollout that turns a planner into AUV paths."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from auvplan.env import FleetEnv
from auvplan.env.rewards import TERMS

# per-step info keys kept in a rollout (each (n_auv,) per step)
TRACKED = ("lon", "lat", "depth", "layer", "heading", *TERMS, "collided", "out_of_range", "distance_km", "ground_speed_kmh")


class Planner(Protocol):
    """Chooses one action per AUV each step."""

    name: str

    def reset(self, env: FleetEnv) -> None:
        """Prepare for a new episode of ``env``."""

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """``(n_envs, n_auv)`` actions for the current observation."""


@dataclass
class Rollout:
    """One episode of one environment: per-AUV arrays over the samples (step 0 = the start).

    ``track[key]`` is ``(n_auv, steps + 1)`` for every key of :data:`TRACKED`, plus
    ``reward`` and ``action`` (step 0: NaN and −1); ``compute_seconds`` is the planner's time.
    """

    planner: str
    track: dict[str, np.ndarray]
    frames: np.ndarray
    compute_seconds: float


def rollout(env: FleetEnv, planner: Planner) -> Rollout:
    """Run one episode of the first environment of ``env`` with ``planner``."""
    obs, _ = env.reset()
    first = {key: np.zeros(env.n_auv) for key in TRACKED}  # the start sample: no move, no reward parts
    geo = env.grid.to_geo(env.pos[0])
    first.update({key: geo[key] for key in ("lon", "lat", "depth", "layer")}, heading=np.rad2deg(env.heading[0]))
    rows = [first]
    rewards, actions = [np.full(env.n_auv, np.nan)], [np.full(env.n_auv, -1)]
    tic = time.perf_counter()
    planner.reset(env)  # e.g. the learned planner's global encoding: part of its computation time
    compute = time.perf_counter() - tic
    done = False
    while not done:
        tic = time.perf_counter()
        chosen = planner.act(env, obs)
        compute += time.perf_counter() - tic
        obs, reward, terminated, truncated, info = env.step(chosen)
        done = bool((terminated | truncated).all())
        rows.append({key: np.asarray(info[key])[0] for key in TRACKED})
        rewards.append(reward[0])
        actions.append(chosen[0])
    track = {key: np.stack([row[key] for row in rows], axis=1) for key in TRACKED}
    track["reward"] = np.stack(rewards, axis=1)
    track["action"] = np.stack(actions, axis=1)
    return Rollout(planner.name, track, np.arange(len(rows)), compute)
