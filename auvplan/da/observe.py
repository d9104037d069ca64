"""The observation model: the operator H (a gridded field at scattered (time, depth, lat, lon) points)
and its noise, in one object, :class:`ObsModel`, that both the twin experiment's simulated
samples (``plan``'s ``temp_obs``, ``assimilate`` of paths without them, ``cycle``) and the
filters' R (:meth:`auvplan.da.methods.Filter.obs_model`) come from.

Linear in time and trilinear in space (16 surrounding grid values), NaN-aware: weights are
renormalised over the corners that are water, so a sample beside the coast or the seabed
takes the water values next to it instead of becoming NaN. Points outside the grid take the
nearest edge value; a point with no water corner at all is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr


@dataclass(frozen=True)
class ObsModel:
    """H, the field sampled at points (:func:`sample`), with Gaussian noise of standard deviation ``error`` (°C): R = error² I."""

    error: float = 0.1

    def simulate(self, truth: xr.DataArray, time: np.ndarray, depth: np.ndarray, lat: np.ndarray, lon: np.ndarray,
                 rng: np.random.Generator) -> np.ndarray:
        """Observations of ``truth`` ``(time, depth, lat, lon)`` at points (arrays of one shape): H(truth) plus noise, °C
        (NaN where the point has no water corner)."""
        values = sample(truth, time, depth, lat, lon)
        return values + rng.normal(0.0, self.error, values.shape)

    def variances(self, p: int) -> np.ndarray:
        """``(p,)`` the diagonal of R, °C²."""
        return np.full(p, self.error**2)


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
    axes = (seconds, field.depth.values, field.lat.values, field.lon.values)
    brackets = brackets_of(axes, (t_points, *(np.asarray(a, float) for a in (depth, lat, lon))))
    total = np.zeros(values.shape[:-4] + np.shape(lat))
    weight = np.zeros_like(total)
    for index, w in corners(brackets, np.shape(lat)):
        corner_values = values[(..., *index)]
        water = np.isfinite(corner_values)
        total += np.where(water, corner_values, 0.0) * w
        weight += water * w
    return finish(total, weight)


def brackets_of(axes: tuple[np.ndarray, ...], points: tuple[np.ndarray, ...]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`_bracket` of each point coordinate on its axis (time as float seconds)."""
    return [_bracket(axis, values) for axis, values in zip(axes, points)]


def corners(brackets: list, shape: tuple) -> list[tuple[list[np.ndarray], np.ndarray]]:
    """The 16 corners of the points: grid indices per axis and multilinear weight, in a fixed order."""
    out = []
    for corner in range(16):
        index, w = [], np.ones(shape)
        for axis, (lower, upper, frac) in enumerate(brackets):
            high = (corner >> axis) & 1
            index.append(upper if high else lower)
            w = w * (frac if high else 1.0 - frac)
        out.append((index, w))
    return out


def finish(total: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """Weighted sums over water corners → values (NaN where no corner is water)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(weight > 1e-12, total / np.maximum(weight, 1e-300), np.nan)


class WaterSampler:
    """:func:`sample` of state vectors ``(N, n)`` (the water cells of one frame) at fixed points, with the
    corners found once: the same arithmetic as :func:`sample` on the frame, without building the grid.

    ``axes`` are the frame's ``(depth, lat, lon)``; ``water`` ``(depth, lat, lon)`` bool numbers the state.
    """

    def __init__(self, axes: tuple[np.ndarray, ...], water: np.ndarray, depth: np.ndarray, lat: np.ndarray, lon: np.ndarray):
        number = np.full(water.shape, -1, np.intp)
        number[water] = np.arange(int(water.sum()))
        single = np.zeros(1)  # one frame: the time bracket has weight 0 on its upper corner
        brackets = brackets_of((single, *axes), (np.zeros(np.shape(lat)), depth, lat, lon))
        self._corners = [(number[tuple(index[1:])], w) for index, w in corners(brackets, np.shape(lat))]

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """``(N, p)`` values at the points."""
        total = np.zeros((X.shape[0],) + self._corners[0][1].shape)
        weight = np.zeros_like(total)
        for column, w in self._corners:
            corner_values = np.where(column >= 0, X[:, np.maximum(column, 0)], np.nan)
            water = np.isfinite(corner_values)
            total += np.where(water, corner_values, 0.0) * w
            weight += water * w
        return finish(total, weight)
