"""``auvplan prep``: forecast (+ currents) → field.nc."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from auvplan import io
from auvplan.errors import ConfigError, OutputError
from auvplan.ocean import ingest
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times, parse_interval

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
    """

    frames: int = 21
    interval: str = "6h"
    time_method: str = "linear"
    land_value: float | None = -10.0
    n_quantiles: int = 1000


# Uncompressed: field.nc is an intermediate read whole by every later step, and zlib would
# triple the write time of a paper-size field for a file of tens of MB.
ENCODING = {"dtype": "float32"}


def run(forecast: Path, output: Path, currents: Path | None = None, options: PrepOptions | None = None, overwrite: bool = False) -> xr.Dataset:
    """Read the forecast (and currents), build the field, write ``output`` atomically; return it.

    When ``currents`` is None but the forecast file itself holds velocities, those are used.
    """
    options = options or PrepOptions()
    forecast, output = Path(forecast), Path(output)
    io.check_writable(output, overwrite)
    for source in (forecast, currents):
        if source is not None and output.resolve() == Path(source).resolve():
            raise OutputError(f"{output}: is also an input; write the field to another file")
    interval = parse_interval(options.interval)
    frame_times(np.datetime64("2000-01-01"), options.frames, interval)  # options first: no warning before their error
    if options.land_value is not None and not np.isfinite(options.land_value):
        raise ConfigError(f"--land-value must be a finite number or 'none', got {options.land_value}")
    forecast_ds = ingest.open_dataset(forecast)
    temp = ingest.load_temperature(forecast_ds, forecast, options.land_value)
    _warn_coarse_frames(temp, interval, forecast)
    if currents is None:
        flow = ingest.load_currents(forecast_ds, forecast, required=False)
    else:
        flow = ingest.load_currents(ingest.open_dataset(currents), currents)
    if currents is None and flow is not None:
        log.info("%s: using the velocities found in the forecast file", forecast)
    times = frame_times(temp.time.values[0], options.frames, interval)
    field = build_field(temp, times, flow, options.time_method, options.n_quantiles, (str(forecast), str(currents or forecast)))
    inputs = {"forecast": forecast} | ({"currents": Path(currents)} if currents is not None else {})
    field.attrs.update(io.provenance("prep", asdict(options), inputs))
    field.attrs["frame_interval"] = str(interval)
    encoding = {name: ENCODING for name, var in field.data_vars.items() if var.dtype.kind == "f"}
    io.write_netcdf(field, output, encoding)
    return field


def _warn_coarse_frames(temp: xr.DataArray, interval: pd.Timedelta, path: Path) -> None:
    """Tell the user when the forecast frames are far coarser than the output frames."""
    spacing = pd.Timedelta(np.max(np.diff(temp.time.values)))
    if spacing > 8 * interval:
        log.warning(
            "%s: forecast frames are up to %s apart, %.0f× the %s output interval; the frames in between "
            "are blends of two distant states",
            path, spacing, spacing / interval, interval,
        )
