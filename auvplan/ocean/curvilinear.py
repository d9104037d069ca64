"""Curvilinear grids (ROMS, NEMO native: 2-D latitude and longitude) regridded to a regular lon/lat grid, with pyresample.

The target grid spans the source's latitudes and longitudes at the source's own median cell size (``resolution``
degrees of latitude if given; the longitude step is the same distance at the mean latitude). Each variable on the
two horizontal dimensions is resampled with pyresample's Gaussian-weighted kd-tree (``kd_tree.resample_gauss``:
the 8 nearest source cells within 1.5 cells, σ half a cell, missing values left out of the weights), all its other
dimensions at once; a target cell whose nearest source cell is land (or that lies beyond 1.5 cells of any source
cell) is land (NaN). The weights are not exact for a linear field: on a field changing 0.2 °C per cell, within
0.04 °C two cells from land and the grid's edge, 0.25 °C at them (tests/ocean/test_curvilinear.py).
Grid-relative velocities (a u/v pair without eastward/northward standard names, e.g. ROMS's
``x_sea_water_velocity``) are first rotated to east/north by the local direction of the grid's x axis.
"""

from __future__ import annotations

import warnings

import numpy as np
import xarray as xr

from auvplan.contracts import CF_COORDINATES
from auvplan.errors import InputError
from auvplan.geo import KM_PER_DEG

EAST_NORTH = ("eastward_sea_water_velocity", "northward_sea_water_velocity")
NEIGHBOURS = 8


def horizontal_coordinates(ds: xr.Dataset) -> tuple[str, str] | None:
    """Names of the 2-D longitude and latitude variables of a curvilinear dataset, or None (a regular grid)."""
    def named(role: str, units: tuple[str, ...]) -> str | None:
        return next((str(v) for v in ds.variables if ds[v].ndim == 2 and (ds[v].attrs.get("standard_name") == role
                     or str(ds[v].attrs.get("units", "")).lower() in units)), None)

    lon, lat = named("longitude", ("degrees_east", "degree_east")), named("latitude", ("degrees_north", "degree_north"))
    return (lon, lat) if lon and lat and ds[lon].dims == ds[lat].dims else None


