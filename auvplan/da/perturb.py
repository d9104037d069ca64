"""Members from a single forecast: smooth, persistent perturbations scaled to the field's variability.

Member j = forecast + s · σ(z) · G(ξ_j), where ξ_j is white noise on the (depth, lat, lon) grid,
G a Gaussian smoother of ``length_km`` horizontally (and one layer vertically) renormalised to
unit variance, σ(z) the horizontal standard deviation of the forecast in each layer at the
first frame (so members differ most where the field varies, as eddy-position errors do), and
s = ``scale``. The same perturbation applies to every frame of a member.
"""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr
from scipy import ndimage

from auvplan.geo import KM_PER_DEG


def perturbed_members(forecast: xr.DataArray, n: int, rng: np.random.Generator, scale: float = 0.5, length_km: float = 50.0) -> xr.DataArray:
    """``(member, time, depth, lat, lon)`` members around a ``(time, depth, lat, lon)`` forecast."""
    values = forecast.transpose("time", "depth", "lat", "lon").values
    water = np.isfinite(values).all(axis=0)
    with warnings.catch_warnings():  # a layer without water (all seabed) has no spread: 0, not NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        sigma_layer = np.nan_to_num(np.nanstd(values[0], axis=(1, 2)))  # [L]
    cell_km = float(np.diff(forecast.lat.values).mean()) * KM_PER_DEG if forecast.lat.size > 1 else length_km
    smooth = (1.0, length_km / cell_km, length_km / cell_km)
    noise = np.stack([ndimage.gaussian_filter(rng.normal(size=water.shape), smooth, mode="nearest") for _ in range(n)])
    spread = noise.std(axis=(1, 2, 3), keepdims=True)
    noise /= np.where(spread > 0, spread, 1.0)  # (a one-cell grid has no spread to renormalise)
    members = values[None] + (scale * sigma_layer[None, None, :, None, None]) * noise[:, None]
    members = np.where(water[None, None], members, np.nan)
    return xr.DataArray(
        members,
        dims=("member",) + ("time", "depth", "lat", "lon"),
        coords={"member": np.arange(n), **{d: forecast[d].values for d in ("time", "depth", "lat", "lon")}},
    )
