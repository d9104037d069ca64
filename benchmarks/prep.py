"""Prep of a paper-size input and synth of the default ocean: wall time and peak memory.

Prints wall time and peak resident memory of each, measured in a fresh child process so the
figure includes everything the command really holds (interpreter, libraries, HDF5 buffers).

    .venv/bin/python benchmarks/prep.py

Targets on the 2-core reference machine: prep < 2 s and < 1 GB; synth < 60 s.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

PAPER_FRAMES, PAPER_LAYERS, PAPER_CELLS = 11, 32, 51


def paper_size_inputs(folder: Path) -> tuple[Path, Path]:
    """A forecast 11 × 32 × 51 × 51 (12-hourly, −10 on land) and currents 6 × 32 × 51 × 51 (daily)."""
    rng = np.random.default_rng(0)
    depth = np.linspace(0, 3000, PAPER_LAYERS)
    lat, lon = np.linspace(15, 20, PAPER_CELLS), np.linspace(112, 117, PAPER_CELLS)
    start = pd.Timestamp("2021-07-01")
    profile = 2.5 + 26.5 * np.exp(-depth / 300.0)
    temp = profile[None, :, None, None] + rng.normal(0, 0.5, (PAPER_FRAMES, PAPER_LAYERS, PAPER_CELLS, PAPER_CELLS))
    seabed = 4000 * (1 - np.exp(-np.add.outer(lat - 15, lon - 112) / 2))
    land = depth[:, None, None] >= seabed[None]
    temp[:, land] = -10.0
    forecast = xr.Dataset(
        {"t": (("time", "depth", "lat", "lon"), temp.astype(np.float32))},
        coords={"time": start + pd.to_timedelta(np.arange(PAPER_FRAMES) * 12, unit="h"), "depth": depth, "lat": lat, "lon": lon},
    )
    clat, clon = np.linspace(14.9, 20.1, PAPER_CELLS), np.linspace(111.9, 117.1, PAPER_CELLS)
    flow = rng.normal(0, 0.3, (6, PAPER_LAYERS, PAPER_CELLS, PAPER_CELLS)).astype(np.float32)
    currents = xr.Dataset(
        {
            "u": (("time", "depth", "latitude", "longitude"), flow, {"standard_name": "eastward_sea_water_velocity"}),
            "v": (("time", "depth", "latitude", "longitude"), -flow, {"standard_name": "northward_sea_water_velocity"}),
        },
        coords={"time": start + pd.to_timedelta(np.arange(6) * 24, unit="h"), "depth": depth, "latitude": clat, "longitude": clon},
    )
    paths = folder / "forecast.nc", folder / "currents.nc"
    forecast.to_netcdf(paths[0], encoding={"t": {"_FillValue": None}})
    currents.to_netcdf(paths[1])
    return paths


def in_child(code: str) -> tuple[float, float]:
    """Run ``code`` in a fresh interpreter; it leaves its wall seconds in ``seconds``. (s, peak RSS GiB)."""
    report = "; import resource; print(seconds, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    out = subprocess.run([sys.executable, "-c", code + report], check=True, capture_output=True, text=True).stdout
    seconds, peak_kib = out.strip().splitlines()[-1].split()
    return float(seconds), float(peak_kib) / 2**20


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        forecast, currents = paper_size_inputs(folder)
        prep_code = (
            "import time; from auvplan.steps import prep; t = time.perf_counter(); "
            f"prep.run({str(forecast)!r}, {str(folder / 'field.nc')!r}, currents={str(currents)!r}); "
            "seconds = time.perf_counter() - t"
        )
        seconds, peak = in_child(prep_code)
        print(f"prep  paper-size (11×32×51×51 + currents 6×32×51×51): {seconds:6.2f} s wall, peak RSS {peak:.2f} GiB  (target < 2 s, < 1 GB)")
        synth_code = (
            "import time; from auvplan.steps import synth; from auvplan.ocean.synth import SynthConfig; "
            f"t = time.perf_counter(); synth.run({str(folder / 'ocean')!r}, SynthConfig()); seconds = time.perf_counter() - t"
        )
        seconds, peak = in_child(synth_code)
        print(f"synth default ocean (1/6°, 32 layers, 32 members):     {seconds:6.2f} s wall, peak RSS {peak:.2f} GiB  (target < 60 s)")


if __name__ == "__main__":
    main()
