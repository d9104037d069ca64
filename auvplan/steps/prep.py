"""``auvplan prep``: forecast (+ currents) → field.nc."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from auvplan import files
from auvplan.contracts import TEMP_RANGE, range_problem
from auvplan.env.info import InfoSettings, check_members, info_variables
from auvplan.errors import ConfigError, InputError
from auvplan.ocean import ingest
from auvplan.ocean.field import STAGES as FIELD_STAGES
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_problems, frame_times, parse_interval
from auvplan.schema import validated

log = logging.getLogger(__name__)


@dataclass
class PrepOptions:
    """Options of ``auvplan prep``.

    Attributes
    ----------
    frames
        Number of output frames (the paper: 21).
    interval
        Time between output frames, a pandas duration string (the paper: ``"6h"``).
    time_method
        ``"linear"`` or ``"cubic"`` interpolation between forecast frames.
    land_value
        Sentinel marking land and seabed in the temperature (the paper: −10); None for none.
    n_quantiles
        Size of the RankGauss quantile tables.
    temp_range
        Plausible temperatures, °C (lowest, highest); a forecast with values outside is refused.
    info
        Taper radii, observation error and EOF count of the info reward's tables (with ``ensemble``).
    """

    frames: int = 21
    interval: str = "6h"
    time_method: str = "linear"
    land_value: float | None = -10.0
    n_quantiles: int = 1000
    temp_range: tuple[float, float] = TEMP_RANGE
    info: InfoSettings = field(default_factory=InfoSettings)

    def problems(self) -> list[str]:
        """Values out of range, each message starting with its key (see :mod:`auvplan.schema`)."""
        found = []
        found += frame_problems(self.frames, self.interval, self.time_method)
        if self.land_value is not None and not np.isfinite(self.land_value):
            found.append(f"land_value: must be a finite number or none, got {self.land_value}")
        if self.n_quantiles < 2:
            found.append(f"n_quantiles: must be at least 2, got {self.n_quantiles}")
        if (problem := range_problem(self.temp_range)) is not None:
            found.append(f"temp_range: {problem}")
        found += [f"info.{problem}" for problem in self.info.problems()]
        return found


# Uncompressed: field.nc is an intermediate read whole by every later step, and zlib would
# triple the write time of a paper-size field for a file of tens of MB.
ENCODING = {"dtype": "float32"}


CHUNK_DIMS = ("depth", "lat", "lon")  # time stays whole: interpolation and gradients need it
# a forecast of more values than this is prepped in blocks when no --chunks is given (and dask is installed): in memory,
# prep holds ~135 bytes per input value, so a dense 8 M-value forecast (9 MB compressed) took 1.1 GB; in blocks, 0.5 GB
AUTO_BLOCK_VALUES = 4_000_000
AUTO_BLOCKS = {"lat": 64, "lon": 64}


def stages(ensemble: bool) -> tuple[str, ...]:
    """The stages of a prep, in order (``on_stage`` of :func:`run` is called as each begins); ``ensemble``: with its tables."""
    return ("reading", *FIELD_STAGES, *(("information tables",) if ensemble else ()), "writing")


def run(
    forecast: Path | list[Path], output: Path, *, currents: Path | list[Path] | None = None, options: PrepOptions | None = None,
    overwrite: bool = False, chunks: dict | None = None, ensemble: Path | None = None, on_stage: Callable[[str], None] | None = None,
) -> xr.Dataset:
    """Read the forecast (and currents), build the field, write ``output`` atomically; return it.

    ``forecast`` (and ``currents``) may be several files that split the time axis. When
    ``currents`` is None but the forecast itself holds velocities, those are used. With
    ``chunks`` (e.g. ``{"lat": 64, "lon": 64}``) every array is dask-backed and computed block by
    block while the file is written, on the active dask scheduler; the numbers are those of the
    in-memory run. With ``ensemble`` (members on the forecast's grid, over the field's frames)
    the tables of the info reward are added (built in memory; not with ``chunks``). ``on_stage(name)`` is called as each
    of :func:`stages` begins (with ``chunks``, the work is done while writing).
    """
    options = validated(options or PrepOptions(), "prep options")
    forecasts, flows = _paths(forecast), _paths(currents)
    output = Path(output)
    if ensemble is not None and chunks is not None:
        raise ConfigError("--ensemble builds its tables in memory: give it without --chunks, --scheduler or --workers")
    inputs = _roles("forecast", forecasts) | _roles("currents", flows) | {"ensemble": None if ensemble is None else Path(ensemble)}
    with files.claim([output], inputs, overwrite):
        return _prep(forecasts, flows, output, options, chunks, ensemble, _logged(on_stage or (lambda name: None), output))


def _logged(on_stage: Callable[[str], None], output: Path) -> Callable[[str], None]:
    """``on_stage`` that also logs how long each stage took (shown with ``-v``)."""
    import time

    begun: list[tuple[str, float]] = []

    def stage(name: str) -> None:
        now = time.perf_counter()
        if begun:
            log.info("%s: %s took %.1f s", output, begun[-1][0], now - begun[-1][1])
        begun.append((name, now))
        on_stage(name)

    return stage


def _prep(forecasts: list[Path], flows: list[Path], output: Path, options: PrepOptions, chunks: dict | None,
          ensemble: Path | None, on_stage: Callable[[str], None]) -> xr.Dataset:
    on_stage("reading")
    if chunks is None and ensemble is None:
        chunks = _blocks_for_size(forecasts)
    lazy = chunks is not None
    # read in frames of the blocks asked for; interpolation then merges each block's frames
    reading = None if chunks is None else {"time": 1} | {d: c for d, c in chunks.items() if c != "auto"}
    forecast_ds = ingest.open_many(forecasts, reading)
    flow_ds = ingest.open_many(flows, None if chunks is None else {"time": 1}) if flows else None
    members = None if ensemble is None else ensemble_temperature(ingest.open_dataset(ensemble), str(ensemble), Path(ensemble))
    sources = (str(forecasts[0]), str((flows or forecasts)[0]), str(ensemble))
    with ingest.read_errors(" or ".join(dict.fromkeys(map(str, forecasts + flows)))):  # (the forecast's or the currents' values)
        field = build(forecast_ds, flow_ds, members, options, chunks, sources, on_stage)
    inputs = _roles("forecast", forecasts) | _roles("currents", flows) | ({"ensemble": Path(ensemble)} if ensemble is not None else {})
    field.attrs.update(files.provenance("prep", asdict(options) | {"chunks": chunks}, inputs))
    on_stage("writing")
    files.write_netcdf(field, output)  # (in the encoding build gave it)
    return xr.open_dataset(output) if lazy else field


def _blocks_for_size(forecasts: list[Path]) -> dict | None:
    """:data:`AUTO_BLOCKS` for a forecast of more than :data:`AUTO_BLOCK_VALUES` values (where dask is installed), else None."""
    with ingest.open_many(forecasts, None) as ds:
        values = max((var.size for var in ds.data_vars.values()), default=0)
    if values <= AUTO_BLOCK_VALUES:
        return None
    try:
        import dask  # noqa: F401 - the blocks need it
    except ImportError:
        log.info("%s: %d values prepped in memory (install auvplan[dask] to prep it in blocks)", forecasts[0], values)
        return None
    log.info("%s: %d values: prepped in blocks of %s", forecasts[0], values, AUTO_BLOCKS)
    return dict(AUTO_BLOCKS)


def build(forecast: xr.Dataset, currents: xr.Dataset | None, members: xr.DataArray | None, options: PrepOptions,
          chunks: dict | None = None, sources: tuple[str, str, str] = ("forecast", "currents", "ensemble"),
          on_stage: Callable[[str], None] | None = None) -> xr.Dataset:
    """The field of opened datasets (the work of :func:`run`, without files).

    Parameters
    ----------
    forecast, currents
        Opened (CF-decoded) datasets: the temperature forecast, velocities on any regular grid
        (None: those of the forecast, if any).
    members
        The prior members' temperature for the info tables (:func:`ensemble_temperature`), or None.
    options
        Validated options.
    chunks
        None: in memory (dask-backed inputs are computed where a step needs them). A dict: dask
        blocks of ``depth``/``lat``/``lon`` (time whole), or ``{}`` for the blocks the inputs
        already have; every variable is then a dask array, computed when written.
    sources
        Names of the forecast, the currents and the ensemble in messages (file names, or roles).
    on_stage
        Called with the name of each stage of the field (:data:`auvplan.ocean.field.STAGES`, then ``"information tables"``)
        as it begins.
    """
    interval = parse_interval(options.interval)
    temp = ingest.load_temperature(forecast, sources[0], options.land_value, options.temp_range)
    _warn_coarse_frames(temp, interval, sources[0])
    if currents is not None:
        flow = ingest.load_currents(currents, sources[1])
    else:
        flow = ingest.load_currents(forecast, sources[0], required=False)
        if flow is not None:
            log.info("%s: using the velocities found in the forecast file", sources[0])
    if flow is not None:  # currents in the temperature's longitude convention (−180…180 or 0–360)
        flow = tuple(ingest.align_longitudes(c, temp.lon.values) for c in flow)
    if chunks is not None:
        temp = temp.chunk({"time": -1, **({d: chunks.get(d, -1) for d in CHUNK_DIMS} if chunks else {})})
        flow = None if flow is None else tuple(c.chunk({"time": 1}) for c in flow)
    times = frame_times(temp.time.values[0], options.frames, interval)
    if members is not None:  # before the work: a mismatched ensemble is refused at once
        check_members(members, xr.Dataset(coords={"time": times, **{d: temp[d].values for d in ("depth", "lat", "lon")}}), sources[2])
    field = build_field(temp, times, flow, options.time_method, options.n_quantiles, sources[:2], on_stage)
    if members is not None:
        (on_stage or (lambda name: None))("information tables")
        field = field.assign(info_variables(members, field, options.info, sources[2]))
    field.attrs["frame_interval"] = str(interval)
    return files.with_encoding(field, {name: ENCODING for name, var in field.data_vars.items() if var.dtype.kind == "f"})


def ensemble_temperature(ensemble: xr.Dataset, path: str, file: Path | None = None) -> xr.DataArray:
    """The members' temperature ``(member, time, depth, lat, lon)`` of an ensemble (a member dimension is required), in memory;
    ``file``: as in :func:`~auvplan.loaders.prior_from`."""
    from auvplan.loaders import MEMBER_DIMS, prior_from

    if not any(d in ensemble.dims for d in MEMBER_DIMS):
        raise InputError(f"{path}: has no member dimension ({', '.join(MEMBER_DIMS)}); --ensemble needs the members themselves")
    return prior_from(ensemble, path, None, np.random.default_rng(0), file).temp.compute()


def _paths(given: Path | list[Path] | None) -> list[Path]:
    return [] if given is None else [Path(p) for p in given] if isinstance(given, (list, tuple)) else [Path(given)]


def _roles(role: str, paths: list[Path]) -> dict[str, Path]:
    """``{"forecast": a}`` for one file, ``{"forecast_0": a, "forecast_1": b, …}`` for several."""
    return {role: paths[0]} if len(paths) == 1 else {f"{role}_{i}": path for i, path in enumerate(paths)}


def _warn_coarse_frames(temp: xr.DataArray, interval: pd.Timedelta, path: Path) -> None:
    """Tell the user when the forecast frames are far coarser than the output frames."""
    spacing = pd.Timedelta(np.max(np.diff(temp.time.values)))
    if spacing > 8 * interval:
        log.warning(
            "%s: forecast frames are up to %s apart, %.0f× the %s output interval; the frames in between "
            "are blends of two distant states",
            path, spacing, spacing / interval, interval,
        )
