"""Regrid currents onto the temperature grid: NaN-aware bilinear in lon/lat, linear in depth.

Why bilinear: the paper's currents (CORAv2, 1/10°) are only 1.7× finer than the 1/6° target,
and geostrophic currents are smooth on that scale, so bilinear interpolation loses almost
nothing; unlike nearest-neighbour it keeps a linear field linear, and unlike conservative
remapping it needs no cell bounds (which many files lack) and is exact at shared points.
Near the coast, weights are renormalised over the water neighbours (NaN-aware), so land does
not bleed zeros into the flow; target water cells with no water neighbour at all take the
nearest water value of their layer. The separable weights make the whole regrid two matrix
products per field, vectorised over time and depth.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from scipy import ndimage

from auvplan.errors import InputError
from auvplan.ocean.frames import linear_weights
from auvplan.parallel import map_whole


def _check_covers(src: np.ndarray, dst: np.ndarray, axis: str, path: str) -> None:
    """Source axis must cover the target axis (half a source cell of slack)."""
    half = 0.5 * float(np.min(np.diff(src))) if src.size > 1 else 0.0
    if src[-1] < dst[0] or src[0] > dst[-1]:
        raise InputError(
            f"{path}: currents {axis} {src[0]:.3f}..{src[-1]:.3f} do not overlap the temperature "
            f"{axis} {dst[0]:.3f}..{dst[-1]:.3f}"
        )
    if src[0] - half > dst[0] or src[-1] + half < dst[-1]:
        raise InputError(
            f"{path}: currents {axis} {src[0]:.3f}..{src[-1]:.3f} cover only part of the temperature "
            f"{axis} {dst[0]:.3f}..{dst[-1]:.3f}; the currents must cover the whole domain"
        )


def _weights(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Linear weights with the target clamped into the source range (used after coverage checks)."""
    return linear_weights(src, np.clip(dst, src[0], src[-1]))


def regrid_horizontal(values: np.ndarray, src_lat, src_lon, dst_lat, dst_lon) -> np.ndarray:
    """NaN-aware bilinear regrid of ``(..., lat, lon)`` values; NaN where no water contributes."""
    w_lat, w_lon = _weights(np.asarray(src_lat), np.asarray(dst_lat)), _weights(np.asarray(src_lon), np.asarray(dst_lon))
    water = np.isfinite(values)
    numerator = w_lat @ np.where(water, values, 0.0) @ w_lon.T
    denominator = w_lat @ water.astype(float) @ w_lon.T
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denominator > 1e-9, numerator / np.maximum(denominator, 1e-300), np.nan)


def regrid_vertical(values: np.ndarray, src_depth, dst_depth, axis: int) -> np.ndarray:
    """Linear in depth along ``axis``; targets beyond the source levels take the nearest level."""
    w_depth = _weights(np.asarray(src_depth, float), np.asarray(dst_depth, float))
    moved = np.moveaxis(values, axis, -1)
    water = np.isfinite(moved)
    numerator = np.where(water, moved, 0.0) @ w_depth.T
    denominator = water.astype(float) @ w_depth.T
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(denominator > 1e-9, numerator / np.maximum(denominator, 1e-300), np.nan)
    return np.moveaxis(out, -1, axis)


def fill_nearest(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Fill NaN water cells of ``(time, depth, lat, lon)`` from the nearest finite cell of the layer.

    ``mask`` is ``(depth, lat, lon)``, True for water; land is set to NaN.
    """
    out = values.copy()
    for k in range(values.shape[1]):  # per layer: a handful of coastal cells at most
        have = np.isfinite(values[0, k])
        need = mask[k] & ~have
        if not need.any():
            continue
        if not have.any():
            out[:, k][:, need] = 0.0
            continue
        _, (iy, ix) = ndimage.distance_transform_edt(~have, return_indices=True)
        out[:, k] = values[:, k][:, iy, ix]
    return np.where(mask[None], out, np.nan)


def regrid_currents(component: xr.DataArray, temp: xr.DataArray, mask: np.ndarray, path: str) -> np.ndarray:
    """Regrid one current component onto ``temp``'s depth/lat/lon (not time) grid.

    Parameters
    ----------
    component
        Canonical ``(time, depth, lat, lon)`` velocity, m s-1, any regular grid; numpy-backed, or
        dask-backed (then regridded per block of frames, each frame whole).
    temp
        Canonical temperature whose ``depth``, ``lat``, ``lon`` are the target.
    mask
        ``(depth, lat, lon)`` water mask of the target.

    Returns
    -------
    numpy.ndarray or dask.array.Array
        ``(time_src, depth, lat, lon)`` on the target grid; land NaN, water finite.
    """
    for axis in ("lat", "lon"):
        _check_covers(component[axis].values, temp[axis].values, "longitude" if axis == "lon" else "latitude", path)

    def regrid(values: np.ndarray) -> np.ndarray:
        horizontal = regrid_horizontal(values, component.lat.values, component.lon.values, temp.lat.values, temp.lon.values)
        return fill_nearest(regrid_vertical(horizontal, component.depth.values, temp.depth.values, axis=1), mask)

    return map_whole(regrid, component.data, {1: mask.shape[0], 2: mask.shape[1], 3: mask.shape[2]})