def target_axes(lon2d: np.ndarray, lat2d: np.ndarray, resolution: float | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """Regular ``lon``, ``lat`` axes (degrees, ascending) over the source and the source's median cell size, m."""
    dy = np.hypot(np.diff(lat2d, axis=0), np.diff(lon2d, axis=0) * np.cos(np.deg2rad(lat2d[1:])))
    dx = np.hypot(np.diff(lat2d, axis=1), np.diff(lon2d, axis=1) * np.cos(np.deg2rad(lat2d[:, 1:])))
    cell_deg = float(np.median(np.concatenate([dy.ravel(), dx.ravel()])))
    step = resolution or cell_deg
    lon_step = step / np.cos(np.deg2rad(np.nanmean(lat2d)))
    lat = np.arange(np.ceil(np.nanmin(lat2d) / step) * step, np.nanmax(lat2d) + 1e-9, step)
    lon = np.arange(np.ceil(np.nanmin(lon2d) / lon_step) * lon_step, np.nanmax(lon2d) + 1e-9, lon_step)
    return np.round(lon, 6), np.round(lat, 6), cell_deg * KM_PER_DEG * 1000.0


def rotated(u: np.ndarray, v: np.ndarray, lon2d: np.ndarray, lat2d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Grid-relative ``u`` (along x), ``v`` (along y) ``(…, y, x)`` as eastward and northward components: the angle of the
    x axis from east at each cell, from the centred differences of its longitudes and latitudes."""
    dlon = np.gradient(lon2d, axis=1) * np.cos(np.deg2rad(lat2d))
    dlat = np.gradient(lat2d, axis=1)
    angle = np.arctan2(dlat, dlon)
    cos, sin = np.cos(angle), np.sin(angle)
    return u * cos - v * sin, u * sin + v * cos


def regular(ds: xr.Dataset, path: str, resolution: float | None = None) -> xr.Dataset:
    """``ds`` on a regular ``lon``/``lat`` grid (module docstring); variables without both horizontal dims stay as they are."""
    from pyresample import geometry, kd_tree

    names = horizontal_coordinates(ds)
    if names is None:
        raise InputError(f"{path}: has no 2-D longitude and latitude to regrid from")
    lon2d, lat2d = (np.asarray(ds[n].values, float) for n in names)
    if not (np.isfinite(lon2d).all() and np.isfinite(lat2d).all()):
        raise InputError(f"{path}: its 2-D '{names[0]}'/'{names[1]}' have missing values; cannot regrid")
    ydim, xdim = ds[names[0]].dims
    lon, lat, cell_m = target_axes(lon2d, lat2d, resolution)
    source = geometry.SwathDefinition(lons=lon2d, lats=lat2d)
    target = geometry.GridDefinition(*np.meshgrid(lon, lat))
    ds = _east_north(ds, lon2d, lat2d, ydim, xdim)
    out = {}
    for name, var in ds.data_vars.items():
        if not {ydim, xdim} <= set(var.dims) or var.dtype.kind not in "iuf":
            continue
        others = [d for d in var.dims if d not in (ydim, xdim)]
        values = var.transpose(ydim, xdim, *others).values.astype(float)
        stacked = values.reshape(values.shape[0], values.shape[1], -1)
        with warnings.catch_warnings():  # "possible more than 8 neighbours": the 8 nearest are the ones meant
            warnings.filterwarnings("ignore", "Possible more than", UserWarning)
            missing = np.ma.array(np.nan_to_num(stacked), mask=~np.isfinite(stacked))  # (NaN under a mask still poisons the sums)
            smooth = kd_tree.resample_gauss(source, missing, target, radius_of_influence=1.5 * cell_m,
                                            sigmas=[cell_m / 2] * stacked.shape[2], neighbours=NEIGHBOURS, fill_value=None)
        land = kd_tree.resample_nearest(source, (~np.isfinite(stacked)).astype(np.float32), target, radius_of_influence=1.5 * cell_m,
                                        fill_value=1.0)
        field = np.where(land > 0.5, np.nan, np.ma.filled(smooth.astype(float), np.nan))
        field = np.moveaxis(field.reshape(lat.size, lon.size, *values.shape[2:]), (0, 1), (-2, -1))
        attrs = {k: v for k, v in var.attrs.items() if k not in ("grid_mapping", "coordinates")}  # (the source grid's, gone)
        out[name] = xr.DataArray(field, dims=(*others, "lat", "lon"), coords={d: ds[d] for d in others if d in ds.coords}, attrs=attrs)
    coords = {"lat": ("lat", lat, CF_COORDINATES["lat"]), "lon": ("lon", lon, CF_COORDINATES["lon"])}
    regridded = xr.Dataset(out, attrs=ds.attrs).assign_coords(coords)
    regridded.attrs["auvplan_regridded"] = (f"from the curvilinear '{names[0]}'/'{names[1]}' ({ydim}, {xdim}) to a regular "
                                            f"{lat[1] - lat[0]:.4g}° × {lon[1] - lon[0]:.4g}° grid with pyresample (Gaussian kd-tree)")
    return regridded


def _east_north(ds: xr.Dataset, lon2d: np.ndarray, lat2d: np.ndarray, ydim: str, xdim: str) -> xr.Dataset:
    """``ds`` with a grid-relative u/v pair rotated to eastward/northward (and their standard names set so)."""
    from auvplan.ocean.ingest import find_variable

    u, v = (find_variable(ds, kind, "", required=False) for kind in ("u", "v"))
    if u is None or v is None or (ds[u].attrs.get("standard_name"), ds[v].attrs.get("standard_name")) == EAST_NORTH:
        return ds
    grid_u, grid_v = (ds[name].transpose(..., ydim, xdim) for name in (u, v))
    east, north = rotated(grid_u.values.astype(float), grid_v.values.astype(float), lon2d, lat2d)
    return ds.assign({u: grid_u.copy(data=east).assign_attrs(standard_name=EAST_NORTH[0]),
                      v: grid_v.copy(data=north).assign_attrs(standard_name=EAST_NORTH[1])})
