"""The observation operator: a gridded field at scattered (time, depth, lat, lon) points.

Linear in time and trilinear in space (16 surrounding grid values), NaN-aware: weights are
renormalised over the corners that are water, so a sample beside the coast or the seabed
takes the water values next to it instead of becoming NaN. Points outside the grid take the
nearest edge value; a point with no water corner at all is NaN.
"""

from __future__ import annotations

import numpy as np
import xarray as xr


def _bracket(axis: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower index, upper index and the upper weight of each value on an ascending axis (clamped)."""
    axis = np.asarray(axis, dtype=float)
    if axis.size == 1:
        zeros = np.zeros(values.shape, np.intp)
        return zeros, zeros, np.zeros(values.shape)
    x = np.clip(values, axis[0], axis[-1])
    upper = np.clip(np.searchsorted(axis, x, side="right"), 1, axis.size - 1)
    lower = upper - 1
    return lower, upper, (x - axis[lower]) / (axis[upper] - axis[lower])


def sample(field: xr.DataArray, time: np.ndarray, depth: np.ndarray, lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """Values of ``field`` ``(time, depth, lat, lon)`` at points (all arrays of one shape).

    ``field`` may carry extra leading dims (e.g. ``member``); the result then has them first:
    ``(*leading, *points.shape)``.
    """
    values = field.transpose(..., "time", "depth", "lat", "lon").values
    seconds = field.time.values.astype("datetime64[ns]").astype(np.int64) / 1e9
    t_points = np.asarray(time).astype("datetime64[ns]").astype(np.int64) / 1e9
    brackets = [
        _bracket(seconds, t_points),
        _bracket(field.depth.values, np.asarray(depth, float)),
        _bracket(field.lat.values, np.asarray(lat, float)),
        _bracket(field.lon.values, np.asarray(lon, float)),
    ]
    total = np.zeros(values.shape[:-4] + np.shape(lat))
    weight = np.zeros_like(total)
    for corner in range(16):
        index, w = [], np.ones(np.shape(lat))
        for axis, (lower, upper, frac) in enumerate(brackets):
            high = (corner >> axis) & 1
            index.append(upper if high else lower)
            w = w * (frac if high else 1.0 - frac)
        corner_values = values[(..., *index)]
        water = np.isfinite(corner_values)
        total += np.where(water, corner_values, 0.0) * w
        weight += water * w
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight > 1e-12, total / np.maximum(weight, 1e-300), np.nan)
