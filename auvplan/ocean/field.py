"""Build the planning field (field.nc) from a decoded forecast and optional currents.

See ``docs/formats.md`` for the contract; the steps are those of the paper's Section 2.2:
interpolate the forecast frames in time, RankGauss the temperature, take the time gradient
and RankGauss its magnitude, and regrid the currents onto the same grid and frames.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import xarray as xr

from auvplan.contracts import CF_COORDINATES, CONVENTIONS, FIELD_FORMAT
from auvplan.errors import InputError
from auvplan.ocean.frames import interpolate_time, time_gradient
from auvplan.ocean.rankgauss import RankGauss
from auvplan.ocean.regrid import regrid_currents
from auvplan.parallel import compute, elementwise, is_lazy

# RankGauss is fitted on at most this many values (32 MiB, gathered on one worker): beyond it on
# every k-th water cell. A paper-size field has 1.5 M, so it is fitted on all of them.
SAMPLE_CAP = 2**22


STAGES = ("interpolate", "gradients", "rank-gauss", "currents")  # the stages of build_field, in order


def water_mask(temp: xr.DataArray) -> np.ndarray:
    """``(depth, lat, lon)`` bool: water where the temperature is finite at every frame."""
    return compute(np.isfinite(temp.data).all(axis=0))


def rankgauss_sample(values, mask: np.ndarray, cap: int = SAMPLE_CAP) -> np.ndarray:
    """The values a RankGauss transform is fitted on, in memory.

    All water values of ``values`` ``(time, depth, lat, lon)`` (numpy or dask), or, when there
    are more than ``cap``, all frames of every k-th water cell (in C order). The same cells are
    taken in memory and from dask blocks, so both give the same tables; the rank error of a
    2²²-value sample (~5e-4) is below the 1/1000 spacing of the tables.
    """
    cells = np.flatnonzero(mask)
    step = max(1, -(-values.shape[0] * cells.size // cap))
    depth, lat, lon = np.unravel_index(cells[::step], mask.shape)
    return compute(values.vindex[:, depth, lat, lon] if is_lazy(values) else values[:, depth, lat, lon])


def _rankgauss_variables(name: str, values: xr.DataArray, mask: np.ndarray, n_quantiles: int, what: str) -> dict:
    """``name_rg`` scores plus the tables that invert them, fitted on water cells only (land is NaN)."""
    transform = RankGauss(n_quantiles).fit(rankgauss_sample(values.data, mask))
    scores = elementwise(transform.transform, values.data)
    return {
        f"{name}_rg": (values.dims, scores, {"units": "1", "long_name": f"RankGauss score of {what}"}),
        f"{name}_rg_quantiles": ("quantile", transform.quantiles_, {"long_name": f"quantiles of {what}"}),
        f"{name}_rg_references": ("quantile", transform.references_, {"long_name": "cumulative probability"}),
    }


def rankgauss_from_field(field: xr.Dataset, name: str) -> RankGauss:
    """The fitted transform of ``name`` (``"temp"`` or ``"dtemp"``) stored in a field.nc."""
    return RankGauss.from_tables(field[f"{name}_rg_quantiles"].values, field[f"{name}_rg_references"].values)


def invert_rankgauss(field: xr.Dataset, name: str, scores: np.ndarray) -> np.ndarray:
    """Map RankGauss scores of ``name`` back to physical units (°C; for dtemp, |°C per step|)."""
    return rankgauss_from_field(field, name).inverse_transform(scores)


def build_field(
    temp: xr.DataArray,
    times: np.ndarray,
    currents: tuple[xr.DataArray, xr.DataArray] | None = None,
    time_method: str = "linear",
    n_quantiles: int = 1000,
    paths: tuple[str, str] = ("forecast", "currents"),
    on_stage: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """The field.nc dataset.

    Parameters
    ----------
    temp
        Canonical forecast temperature ``(time, depth, lat, lon)``, °C, land NaN; numpy-backed,
        or dask-backed with time in one chunk (the field's variables are then dask arrays of
        the same spatial blocks, computed when written).
    times
        Output frame times (datetime64), within the forecast's span.
    currents
        Canonical ``(u, v)`` in m s-1 on any regular grid covering the domain, or None.
    paths
        File names used in error messages (forecast, currents).
    on_stage
        Called with the name of each of :data:`STAGES` as it begins (for progress bars).
    """
    stage = on_stage or (lambda name: None)
    mask = water_mask(temp)
    if not mask.any():
        raise InputError(f"{paths[0]}: no cell is water at every frame")
    stage("interpolate")
    frames = interpolate_time(temp, times, time_method, paths[0])
    frames = frames.where(xr.DataArray(mask, dims=frames.dims[1:]))
    stage("gradients")
    dtemp = time_gradient(frames)
    data = {
        "temp": (frames.dims, frames.data, {"units": "degC", **_temperature_kind(temp)}),
        "dtemp": (dtemp.dims, dtemp.data, dtemp.attrs),
        "mask": (frames.dims[1:], mask.astype(np.int8),
                 {"long_name": "water mask", "flag_values": np.array([0, 1], np.int8), "flag_meanings": "land_or_seabed water"}),
    }
    n_quantiles = min(n_quantiles, int(mask.sum()) * dtemp.sizes["gtime"])  # one `quantile` dim for both tables
    stage("rank-gauss")
    data.update(_rankgauss_variables("temp", frames, mask, n_quantiles, "temperature"))
    data.update(_rankgauss_variables("dtemp", abs(dtemp), mask, n_quantiles, "|dtemp|"))
    stage("currents")
    if currents is not None:
        data.update(_current_variables(currents, temp, mask, times, time_method, paths[1]))
    grid = {"depth": temp.depth.values, "lat": temp.lat.values, "lon": temp.lon.values}
    ds = xr.Dataset(data, coords={"time": times, "gtime": times[1:], **grid})
    ds.attrs.update(Conventions=CONVENTIONS, title="planning field (auvplan prep)", auvplan_format=FIELD_FORMAT)
    return _annotate_coords(ds)


def _temperature_kind(temp: xr.DataArray) -> dict:
    """``standard_name`` and ``long_name`` of the forecast's kind of temperature (as decode_temperature labelled it)."""
    kind = str(temp.attrs.get("standard_name", "sea_water_temperature"))
    return {"standard_name": kind, "long_name": kind.replace("_", " ")}


