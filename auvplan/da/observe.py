"""The observation model and the instrument, kept apart as in the sea.

* :class:`ObsModel` – what a filter *assumes*: the operator H (a gridded field at scattered
  (time, depth, lat, lon) points) and its R (:meth:`auvplan.da.methods.Filter.obs_model`);
* :class:`Sensor` – what the simulated AUV *measures* (``plan``'s ``temp_obs``, ``assimilate``
  of paths without them, its twins, ``cycle``): the truth where the vehicle really was (its
  navigation off by a position error), plus the instrument's bias and noise. Its errors reach
  the samples, never the filter's R.

Linear in time and trilinear in space (16 surrounding grid values), NaN-aware: weights are
renormalised over the corners that are water, so a sample beside the coast or the seabed
takes the water values next to it instead of becoming NaN. Points outside the grid take the
nearest edge value; a point with no water corner at all is NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from auvplan.geo import KM_PER_DEG


@dataclass(frozen=True)
class ObsModel:
    """H, the field sampled at points (:func:`sample`), with Gaussian noise of standard deviation ``error`` (°C): R = error² I."""

    error: float = 0.1

    def variances(self, p: int) -> np.ndarray:
        """``(p,)`` the diagonal of R, °C²."""
        return np.full(p, self.error**2)


BIAS_LIMIT = 5.0  # °C: a larger sensor bias is not a calibration error but a broken instrument


@dataclass(frozen=True)
class Sensor:
    """The simulated instrument and its navigation (defaults: docs/assimilation.md, "Samples as from the sea").

    Attributes
    ----------
    noise : float
        Standard deviation of the temperature noise, °C (an AUV CTD: ~0.01).
    bias : float
        Constant temperature offset, °C (0: a calibrated sensor).
    position_error_m : float
        Standard deviation of the horizontal position error per axis, m: the AUV is that far from where its
        dead reckoning puts it (and where its paths file says it sampled).
    depth_error_m : float
        Standard deviation of the depth error, m (the pressure sensor).
    """

    noise: float = 0.01
    bias: float = 0.0
    position_error_m: float = 100.0
    depth_error_m: float = 0.5

    def problems(self) -> list[str]:
        """One message per invalid value, each starting with its key."""
        found = [f"{key}: must be a non-negative number, got {getattr(self, key)}"
                 for key in ("noise", "position_error_m", "depth_error_m") if not (np.isfinite(getattr(self, key)) and getattr(self, key) >= 0)]
        found += [f"{key}: must be at most {limit:g}, got {getattr(self, key)}" for key, limit in
                  (("noise", BIAS_LIMIT), ("position_error_m", 50_000.0), ("depth_error_m", 500.0))
                  if np.isfinite(getattr(self, key)) and getattr(self, key) > limit]
        if not (np.isfinite(self.bias) and abs(self.bias) <= BIAS_LIMIT):
            found.append(f"bias: must be a number between -{BIAS_LIMIT:g} and {BIAS_LIMIT:g} °C, got {self.bias}")
        return found

    def measure(self, truth: xr.DataArray, time: np.ndarray, depth: np.ndarray, lat: np.ndarray, lon: np.ndarray,
                rng: np.random.Generator) -> np.ndarray:
        """What the sensor reads at the points it believes it sampled (arrays of one shape), °C.

        The true positions are the believed ones plus Gaussian errors (depth kept ≥ 0; no draws when an error is 0);
        the value is :func:`sample` of ``truth`` there, plus ``bias`` and Gaussian ``noise`` (NaN where no water corner).
        """
        lat, lon, depth = (np.asarray(a, float) for a in (lat, lon, depth))
        if self.position_error_m > 0:
            north, east = rng.normal(0.0, self.position_error_m / 1000.0, (2, *lat.shape))
            lat, lon = lat + north / KM_PER_DEG, lon + east / (KM_PER_DEG * np.cos(np.deg2rad(lat)))
        if self.depth_error_m > 0:
            depth = np.abs(depth + rng.normal(0.0, self.depth_error_m, depth.shape))
        values = sample(truth, time, depth, lat, lon)
        return values + self.bias + rng.normal(0.0, self.noise, values.shape)

    def attrs(self) -> dict[str, float]:
        """As NetCDF attributes of the samples."""
        return {"sensor_noise_degC": self.noise, "sensor_bias_degC": self.bias, "sensor_position_error_m": self.position_error_m,
                "sensor_depth_error_m": self.depth_error_m}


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
