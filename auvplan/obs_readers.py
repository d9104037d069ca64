"""Observations from the sea for ``assimilate --obs``: glider, Argo and CSV files, told apart by their content.

Formats read (with xarray, following each format's own conventions; none of their Python packages is
needed — pyglider writes these files rather than reading them, argopy fetches from the Argo servers):

* **OceanGliders OG1.0** trajectory: dimension ``N_MEASUREMENTS``; ``TIME``, ``LATITUDE``, ``LONGITUDE``,
  ``DEPTH``, ``TEMP`` and, where present, ``TEMP_QC`` (Argo reference table 2);
* **IOOS glider DAC** (NGDAC v2/v3) trajectory: ``featureType = trajectory`` (or a ``format_version`` naming
  IOOS_Glider), a ``time`` dimension, the temperature by its ``standard_name`` (``temperature``), position
  by ``standard_name`` (``lat``/``lon`` or ``latitude``/``longitude``), ``depth``, and ``temperature_qc``;
* **Argo profile** files: ``N_PROF`` × ``N_LEVELS``; ``JULD`` (``JULD_QC``), ``LATITUDE``/``LONGITUDE``
  (``POSITION_QC``), ``PRES`` (dbar, converted to depth by the UNESCO formula of Fofonoff and Millard 1983),
  ``TEMP`` (``TEMP_QC``), or ``TEMP_ADJUSTED`` (``TEMP_ADJUSTED_QC``, ``TEMP_ADJUSTED_ERROR``) where the
  profile's ``DATA_MODE`` is ``A`` or ``D``;
* **CSV** with a header: ``time``, ``lon``, ``lat``, ``depth`` (m, positive down), ``temperature`` (°C) and,
  optionally, ``error`` (°C, one standard deviation per sample).

QC: with ``flag_meanings`` a flag is good when its meaning is one of :data:`GOOD_MEANINGS`; without
(Argo's character flags), when it is 1, 2, 5 or 8 (good, probably good, changed, interpolated).
:func:`sea_observations` then skips the samples outside the prior's window, region or depth and those
in its land, counting each reason in one summary line.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from auvplan.contracts import TEMP_RANGE, check_temperature_range
from auvplan.da.window import Observations
from auvplan.errors import InputError

log = logging.getLogger(__name__)
GOOD_MEANINGS = {"good", "good_data", "pass", "probably_good", "probably_good_data", "value_changed", "changed_value", "interpolated_value",
                 "no_qc_performed", "not_evaluated"}
ARGO_GOOD = {1, 2, 5, 8}
CELSIUS = {"degc", "celsius", "degree_celsius", "degrees_celsius", "degree_c", "degrees_c", "deg_c", "°c", "c"}
CSV_COLUMNS = ("time", "lon", "lat", "depth", "temperature")


@dataclass
class Samples:
    """Samples as a file holds them, ``(p,)`` each: ``time`` datetime64, ``lon``, ``lat`` degrees, ``depth`` m (down),
    ``value`` °C, ``error`` °C or None, ``good`` (its QC flags pass); ``kind`` names the format."""

    time: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    depth: np.ndarray
    value: np.ndarray
    error: np.ndarray | None
    good: np.ndarray
    kind: str


def open_observations(path: str | Path) -> xr.Dataset | Samples:
    """``--obs`` opened: the :class:`Samples` of a CSV, else the NetCDF dataset (paths.nc or a sea file, :func:`kind_of`)."""
    from auvplan.ocean import ingest

    if Path(path).is_file() and is_csv(path):
        return read_csv(path)
    return ingest.open_dataset(path)


def kind_of(ds: xr.Dataset) -> str | None:
    """``"og1"``, ``"argo"``, ``"ioos-dac"`` or None (not a sea observation file: e.g. auvplan's own paths.nc)."""
    if "N_MEASUREMENTS" in ds.dims and {"TEMP", "LATITUDE", "LONGITUDE", "TIME"} <= set(ds.variables):
        return "og1"
    if {"N_PROF", "N_LEVELS"} <= set(ds.dims) and {"JULD", "PRES", "TEMP"} <= set(ds.variables):
        return "argo"
    if str(ds.attrs.get("auvplan_format", "")).startswith("paths/"):
        return None
    dac = "ioos_glider" in str(ds.attrs.get("format_version", "")).lower()
    if dac or (str(ds.attrs.get("featureType", "")).lower() == "trajectory" and "time" in ds.dims and _by_standard_name(ds, "sea_water_temperature")):
        return "ioos-dac"
    return None


def is_csv(path: str | Path) -> bool:
    """A text file whose first line names the CSV columns (:data:`CSV_COLUMNS`)."""
    try:
        with open(path, encoding="utf-8") as handle:
            header = handle.readline()
    except (OSError, UnicodeDecodeError):
        return False
    return {c.strip().lower() for c in header.split(",")} >= set(CSV_COLUMNS)


def read_csv(path: str | Path) -> Samples:
    """A CSV of samples (:data:`CSV_COLUMNS`, optional ``error``); bad numbers or times are one line naming the column."""
    try:
        table = pd.read_csv(path)
    except (ValueError, pd.errors.ParserError) as err:
        raise InputError(f"{path}: not a readable CSV ({str(err).splitlines()[0]})") from None
    table.columns = [c.strip().lower() for c in table.columns]
    try:
        time = pd.to_datetime(table["time"], utc=True).dt.tz_localize(None).values.astype("datetime64[ns]")
    except (ValueError, TypeError) as err:
        raise InputError(f"{path}: column 'time' holds a value that is not a date and time ({str(err).splitlines()[0]})") from None
    numbers = {}
    for column in ("lon", "lat", "depth", "temperature", *(("error",) if "error" in table else ())):
        values = pd.to_numeric(table[column], errors="coerce").to_numpy(float)
        if np.isnan(values[table[column].notna().to_numpy()]).any():
            raise InputError(f"{path}: column '{column}' holds a value that is not a number")
        numbers[column] = values
    error = numbers.get("error")
    good = np.ones(time.size, bool) if error is None else np.isfinite(error) & (error > 0)
    return Samples(time, numbers["lon"], numbers["lat"], numbers["depth"], numbers["temperature"], error, good, "CSV")


def read_netcdf(ds: xr.Dataset, path: str | Path) -> Samples:
    """The samples of an OG1.0, IOOS glider DAC or Argo profile dataset (:func:`kind_of`)."""
    kind = kind_of(ds)
    if kind == "argo":
        return _argo(ds, path)
    names = {"og1": ("TIME", "LONGITUDE", "LATITUDE", "DEPTH", "TEMP"), "ioos-dac": None}[kind]
    if names is None:
        temp = _by_standard_name(ds, "sea_water_temperature")
        names = (_by_standard_name(ds, "time") or "time", _by_standard_name(ds, "longitude") or "lon",
                 _by_standard_name(ds, "latitude") or "lat", _by_standard_name(ds, "depth") or "depth", temp)
    for name in names:
        if name not in ds.variables:
            raise InputError(f"{path}: {kind} file without its '{name}' variable")
    time, lon, lat, depth, temp = (ds[name] for name in names)
    value = _celsius(temp, path)
    good = _qc_good(ds, str(temp.name)) & _qc_good(ds, str(lat.name)) & _qc_good(ds, str(time.name))
    return Samples(_times(time, path), _number(lon, path), _number(lat, path), _number(depth, path), value, None,
                   np.broadcast_to(good, value.shape).copy(),
                   {"og1": "OG1.0 glider", "ioos-dac": "IOOS glider DAC"}[kind])


def _argo(ds: xr.Dataset, path: str | Path) -> Samples:
    """An Argo profile file: adjusted values where the profile's DATA_MODE is A or D, raw ones elsewhere."""
    levels = ds.sizes["N_LEVELS"]
    mode = np.char.strip(ds["DATA_MODE"].values.astype(str)) if "DATA_MODE" in ds else np.full(ds.sizes["N_PROF"], "R")
    adjusted = np.isin(mode, ("A", "D"))[:, None]
    raw, adj = _celsius(ds["TEMP"], path), _celsius(ds["TEMP_ADJUSTED"], path) if "TEMP_ADJUSTED" in ds else None
    value = np.where(adjusted, adj, raw) if adj is not None else raw
    good = np.where(adjusted, _qc_good(ds, "TEMP_ADJUSTED"), _qc_good(ds, "TEMP")) if adj is not None else _qc_good(ds, "TEMP")
    good = np.broadcast_to(good, value.shape)
    error = None
    if adj is not None and "TEMP_ADJUSTED_ERROR" in ds:
        error = np.where(adjusted, ds["TEMP_ADJUSTED_ERROR"].values.astype(float), np.nan)
    profile_good = np.broadcast_to(_qc_good(ds, "JULD") & _qc_good(ds, "POSITION"), (ds.sizes["N_PROF"],))
    lat = np.repeat(_number(ds["LATITUDE"], path)[:, None], levels, axis=1)
    pres = ds["PRES"].values.astype(float)
    if "PRES_ADJUSTED" in ds:
        pres = np.where(adjusted, ds["PRES_ADJUSTED"].values.astype(float), pres)
    return Samples(np.repeat(_times(ds["JULD"], path)[:, None], levels, axis=1).ravel(),
                   np.repeat(_number(ds["LONGITUDE"], path)[:, None], levels, axis=1).ravel(), lat.ravel(),
                   depth_from_pressure(np.asarray(pres, float), lat).ravel(), value.ravel(), None if error is None else error.ravel(),
                   (good & profile_good[:, None]).ravel(), "Argo profile")


def depth_from_pressure(pressure_dbar: np.ndarray, lat: np.ndarray) -> np.ndarray:
    """Depth (m) of sea pressure (dbar) at latitude (degrees): UNESCO Technical Paper 44 (Fofonoff and Millard 1983)."""
    x = np.sin(np.deg2rad(lat)) ** 2
    gravity = 9.780318 * (1.0 + (5.2788e-3 + 2.36e-5 * x) * x) + 1.092e-6 * pressure_dbar
    p = pressure_dbar
    return ((((-1.82e-15 * p + 2.279e-10) * p - 2.2512e-5) * p + 9.72659) * p) / gravity


def sea_observations(path: str | Path, samples: Samples, prior: xr.Dataset, temp_range: tuple[float, float] = TEMP_RANGE) -> Observations:
    """The usable ``samples`` of ``path`` for the ``prior`` (``temp(member, time, depth, lat, lon)``): QC passed, finite,
    inside the window (half a frame of slack at each end), the region (half a cell), the depth range (0 to the deepest
    layer, as the filter's observation operator reaches) and in water (at the nearest cell).

    Each reason for skipping is counted in one summary line (logged); a file with no usable sample is refused.
    """
    lon, lat, depth = samples.lon, samples.lat, samples.depth
    grid = {d: prior[d].values for d in ("time", "depth", "lat", "lon")}
    finite = np.isfinite(samples.value) & np.isfinite(lon) & np.isfinite(lat) & np.isfinite(depth) & ~np.isnat(samples.time)
    skipped = {"flagged bad by QC": ~samples.good, "without a value or position": samples.good & ~finite}
    usable = samples.good & finite
    if usable.any():
        check_temperature_range(samples.value[usable], temp_range, f"{path}: temperature", "--temp-range")
    half_frame = (np.diff(grid["time"]).min() / 2) if grid["time"].size > 1 else np.timedelta64(0, "s")
    in_window = (samples.time >= grid["time"][0] - half_frame) & (samples.time <= grid["time"][-1] + half_frame)
    skipped["outside the window"] = usable & ~in_window
    usable &= in_window
    k = {d: _nearest(grid[d], v) for d, v in (("lon", lon), ("lat", lat), ("depth", depth))}
    inside = usable & (k["lon"][1] & k["lat"][1] & (depth >= 0) & (depth <= grid["depth"][-1]))
    skipped["outside the region or below its deepest layer"] = usable & ~inside
    usable &= inside
    water = np.isfinite(prior["temp"].isel(member=0, time=0).values)
    wet = np.zeros_like(usable)
    wet[usable] = water[k["depth"][0][usable], k["lat"][0][usable], k["lon"][0][usable]]
    skipped["in land or seabed"] = usable & ~wet
    usable &= wet
    counts = ", ".join(f"{int(mask.sum())} {reason}" for reason, mask in skipped.items() if mask.any())
    summary = f"{path}: {samples.kind} file: {samples.value.size} samples, {int(usable.sum())} used" + (f"; skipped: {counts}" if counts else "")
    if not usable.any():
        raise InputError(f"{summary}: no usable sample in the prior's window {grid['time'][0]} … {grid['time'][-1]}, "
                         f"lon {grid['lon'][0]:g}…{grid['lon'][-1]:g}, lat {grid['lat'][0]:g}…{grid['lat'][-1]:g}")
    log.warning("%s", summary)
    if samples.error is not None and np.isfinite(samples.error[usable]).any():
        log.warning("%s: per-sample errors read (median %.3g °C); the filter uses one observation error for all (--obs-error)",
                    path, float(np.nanmedian(samples.error[usable])))
    return Observations(time=samples.time[usable], depth=depth[usable], lat=lat[usable], lon=lon[usable], value=samples.value[usable])


def _nearest(axis: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest grid value and whether ``values`` lie within half a cell of the axis's ends."""
    index = np.clip(np.searchsorted(axis, values), 1, max(axis.size - 1, 1))
    index = np.where(np.abs(values - axis[index - 1]) <= np.abs(values - axis[np.minimum(index, axis.size - 1)]), index - 1, index)
    index = np.clip(index, 0, axis.size - 1)
    inside = (values >= axis[0] - _half(axis, 0)) & (values <= axis[-1] + _half(axis, -1))
    return index, inside


def _half(axis: np.ndarray, end: int) -> float:
    return 0.0 if axis.size < 2 else float(abs(axis[1] - axis[0]) if end == 0 else abs(axis[-1] - axis[-2])) / 2


def _by_standard_name(ds: xr.Dataset, name: str) -> str | None:
    return next((str(v) for v in ds.variables if ds[v].attrs.get("standard_name") == name), None)


def _celsius(da: xr.DataArray, path: str | Path) -> np.ndarray:
    """Values in °C; kelvin converted, unknown units refused."""
    units = str(da.attrs.get("units", "")).strip().lower().replace(" ", "_")
    values = np.asarray(da.values, float)
    if units in ("k", "kelvin", "degk", "degrees_kelvin"):
        return values - 273.15
    if units not in CELSIUS:
        raise InputError(f"{path}: '{da.name}' has units '{da.attrs.get('units', '')}'; expected degrees Celsius (degC, Celsius, degree_C) or K")
    return values


def _number(da: xr.DataArray, path: str | Path) -> np.ndarray:
    if da.dtype.kind not in "iuf":
        raise InputError(f"{path}: '{da.name}' holds {da.dtype} values, expected numbers")
    return np.asarray(da.values, float)


def _times(da: xr.DataArray, path: str | Path) -> np.ndarray:
    if not np.issubdtype(da.dtype, np.datetime64):
        raise InputError(f"{path}: '{da.name}' is not a time with CF units ('seconds since …')")
    return da.values.astype("datetime64[ns]")


def _qc_good(ds: xr.Dataset, name: str) -> np.ndarray | bool:
    """Whether each flag of ``name``'s QC variable (``{name}_QC`` or ``{name}_qc``) passes; True where there is none
    and where a flag is missing (no QC done: the value's own checks decide)."""
    qc_name = next((n for n in (f"{name}_QC", f"{name}_qc") if n in ds.variables), None)
    if qc_name is None:
        return True
    qc = ds[qc_name]
    values = qc.values
    if values.dtype.kind in "SUO":  # Argo's one-character flags; blank = no flag
        text = np.char.strip(np.char.decode(values) if values.dtype.kind == "S" else values.astype(str))
        values = np.where(np.char.isdigit(text), text, "-1").astype(int)
    values = np.asarray(values, float)
    meanings = str(qc.attrs.get("flag_meanings", "")).split()
    flags = np.atleast_1d(qc.attrs.get("flag_values", []))
    unflagged = np.isnan(values) | (values < 0)
    if meanings and len(meanings) == len(flags):
        good = [float(f) for f, m in zip(flags, meanings) if m.lower() in GOOD_MEANINGS]
        return unflagged | np.isin(values, good)
    return unflagged | np.isin(values, list(ARGO_GOOD))


def meta(samples: Samples) -> dict:
    """What reports group a path set by (:func:`auvplan.loaders.paths_meta`), for a file from the sea."""
    return {"planner": samples.kind, "scenario": "sea", "n_auv": 1, "seed": 0, "currents": False, "obstacles": 0, "reward": "none"}
