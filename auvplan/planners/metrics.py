"""The paper's Table 5 path metrics, per AUV and for the fleet.

Per AUV: ``reward`` (Σ over the moves), ``travel_length_km`` (Σ of the distances actually
covered), ``travel_time_h`` (moves actually made × Δt: blocked moves cover no ground),
``avg_speed_kmh`` (length / time: the average observation (ground) speed),
``reward_per_hour`` (reward / time) and ``computation_time_s`` (the planner's time, split
evenly). Fleet: the total reward, the mean length, time and speed over the AUVs, the total
reward per mean hour (which is how the paper's 416 / 121.1 h = 3.44 reads) and the planner's
whole time.
"""

from __future__ import annotations

import numpy as np

from auvplan.planners.base import Rollout

METRICS = ("reward", "travel_length_km", "avg_speed_kmh", "travel_time_h", "reward_per_hour", "computation_time_s")
METRIC_UNITS = {"reward": "1", "travel_length_km": "km", "avg_speed_kmh": "km h-1", "travel_time_h": "h", "reward_per_hour": "h-1",
                "computation_time_s": "s"}


def _ratio(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.asarray(b) > 0, np.asarray(a) / np.maximum(b, 1e-300), np.nan)


def path_metrics(rollout: Rollout, dt_h: float) -> dict[str, dict[str, float]]:
    """``{"auv_0": {metric: value}, …, "fleet": {…}}`` for one rollout with moves of ``dt_h`` hours."""
    track = rollout.track
    reward = np.nansum(track["reward"][:, 1:], axis=1)
    length = track["distance_km"][:, 1:].sum(axis=1)
    blocked = (track["collided"][:, 1:] > 0) | (track["out_of_range"][:, 1:] > 0)
    hours = (~blocked).sum(axis=1) * dt_h
    n = reward.size
    per_auv = {
        f"auv_{i}": {
            "reward": float(reward[i]), "travel_length_km": float(length[i]), "avg_speed_kmh": float(_ratio(length[i], hours[i])),
            "travel_time_h": float(hours[i]), "reward_per_hour": float(_ratio(reward[i], hours[i])),
            "computation_time_s": rollout.compute_seconds / n,
        }
        for i in range(n)
    }
    fleet = {
        "reward": float(reward.sum()), "travel_length_km": float(length.mean()), "avg_speed_kmh": float(_ratio(length.sum(), hours.sum())),
        "travel_time_h": float(hours.mean()), "reward_per_hour": float(_ratio(reward.sum(), hours.mean())),
        "computation_time_s": rollout.compute_seconds,
    }
    return {**per_auv, "fleet": fleet}