def _current_variables(currents, temp, mask, times, time_method, path) -> dict:
    """u, v regridded to the field grid and interpolated to its frames."""
    u, v = currents
    t0, t1 = u.time.values[[0, -1]]
    if t1 < times[0] or t0 > times[-1]:
        raise InputError(f"{path}: currents ({t0} … {t1}) do not overlap the temperature frames ({times[0]} … {times[-1]}) in time")
    if t0 > times[0] or t1 < times[-1]:
        raise InputError(f"{path}: currents ({t0} … {t1}) cover only part of the frames ({times[0]} … {times[-1]})")
    out = {}
    for name, component, long_name in (("u", u, "eastward sea water velocity"), ("v", v, "northward sea water velocity")):
        on_grid = regrid_currents(component, temp, mask, path)
        if is_lazy(on_grid) and is_lazy(temp.data):  # regridded frame by frame; interpolated in time on the field's blocks
            on_grid = on_grid.rechunk((-1,) + temp.data.chunks[1:])
        elif is_lazy(on_grid):  # lazy currents (several files) on an in-memory field: the field is in memory
            on_grid = compute(on_grid)
        regridded = xr.DataArray(on_grid, dims=component.dims, coords={"time": component.time.values})
        framed = interpolate_time(regridded, times, time_method, path).data
        attrs = {"units": "m s-1", "long_name": long_name, "standard_name": f"{long_name.split()[0]}_sea_water_velocity"}
        out[name] = (("time", "depth", "lat", "lon"), np.where(mask, framed, np.nan), attrs)
    return out


def _annotate_coords(ds: xr.Dataset) -> xr.Dataset:
    for name, attrs in CF_COORDINATES.items():
        ds[name].attrs = dict(attrs)
    # no standard_name: CF readers (cf_xarray's ds.cf["time"]) find one time axis, the frames'; gtime is a time by its units
    ds["gtime"].attrs = {"long_name": "end of the step each gradient frame spans"}
    return ds
