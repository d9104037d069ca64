"""Prior ensembles from what a user has: a longer series of the product, forecast issues, or one forecast.

Three ways, each giving ``(member, time, depth, lat, lon)`` temperatures (°C, land NaN) over the
window's frames:

* :func:`series_members` — the stationary ensemble of Ensemble Optimal Interpolation (Evensen
  2003; Oke et al. 2002): anomalies of a longer series of the same product about its running
  mean, taken over windows as long as the forecast's starting at ``n`` snapshots spread over
  the series, re-centred on zero, scaled and added to the forecast;
* :func:`lagged_members` — time-lagged: several issues of a forecast, each interpolated to the
  same frames (the cells that are land in any issue are land in all);
* :func:`perturbed_members` — smooth random perturbations of one forecast: white noise filtered
  to a Gaussian correlation of ``length_km`` horizontally and ``depth_m`` vertically, times an
  amplitude by depth (given, or estimated from the forecast's own variability on that scale),
  optionally after a smooth random displacement of the forecast's features by
  ``displacement_km`` (position error, what a mesoscale forecast gets wrong most).

numpy, scipy and xarray only (no torch, no environment): the step :mod:`auvplan.steps.ensemble`
reads and writes the files.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr
from scipy import ndimage

from auvplan.errors import ConfigError, InputError
from auvplan.geo import KM_PER_DEG

DIMS = ("time", "depth", "lat", "lon")


@dataclass(frozen=True)
class PerturbSettings:
    """The perturbations of :func:`perturbed_members`.

    Attributes
    ----------
    length_km
        Horizontal correlation length, km: the perturbation's correlation is exp(−r²/2L²).
    depth_m
        Vertical correlation length, m, between layers (by their depths).
    amplitude
        Standard deviation of the perturbation, °C: one value for all layers, or one per layer; None: estimated
        per layer as the spatial standard deviation of the forecast's first frame about its own smoothing at
        ``length_km`` (the variability of features of that scale, whose errors the members represent).
    displacement_km
        Standard deviation of each member's smooth random displacement of the forecast, km (0: none).
    """

    length_km: float = 50.0
    depth_m: float = 100.0
    amplitude: tuple[float, ...] | None = None
    displacement_km: float = 0.0

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key."""
        found = [f"{key}: must be positive, got {value}" for key, value in (("length_km", self.length_km), ("depth_m", self.depth_m))
                 if not (np.isfinite(value) and value > 0)]
        if not (np.isfinite(self.displacement_km) and self.displacement_km >= 0):
            found.append(f"displacement_km: must be 0 or more, got {self.displacement_km}")
        if self.amplitude is not None and not all(np.isfinite(a) and a >= 0 for a in self.amplitude):
            found.append(f"amplitude: must be numbers ≥ 0 (°C), got {list(self.amplitude)}")
        return found


def cell_km(da: xr.DataArray) -> tuple[float, float]:
    """North–south and east–west size of a cell of ``da``'s regular grid, km (at the grid's mean latitude)."""
    dlat = float(np.abs(np.diff(da.lat.values)).mean()) if da.lat.size > 1 else 1.0
    dlon = float(np.abs(np.diff(da.lon.values)).mean()) if da.lon.size > 1 else 1.0
    return dlat * KM_PER_DEG, dlon * KM_PER_DEG * float(np.cos(np.deg2rad(da.lat.values.mean())))


def check_scales(settings: PerturbSettings, forecast: xr.DataArray, source: str) -> None:
    """Refuse length scales beyond the domain (a correlation longer than the grid is one offset, not a perturbation)."""
    dy, dx = cell_km(forecast)
    extent_km = max(dy * forecast.lat.size, dx * forecast.lon.size)
    if settings.length_km > extent_km:
        raise ConfigError(f"--length-km: {settings.length_km:g} km is beyond the domain of {source} ({extent_km:.0f} km across)")
    depth_span = float(np.ptp(forecast.depth.values))
    if forecast.depth.size > 1 and settings.depth_m > depth_span:
        raise ConfigError(f"--depth-m: {settings.depth_m:g} m is beyond the depth range of {source} ({depth_span:.0f} m)")
    if settings.amplitude is not None and len(settings.amplitude) not in (1, forecast.depth.size):
        raise ConfigError(f"--amplitude: give 1 value or one per layer ({forecast.depth.size} in {source}), got {len(settings.amplitude)}")


