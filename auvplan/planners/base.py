"""The planner interface and the rollout that turns a planner into AUV paths."""

from __future__ import annotations

import time
from collections.abc import Callable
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


def rollout(env: FleetEnv, planner: Planner, on_progress: Callable[[int, int, str], None] | None = None) -> Rollout:
    """Run one episode of the first environment of ``env`` with ``planner``.

    ``on_progress(done, total, what)`` (for progress bars) counts the AUVs' moves chosen, of ``steps × n_auv``: it is called
    after each step and, for a planner that chooses AUV by AUV (one with an ``on_auv`` attribute, e.g. info-rollout), after
    each AUV's move; ``what`` says which step (and AUV) comes next.
    """
    report = on_progress or (lambda done, total, what: None)
    total = env.steps * env.n_auv
    if hasattr(planner, "on_auv"):
        planner.on_auv = lambda i: report(env.t * env.n_auv + i + 1, total, f"step {env.t + 1}/{env.steps}, AUV {i + 2}/{env.n_auv}"
                                          if i + 1 < env.n_auv else f"step {env.t + 1}/{env.steps} chosen")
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
        report(env.t * env.n_auv, total, f"step {env.t + 1}/{env.steps}" if not done else "sampling")
    track = {key: np.stack([row[key] for row in rows], axis=1) for key in TRACKED}
    track["reward"] = np.stack(rewards, axis=1)
    track["action"] = np.stack(actions, axis=1)
    return Rollout(planner.name, track, np.arange(len(rows)), compute)
