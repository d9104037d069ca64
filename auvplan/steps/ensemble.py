"""``auvplan ensemble``: a prior ensemble (ensemble.nc) from a deterministic forecast — series, lagged or perturb."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.choices import ENSEMBLE_METHODS
from auvplan.contracts import CF_COORDINATES, CONVENTIONS, TEMP_RANGE, range_problem
from auvplan.errors import ConfigError, InputError
from auvplan.ocean import ensemble as core
from auvplan.ocean import ingest
from auvplan.ocean.frames import frame_problems, frame_times, interpolate_time, parse_interval
from auvplan.schema import validated

log = logging.getLogger(__name__)
DEFAULT_MEMBERS = 32
ENCODING = {"zlib": True, "complevel": 1, "dtype": "float32", "least_significant_digit": 3}  # as synth's ensemble.nc


@dataclass
class EnsembleOptions:
    """Options of ``auvplan ensemble``.

    Attributes
    ----------
    method
        ``"series"`` (EnOI, from ``series`` files), ``"lagged"`` (each forecast file one issue) or ``"perturb"``.
    members
        Members to make; None: 32 (lagged: every issue given; else the newest ``members`` issues).
    seed
        Seed of the random draws (perturb).
    frames, interval, time_method
        The window's frames, as ``prep``'s (the ensemble must have a frame at every field time): from the
        forecast's first stamp (lagged: the newest issue's).
    land_value, temp_range
        As ``prep``'s: the land sentinel (None: none) and the plausible temperatures, °C.
    length_km, depth_m, amplitude, displacement_km
        ``perturb``: the correlation lengths, amplitude by depth (None: estimated) and displacement
        (:class:`auvplan.ocean.ensemble.PerturbSettings`).
    running_days, scale
        ``series``: the running mean's span (days) and the factor on the anomalies.
    """

    method: str = "perturb"
    members: int | None = None
    seed: int = 0
    frames: int = 21
    interval: str = "6h"
    time_method: str = "linear"
    land_value: float | None = -10.0
    temp_range: tuple[float, float] = TEMP_RANGE
    length_km: float = 50.0
    depth_m: float = 100.0
    amplitude: tuple[float, ...] | None = None
    displacement_km: float = 0.0
    running_days: float = 30.0
    scale: float = 1.0

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key."""
        found = []
        if self.method not in ENSEMBLE_METHODS:
            found.append(f"method: must be one of {', '.join(ENSEMBLE_METHODS)}, got '{self.method}'")
        if self.members is not None and self.members < 2:
            found.append(f"members: must be at least 2, got {self.members}")
        found += frame_problems(self.frames, self.interval, self.time_method)
        if (problem := range_problem(self.temp_range)) is not None:
            found.append(f"temp_range: {problem}")
        if not (np.isfinite(self.running_days) and self.running_days > 0):
            found.append(f"running_days: must be positive, got {self.running_days}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            found.append(f"scale: must be positive, got {self.scale}")
        return found + self.perturbation().problems()

    def perturbation(self) -> core.PerturbSettings:
        """The settings of ``perturb``."""
        return core.PerturbSettings(self.length_km, self.depth_m, self.amplitude, self.displacement_km)


def run(forecasts: Path | list[Path], output: Path, *, series: list[Path] | None = None, options: EnsembleOptions | None = None,
        overwrite: bool = False) -> xr.Dataset:
    """Build the ensemble of ``forecasts`` (lagged: one issue per file; else files splitting the time axis) and write
    ``output`` atomically (nothing written on a refusal); return it."""
    options = validated(options or EnsembleOptions(), "ensemble options")
    forecasts = [Path(p) for p in (forecasts if isinstance(forecasts, (list, tuple)) else [forecasts])]
    series = [Path(p) for p in series or []]
    inputs = {f"forecast_{i}" if len(forecasts) > 1 else "forecast": p for i, p in enumerate(forecasts)}
    inputs |= {f"series_{i}" if len(series) > 1 else "series": p for i, p in enumerate(series)}
    with files.claim([Path(output)], inputs, overwrite):
        if options.method == "lagged":
            opened = [ingest.open_dataset(p) for p in forecasts]
            sources = [str(p) for p in forecasts]
        else:
            opened, sources = [ingest.open_many(forecasts)], [str(forecasts[0])]
        series_ds = _open_series(series) if series else None
        ensemble = build(opened, options, series_ds, sources, str(series[0]) if series else "series")
        ensemble.attrs.update(files.provenance("ensemble", asdict(options), inputs))
        files.write_netcdf(ensemble, Path(output))
    return ensemble


def build(forecasts: list[xr.Dataset], options: EnsembleOptions, series: xr.Dataset | None = None,
          sources: list[str] | None = None, series_source: str = "series") -> xr.Dataset:
    """The ensemble dataset of opened forecasts (the work of :func:`run`, without files): ``temp(member, time, depth,
    lat, lon)`` °C float32, land NaN, CF-1.8, at the window's frames."""
    options = validated(options, "ensemble options")
    sources = sources or [f"forecast[{i}]" for i in range(len(forecasts))]
    temps = [ingest.load_temperature(ds, src, options.land_value, options.temp_range) for ds, src in zip(forecasts, sources)]
    if options.method != "lagged" and len(temps) > 1:
        raise ConfigError(f"--method {options.method}: takes one forecast (files that split its time axis); several issues are --method lagged")
    interval = parse_interval(options.interval)
    start = max(t.time.values[0] for t in temps)  # lagged: the newest issue's first stamp
    times = frame_times(start, options.frames, interval)
    framed = [interpolate_time(t, times, options.time_method, src).compute() for t, src in zip(temps, sources)]
    members = _members(framed, [t.time.values[0] for t in temps], options, series, sources[0], series_source)
    standard_name = ingest.temperature_standard_name(forecasts[0][ingest.find_variable(forecasts[0], "temp", sources[0])].attrs,
                                                     ingest.find_variable(forecasts[0], "temp", sources[0]))
    return dataset(members, options.method, standard_name)


def _members(framed: list[xr.DataArray], issued: list[np.datetime64], options: EnsembleOptions, series: xr.Dataset | None,
             source: str, series_source: str) -> xr.DataArray:
    """The members of ``options.method`` from the forecasts at the window's frames (``issued``: each one's first stamp)."""
    if options.method == "lagged":
        if len(framed) < 2:
            raise InputError(f"{source}: --method lagged needs at least 2 forecast issues (one file each), got {len(framed)}")
        count = options.members or len(framed)
        if count > len(framed):
            raise ConfigError(f"--members: {count} asked, but {len(framed)} forecast issues were given")
        _check_grids(framed, source)
        newest = np.argsort(issued, kind="stable")[-count:]
        return core.lagged_members([framed[i] for i in sorted(newest)])
    if options.method == "series":
        if series is None:
            raise ConfigError("--method series: give the longer series of the same product with --series FILE…")
        temp = ingest.load_temperature(series, series_source, options.land_value, options.temp_range)
        return core.series_members(framed[0], temp, options.members or DEFAULT_MEMBERS, options.running_days, options.scale, series_source)
    core.check_scales(options.perturbation(), framed[0], source)
    return core.perturbed_members(framed[0], options.members or DEFAULT_MEMBERS, np.random.default_rng(options.seed), options.perturbation())


def _check_grids(framed: list[xr.DataArray], source: str) -> None:
    for other in framed[1:]:
        for d in ("depth", "lat", "lon"):
            if other[d].size != framed[0][d].size or not np.allclose(other[d].values, framed[0][d].values):
                raise InputError(f"{source}: the forecast issues' {d} grids differ ({framed[0][d].size} and {other[d].size} values); "
                                 "a lagged ensemble needs one grid")


def dataset(members: xr.DataArray, method: str, standard_name: str) -> xr.Dataset:
    """ensemble.nc's layout (docs/formats.md) of the members, in its encoding."""
    coords = {d: (d, members[d].values, CF_COORDINATES[d]) for d in core.DIMS}
    coords["member"] = ("member", members.member.values.astype(np.int32), {"standard_name": "realization", "units": "1",
                                                                            "long_name": "ensemble member"})
    temp = members.astype(np.float32).variable.copy()
    temp.attrs = {"units": "degC", "standard_name": standard_name, "long_name": f"ensemble member {standard_name.replace('_', ' ')}"}
    ds = xr.Dataset({"temp": temp}, coords=coords, attrs={
        "Conventions": CONVENTIONS, "title": f"prior ensemble ({method}; auvplan ensemble)", "auvplan_format": "ensemble/1",
        "ensemble_method": method, "members": int(members.sizes["member"])})
    return files.with_encoding(ds, {"temp": ENCODING})


def spread_table(ensemble: xr.Dataset) -> list[tuple[float, float]]:
    """(depth m, spread °C) of each layer (:func:`auvplan.ocean.ensemble.spread_by_depth`)."""
    spread = core.spread_by_depth(ensemble["temp"].astype(np.float64))
    return [(float(z), float(s)) for z, s in zip(spread.depth.values, spread.values)]


def _open_series(paths: list[Path]) -> xr.Dataset:
    """The series, lazily in frames of one where dask is installed: the plausibility check and the running mean stream
    through it frame by frame, and only the snapshots the members need are kept in memory."""
    try:
        import dask  # noqa: F401
    except ImportError:
        return ingest.open_many(paths)
    return ingest.open_many(paths, {"time": 1})