def smooth_noise(rng: np.random.Generator, shape: tuple[int, ...], sigma_cells: tuple[float, float]) -> np.ndarray:
    """White noise of ``shape`` (…, lat, lon) filtered by a Gaussian of ``sigma_cells`` (lat, lon) over its last two axes,
    with unit variance at every cell: outside the grid the noise is 0, and each cell is divided by the standard deviation
    its filter gives there (Σ w², the same Gaussian's square: one of σ/√2, times the kernel's own gain)."""
    sigma = (0.0,) * (len(shape) - 2) + tuple(sigma_cells)
    noise = ndimage.gaussian_filter(rng.normal(size=shape), sigma, mode="constant")
    impulse = np.zeros([int(8 * s) + 1 for s in sigma_cells])
    impulse[tuple(n // 2 for n in impulse.shape)] = 1.0
    gain = np.sum(ndimage.gaussian_filter(impulse, sigma_cells, mode="constant") ** 2)
    coverage = ndimage.gaussian_filter(np.ones(shape[-2:]), [s / np.sqrt(2) for s in sigma_cells], mode="constant")
    return noise / np.sqrt(gain * coverage)


def vertical_root(depth: np.ndarray, depth_m: float) -> np.ndarray:
    """Symmetric square root ``S`` (L, L) of the correlation exp(−Δz²/2·depth_m²) of the layers: ``S @ white`` has it."""
    correlation = np.exp(-0.5 * ((depth[:, None] - depth[None, :]) / depth_m) ** 2)
    values, vectors = np.linalg.eigh(correlation)
    return (vectors * np.sqrt(np.clip(values, 0.0, None))) @ vectors.T


def estimated_amplitude(first: np.ndarray, sigma_cells: tuple[float, float]) -> np.ndarray:
    """Per layer, °C: the standard deviation over the water of ``first`` (depth, lat, lon; land NaN) about its own
    NaN-aware Gaussian smoothing of ``sigma_cells`` (the variability of features up to that scale). 0 for a dry layer."""
    water = np.isfinite(first)
    sigma = (0.0, *sigma_cells)
    weight = ndimage.gaussian_filter(water.astype(float), sigma, mode="reflect")
    with np.errstate(invalid="ignore", divide="ignore"):
        smooth = ndimage.gaussian_filter(np.where(water, first, 0.0), sigma, mode="reflect") / weight
    with warnings.catch_warnings():  # a layer without water has no variability: 0, not NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nan_to_num(np.nanstd(np.where(water, first - smooth, np.nan), axis=(1, 2)))


def displaced(values: np.ndarray, shift_y: np.ndarray, shift_x: np.ndarray) -> np.ndarray:
    """``values`` (time, depth, lat, lon; land NaN) moved by ``shift`` (lat, lon) cells: each cell takes the value at
    its position minus the shift (bilinear; land first filled by the nearest water, then put back)."""
    land = ~np.isfinite(values)
    if land.all():
        return values
    nearest = ndimage.distance_transform_edt(land, return_distances=False, return_indices=True)
    filled = values[tuple(nearest)]
    grid = np.indices(values.shape, dtype=float)
    grid[2] -= shift_y[None, None]
    grid[3] -= shift_x[None, None]
    moved = ndimage.map_coordinates(filled, grid, order=1, mode="nearest")
    return np.where(land, np.nan, moved)


def perturbed_members(forecast: xr.DataArray, n: int, rng: np.random.Generator, settings: PerturbSettings) -> xr.DataArray:
    """``(member, time, depth, lat, lon)`` members: the forecast ``(time, depth, lat, lon)`` (displaced when
    ``settings.displacement_km`` > 0) plus amplitude(z) · smooth noise, the same perturbation at every frame; land NaN."""
    values = forecast.transpose(*DIMS).values
    water = np.isfinite(values).all(axis=0)
    dy, dx = cell_km(forecast)
    sigma_cells = (settings.length_km / np.sqrt(2) / dy, settings.length_km / np.sqrt(2) / dx)  # filter σ = L/√2 gives correlation L
    if settings.amplitude is None:
        amplitude = estimated_amplitude(np.where(water, values[0], np.nan), sigma_cells)
    else:
        amplitude = np.broadcast_to(np.asarray(settings.amplitude, float), (values.shape[1],))
    noise = smooth_noise(rng, (n, *values.shape[1:]), sigma_cells)  # (member, depth, lat, lon)
    noise = np.einsum("kl,nlyx->nkyx", vertical_root(forecast.depth.values.astype(float), settings.depth_m), noise)
    base = np.broadcast_to(values, (n, *values.shape))
    if settings.displacement_km > 0:
        shift = smooth_noise(rng, (n, 2, *values.shape[2:]), sigma_cells)
        base = np.stack([displaced(values, settings.displacement_km / dy * s[0], settings.displacement_km / dx * s[1]) for s in shift])
    members = base + amplitude[None, None, :, None, None] * noise[:, None]
    return _members(np.where(water, members, np.nan), forecast)


def series_members(forecast: xr.DataArray, series: xr.DataArray, n: int, running_days: float, scale: float, source: str) -> xr.DataArray:
    """EnOI's stationary ensemble around ``forecast`` ``(time, depth, lat, lon)`` from the longer ``series`` of the same
    product on the same grid (numpy- or dask-backed; only the snapshots the members need are computed).

    The anomaly is the series minus its centred running mean over ``running_days``; member j at frame k is
    ``forecast[k] + scale · (a(s_j + t_k − t_0) − mean_j a)``, a(t) interpolated linearly between snapshots, the
    starts ``s_j`` ``n`` snapshots spread evenly over those that leave a whole window after them.
    """
    _check_same_grid(series, forecast, source)
    t = series.time.values.astype("datetime64[ns]").astype(np.int64) / 3.6e12  # hours
    offsets = forecast.time.values.astype("datetime64[ns]").astype(np.int64) / 3.6e12
    offsets = offsets - offsets[0]  # the frames' hours after the first
    step = float(np.median(np.diff(t))) if t.size > 1 else np.inf
    window = int(round(running_days * 24 / step)) if np.isfinite(step) else 0
    starts = np.flatnonzero(t <= t[-1] - offsets[-1])
    if starts.size < n or window < 2 or window > t.size:
        raise InputError(f"{source}: the series is too short for {n} members: {t.size} snapshots {step:g} h apart, "
                         f"{starts.size} of them start a whole {offsets[-1]:g}-h window and the running mean spans "
                         f"{window} (--running-days {running_days:g}); give a longer series or fewer --members")
    chosen = starts[np.unique(np.round(np.linspace(0, starts.size - 1, n)).astype(int))]
    when = (t[chosen][:, None] + offsets[None, :]).ravel()  # (member·frame)
    upper = np.clip(np.searchsorted(t, when, side="left"), 1, t.size - 1)
    frac = np.clip((when - t[upper - 1]) / (t[upper] - t[upper - 1]), 0.0, 1.0)
    needed = np.unique(np.concatenate([upper - 1, upper]))
    running = series.rolling(time=window, center=True, min_periods=1).mean()
    anomaly = (series - running).isel(time=needed).transpose(*DIMS).values  # (the only read of the series)
    anomaly = np.nan_to_num(anomaly)
    lo, hi = np.searchsorted(needed, upper - 1), np.searchsorted(needed, upper)
    a = (1 - frac)[:, None, None, None] * anomaly[lo] + frac[:, None, None, None] * anomaly[hi]
    a = a.reshape(chosen.size, offsets.size, *anomaly.shape[1:])
    a -= a.mean(axis=0, keepdims=True)
    return _members(forecast.transpose(*DIMS).values[None] + scale * a, forecast)


def lagged_members(issues: list[xr.DataArray]) -> xr.DataArray:
    """The issues ``(time, depth, lat, lon)``, already at the same frames and grid, as members; a cell that is land
    in any issue is land in all."""
    values = np.stack([issue.transpose(*DIMS).values for issue in issues])
    water = np.isfinite(values).all(axis=(0, 1))
    return _members(np.where(water, values, np.nan), issues[0])


def spread_by_depth(members: xr.DataArray) -> xr.DataArray:
    """``(depth,)`` °C: the members' standard deviation (ddof 1), root-mean-square over the water cells and frames
    of each layer (NaN for a layer without water)."""
    variance = members.var("member", ddof=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.sqrt(variance.mean(("time", "lat", "lon"), skipna=True))


def _check_same_grid(series: xr.DataArray, forecast: xr.DataArray, source: str) -> None:
    for d in ("depth", "lat", "lon"):
        if series[d].size != forecast[d].size or not np.allclose(series[d].values, forecast[d].values):
            raise InputError(f"{source}: the series' {d} grid ({series[d].size} values) differs from the forecast's "
                             f"({forecast[d].size}); use the same product's grid for both")


def _members(values: np.ndarray, like: xr.DataArray) -> xr.DataArray:
    return xr.DataArray(values, dims=("member", *DIMS), coords={"member": np.arange(values.shape[0]), **{d: like[d].values for d in DIMS}})
