"""Time frames: the output frame times, interpolation between forecast frames, the time gradient.

The paper's window, with the defaults (11 forecast frames, 12-hourly → 21 frames, 6-hourly)::

    forecast   f0          f1          f2   ...   f10
    time       0h----6h----12h---18h---24h  ...   120h
    frames     t0    t1    t2    t3    t4   ...   t20      temp, temp_rg   (time)
    gradient         g1    g2    g3    g4   ...   g20      dtemp = t[k] - t[k-1], at gtime = time[1:]

Interpolation is exact at the forecast frames (t0 = f0, t2 = f1, …).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr
from scipy.interpolate import CubicSpline

from auvplan.choices import TIME_METHODS
from auvplan.errors import ConfigError, InputError
from auvplan.parallel import map_whole


def frame_times(start: np.datetime64, n_frames: int, interval: pd.Timedelta) -> np.ndarray:
    """``n_frames`` datetime64[ns] stamps from ``start``, ``interval`` apart."""
    if n_frames < 2:
        raise ConfigError(f"frames: must be at least 2, got {n_frames}")
    if interval <= pd.Timedelta(0):
        raise ConfigError(f"interval: must be positive, got {interval}")
    return pd.Timestamp(start).to_datetime64().astype("datetime64[ns]") + np.arange(n_frames) * interval.to_timedelta64().astype("timedelta64[ns]")


def parse_interval(text: str) -> pd.Timedelta:
    """``"6h"``, ``"30min"``, ``"1D"`` → Timedelta; a :class:`ConfigError` otherwise, also for a number without a unit
    (pandas would read ``"6"`` as 6 nanoseconds)."""
    try:
        interval = pd.Timedelta(text)
    except (ValueError, TypeError, OverflowError) as err:
        raise ConfigError(f"interval: cannot read '{text}' as a duration (e.g. 6h, 90min, 1D)") from err
    if pd.isna(interval):
        raise ConfigError(f"interval: '{text}' is not a duration (e.g. 6h, 90min, 1D)")
    if not any(c.isalpha() for c in str(text)):
        raise ConfigError(f"interval: '{text}' has no unit; give one, e.g. {text}h, {text}min or {text}D")
    return interval


def frame_problems(frames: int, interval: str, time_method: str) -> list[str]:
    """What is wrong with a frame count, an interval text and a time interpolation, each message starting with its key
    (the checks of every config that makes frames: prep's and ensemble's)."""
    found = [] if frames >= 2 else [f"frames: must be at least 2, got {frames}"]
    try:
        if parse_interval(interval) <= pd.Timedelta(0):
            found.append(f"interval: must be positive, got {interval}")
    except ConfigError as err:
        found.append(str(err))
    if time_method not in TIME_METHODS:
        found.append(f"time_method: must be one of {', '.join(TIME_METHODS)}, got '{time_method}'")
    return found


def _seconds(times: np.ndarray) -> np.ndarray:
    return times.astype("datetime64[ns]").astype(np.int64) / 1e9


def linear_weights(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Matrix ``W`` (n_dst, n_src) with ``W @ f(src) = f`` linearly interpolated at ``dst``.

    ``src`` must be ascending. Rows of points outside ``[src[0], src[-1]]`` are all zero, so a
    NaN-aware caller can tell them apart. A point equal to a node gets weight exactly 1.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    weights = np.zeros((dst.size, src.size))
    inside = (dst >= src[0]) & (dst <= src[-1])
    upper = np.clip(np.searchsorted(src, dst, side="right"), 1, src.size - 1)
    lower = upper - 1
    frac = np.where(inside, (dst - src[lower]) / (src[upper] - src[lower]), 0.0)
    rows = np.flatnonzero(inside)
    weights[rows, lower[rows]] = 1.0 - frac[rows]
    weights[rows, upper[rows]] += frac[rows]
    return weights


def interpolate_time(da: xr.DataArray, times: np.ndarray, method: str = "linear", path: str = "") -> xr.DataArray:
    """Interpolate ``da`` along ``time`` to ``times`` (no extrapolation), exact at the input frames.

    Parameters
    ----------
    da
        ``(time, ...)`` array, numpy- or dask-backed (then computed per block, time whole);
        NaN cells (land) stay NaN.
    times
        datetime64 stamps, all within the span of ``da.time``.
    method
        ``"linear"`` or ``"cubic"`` (not-a-knot cubic spline through the frames).
    """
    if method not in TIME_METHODS:
        raise ConfigError(f"time_method: must be one of {', '.join(TIME_METHODS)}, got '{method}'")
    src, dst = _seconds(da.time.values), _seconds(np.asarray(times))
    if dst[0] < src[0] - 1e-3 or dst[-1] > src[-1] + 1e-3:
        raise InputError(
            f"{path}: the frames {pd.Timestamp(times[0])} … {pd.Timestamp(times[-1])} reach beyond the file's "
            f"time span {pd.Timestamp(da.time.values[0])} … {pd.Timestamp(da.time.values[-1])}; "
            "use fewer --frames or a shorter --interval"
        )
    dst = np.clip(dst, src[0], src[-1])
    if method == "linear" or src.size < 3:
        weights = linear_weights(src, dst)

        def interpolate(values: np.ndarray) -> np.ndarray:
            return np.tensordot(weights, values, axes=(1, 0))
    else:
        def interpolate(values: np.ndarray) -> np.ndarray:
            land = ~np.isfinite(values).all(axis=0)
            spline = CubicSpline(src - src[0], np.where(land, 0.0, values), axis=0)
            return np.where(land, np.nan, spline(dst - src[0]))
    out = map_whole(interpolate, da.data, {0: dst.size})  # numpy whole, or dask block by block
    return xr.DataArray(out, dims=da.dims, coords={**da.coords, "time": np.asarray(times)}, attrs=da.attrs)


def time_gradient(temp: xr.DataArray) -> xr.DataArray:
    """Change of ``temp`` over the step ending at each frame: ``dtemp[k] = temp[k+1] - temp[k]``.

    Returns a ``(gtime, ...)`` array with ``gtime = time[1:]`` (one frame fewer), in °C per step.
    """
    change = temp.data[1:] - temp.data[:-1]
    dims = ("gtime",) + temp.dims[1:]
    coords = {name: temp.coords[name] for name in temp.dims[1:]}
    coords["gtime"] = temp.time.values[1:]
    return xr.DataArray(change, dims=dims, coords=coords, attrs={"units": "degC", "long_name": "temperature change over the step ending at gtime"})
