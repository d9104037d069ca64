"""Gymnasium spaces of the fleet environment, bounded by what its observations can actually hold.

Bounds are tight, not ±inf: the field channels (RankGauss temperature, RankGauss gradient, water
mask) are bounded per channel by the field's own minimum and maximum (RankGauss values lie within
about ±5.2), with 0 included wherever a patch can reach land or the border; occupancy is 0 or 1;
the self features by their definitions (:meth:`~auvplan.env.observation.Observer.self_state`): position
within the scenario's region, cos and sin of the heading in [−1, 1], pitch / 30° within ±1 (or the
scenario's initial pitch, if steeper) and progress in [0, 1].
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.observation import Observer


def channel_bounds(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel minimum and maximum of ``frames`` ``(T, C, ...)``: two ``(C,)`` float32 arrays."""
    axes = (0,) + tuple(range(2, frames.ndim))
    return frames.min(axis=axes), frames.max(axis=axes)


def _box(low: np.ndarray, high: np.ndarray, shape: tuple[int, ...]) -> spaces.Box:
    """A float32 box of ``shape`` whose bounds broadcast from ``low`` and ``high`` (trailing dimensions)."""
    low, high = (np.broadcast_to(np.asarray(b, np.float32), shape).copy() for b in (low, high))
    return spaces.Box(low=low, high=high, dtype=np.float32)


def global_space(observer: Observer) -> spaces.Box:
    """``(3, L, H, W)``: one frame of ``observer.global_frames``."""
    low, high = channel_bounds(observer.global_frames)
    return _box(low[:, None, None, None], high[:, None, None, None], observer.global_frames.shape[1:])


def summary_space(summary: np.ndarray, lead: tuple[int, ...] = ()) -> spaces.Box:
    """``lead + (3, l, h, w)``: one frame of the coarse summary ``summary`` ``(T, 3, l, h, w)``
    (:func:`~auvplan.env.observation.summary_frames`), bounded per channel by its values."""
    low, high = channel_bounds(summary)
    return _box(low[:, None, None, None], high[:, None, None, None], lead + summary.shape[1:])


def local_space(observer: Observer, lead: tuple[int, ...] = ()) -> spaces.Box:
    """``lead + (3, 5, 5, 5)``: local patches; their border and land cells read 0, occupancy is 0 or 1."""
    low, high = channel_bounds(observer.padded)  # the padded field: includes the zero border a patch can reach
    low[2], high[2] = 0.0, 1.0  # the patches' third channel is occupancy, not the water mask
    return _box(low[:, None, None, None], high[:, None, None, None], lead + observer.patch_shape)


def self_bounds(observer: Observer, pitch_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """``(7,)`` lower and upper bounds of :data:`~auvplan.env.observation.SELF_FEATURES`, computed as the features are
    (``pitch_deg``: the fleet's initial pitch)."""
    pitch = max(1.0, abs(np.deg2rad(pitch_deg) / np.deg2rad(30.0)))
    low = np.concatenate([observer.obstacles.region_lo / observer.extent, [-1.0, -1.0, -pitch, 0.0]])
    high = np.concatenate([observer.obstacles.region_hi / observer.extent, [1.0, 1.0, pitch, 1.0]])
    return low, high


def self_space(observer: Observer, pitch_deg: float, lead: tuple[int, ...] = ()) -> spaces.Box:
    """``lead + (7,)``: the self features."""
    low, high = self_bounds(observer, pitch_deg)
    return _box(low, high, lead + low.shape)


def observation_space(observer: Observer, n_auv: int, pitch_deg: float) -> spaces.Dict:
    """One environment's observation: ``frame`` (``Discrete(steps + 1)``), ``local`` ``(n_auv, 3, 5, 5, 5)``,
    ``self`` ``(n_auv, 7)``."""
    return spaces.Dict({
        "frame": spaces.Discrete(observer.steps + 1),
        "local": local_space(observer, (n_auv,)),
        "self": self_space(observer, pitch_deg, (n_auv,)),
    })


def joint_action_space(shape: tuple[int, ...]) -> spaces.MultiDiscrete:
    """Actions in 0..80 of ``shape``: ``(n_auv,)`` for one environment, ``(n_envs, n_auv)`` for all."""
    return spaces.MultiDiscrete(np.full(shape, N_ACTIONS))
