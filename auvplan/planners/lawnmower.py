"""A boustrophedon ("lawnmower") survey: east–west lanes across the region, the lanes split
between the AUVs, flown at the fleet's speed and the start layer.

Each AUV gets a band of latitude; its lanes are one step length (speed · Δt) apart, starting at
the band's edge nearest its start and beginning on the side of the region it starts from.
Each step it turns (at most ±30°) towards its next waypoint, level; when that move is
blocked by land, seabed or an obstacle, or would leave the region, it takes the free action
closest to it (the smallest detour, then the smallest pitch), so the pattern bends around
what it meets as far as a fixed pattern can.
"""

from __future__ import annotations

import numpy as np

from auvplan.env import FleetEnv
from auvplan.env.kinematics import ANGLES_DEG, action_index, wrap_angle


class LawnmowerPlanner:
    """Fixed survey lanes per AUV; see the module docstring."""

    name = "lawnmower"
    sampling = None  # the sampling term it optimises (None: the scenario's)

    def __init__(self, seed: int | None = None):
        del seed  # deterministic
        self.waypoints: list[np.ndarray] = []
        self.next: np.ndarray = np.zeros(0, int)

    def reset(self, env: FleetEnv) -> None:
        lo, hi = env.obstacles.region_lo, env.obstacles.region_hi
        spacing = env.scenario.fleet.speed_kmh * env.dt_h / env.grid.dy_km  # one step, in lat cells
        inset = min(spacing, 0.25 * (hi[0] - lo[0]))  # turn before the edge: a U-turn takes ~6 steps of ±30°
        west, east, middle = lo[0] + inset, hi[0] - inset, 0.5 * (lo[0] + hi[0])
        starts = env.pos[0]
        edges = np.linspace(lo[1], hi[1], env.n_auv + 1)
        self.waypoints = [np.zeros((0, 2))] * env.n_auv
        for band, auv in enumerate(np.argsort(starts[:, 1])):  # bands follow the start latitudes
            y0, y1 = edges[band], edges[band + 1]
            lanes = np.arange(y0 + 0.5 * spacing, y1, spacing) if y1 - y0 > spacing else np.array([0.5 * (y0 + y1)])
            if abs(starts[auv, 1] - y1) < abs(starts[auv, 1] - y0):
                lanes = lanes[::-1]
            east_first = starts[auv, 0] > middle
            route = []
            for k, y in enumerate(lanes):
                first, last = (east, west) if (k % 2 == 0) == east_first else (west, east)
                route += [(first, y), (last, y)]
            self.waypoints[auv] = np.array(route)
        self.next = np.zeros(env.n_auv, int)

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        pos, heading = env.pos[0], env.heading[0]
        yaws = np.deg2rad(ANGLES_DEG)
        actions = np.empty((env.n_envs, env.n_auv), int)
        reach = 0.5 * env.scenario.fleet.speed_kmh * env.dt_h / env.grid.dy_km
        for auv in range(env.n_auv):  # a handful of AUVs: the per-AUV loop is not a hot path
            route = self.waypoints[auv]
            while self.next[auv] < len(route) - 1 and np.hypot(*(route[self.next[auv]] - pos[auv, :2])) < reach:
                self.next[auv] += 1
            dx, dy = route[self.next[auv]] - pos[auv, :2]
            bearing = np.arctan2(dy * env.grid.dy_km, dx * env.grid.dx_km(pos[auv, 1]))
            wanted = wrap_angle(bearing - heading[auv])
            # all 81 actions, the wanted turn at level first, then ever larger detours and pitches
            cost = np.abs(wrap_angle(yaws - wanted))[None, :] + 0.01 * np.abs(yaws)[:, None]  # [pitch, yaw]
            candidates = np.argsort(cost.ravel(), kind="stable")
            move = env.transition(np.broadcast_to(pos[auv], (candidates.size, 3)), np.full(candidates.size, heading[auv]), candidates, env.t)
            free = np.flatnonzero(move["moved"])
            # boxed in: keep turning as hard as allowed, always the same way, until a move is free
            actions[:, auv] = candidates[free[0]] if free.size else action_index(0.0, 30.0)
        return actions
