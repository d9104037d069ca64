"""Actions and Eq. 4: from (pitch, yaw change) and currents to a displacement in km.

Action index ``a`` in 0..80 is ``pitch_index * 9 + yaw_index``; both indices count from
−30° to +30° in 7.5° steps, so 40 is level and straight on. Pitch is absolute (positive dives
towards deeper layers); yaw is a turn relative to the heading, which is measured
counter-clockwise from east (so ``cos ψ`` points east and ``sin ψ`` north, as in Eq. 4).
"""

from __future__ import annotations

import numpy as np

ANGLES_DEG = np.arange(-30.0, 30.0 + 1e-9, 7.5)  # 9 values
N_ANGLES = ANGLES_DEG.size
N_ACTIONS = N_ANGLES * N_ANGLES
STRAIGHT_ON = (N_ANGLES // 2) * N_ANGLES + N_ANGLES // 2  # 40


def action_index(pitch_deg: float, yaw_deg: float) -> int:
    """The action for a pitch and a yaw change, each one of :data:`ANGLES_DEG`."""
    pitch_i, yaw_i = np.flatnonzero(ANGLES_DEG == pitch_deg), np.flatnonzero(ANGLES_DEG == yaw_deg)
    if pitch_i.size != 1 or yaw_i.size != 1:
        raise ValueError(f"pitch and yaw must be among {ANGLES_DEG.tolist()}, got {pitch_deg}, {yaw_deg}")
    return int(pitch_i[0] * N_ANGLES + yaw_i[0])


def decode(actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pitch and yaw change (radians) of integer actions (any shape)."""
    actions = np.asarray(actions)
    if actions.dtype.kind not in "iu" or actions.min(initial=0) < 0 or actions.max(initial=0) >= N_ACTIONS:
        raise ValueError(f"actions must be integers in 0..{N_ACTIONS - 1}")
    angles = np.deg2rad(ANGLES_DEG)
    return angles[actions // N_ANGLES], angles[actions % N_ANGLES]


def displacement_km(speed_kmh, pitch, heading, current_kmh: tuple[np.ndarray, np.ndarray], dt_h: float) -> np.ndarray:
    """Eq. 4: ``[..., 3]`` east, north and downward displacement in km over ``dt_h`` hours.

    ``x += (v cosϑ cosψ + v_cx) Δt``, ``y += (v cosϑ sinψ + v_cy) Δt``, ``z += v sinϑ Δt``
    (no vertical current).
    """
    u, v = current_kmh
    east = (speed_kmh * np.cos(pitch) * np.cos(heading) + u) * dt_h
    north = (speed_kmh * np.cos(pitch) * np.sin(heading) + v) * dt_h
    down = speed_kmh * np.sin(pitch) * dt_h * np.ones_like(east)
    return np.stack([east, north, down], axis=-1)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle in radians wrapped to [−π, π)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi
