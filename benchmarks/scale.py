"""Prep of a field larger than the workers' memory, assimilation on 1 and 2 workers.

1. A forecast with ``--scale`` × the paper's cells (default 20: 32 layers × 228 × 228 instead of
   32 × 51 × 51; 11 frames, currents on the same grid), stored as CMEMS stores it (netCDF chunks
   of one frame). ``auvplan prep --chunks`` runs on a LocalCluster of 2 workers, each capped at
   ``--worker-memory`` (default 600 MB, less than the 789 MiB field.nc it writes). Prints the
   wall time and the peak memory of the client and of each worker, the same prep in memory (in
   a child process) beside it, and whether the two fields are equal.
2. The paper-size assimilation window (64 members, 32 × 51 × 51, 21 frames, lpf) in this process,
   then on LocalClusters of 1 and 2 workers, threads (as ``assimilate --workers`` starts them)
   and processes: the speed-up from 1 to 2 workers, and equality.

    .venv/bin/python -m benchmarks.scale [--scale 20] [--worker-memory 600MB]
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import xarray as xr

from auvplan.da.window import Settings, run_window
from auvplan.parallel import cluster
from auvplan.steps import prep

PAPER_CELLS = 32 * 51 * 51


class PeakMemory:
    """Samples the RSS of this process and of its children (the workers) every 50 ms."""

    def __init__(self):
        self.client, self.workers, self._stop = 0, {}, threading.Event()
        self._thread = threading.Thread(target=self._sample, daemon=True)

    def _sample(self):
        me = psutil.Process()
        while not self._stop.wait(0.05):
            self.client = max(self.client, me.memory_info().rss)
            for child in me.children(recursive=True):
                try:
                    self.workers[child.pid] = max(self.workers.get(child.pid, 0), child.memory_info().rss)
                except psutil.NoSuchProcess:
                    pass

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


def big_forecast(folder: Path, scale: float) -> tuple[Path, Path]:
    """Eddy-like temperature and currents on ``scale`` × the paper's cells, one netCDF chunk per frame."""
    side = int(round(51 * np.sqrt(scale)))
    lon, lat, depth = np.linspace(110, 110 + 5 * side / 51, side), np.linspace(12, 12 + 5 * side / 51, side), np.geomspace(1, 1000, 32)
    times = pd.date_range("2020-01-01", periods=11, freq="12h")
    rng = np.random.default_rng(0)
    y, x = np.meshgrid(lat, lon, indexing="ij")
    eddies = sum(np.exp(-((x - rng.uniform(lon[0], lon[-1])) ** 2 + (y - rng.uniform(lat[0], lat[-1])) ** 2) / 0.5) * rng.normal() for _ in range(40))
    profile = 28 - 6 * np.log10(depth)[:, None, None]
    temp = np.stack([profile + (1 - depth[:, None, None] / 1500) * (eddies + 0.05 * k) for k in range(len(times))]).astype(np.float32)
    temp[:, 20:, : side // 4, : side // 4] = -10.0  # a shelf: land below 20 layers in one corner
    u = np.repeat(np.gradient(eddies, axis=0)[None, None] * 0.3, 32, axis=1).repeat(len(times), axis=0).astype(np.float32)
    dims, coords = ("time", "depth", "lat", "lon"), {"time": times, "depth": depth, "lat": lat, "lon": lon}
    chunking = {"chunksizes": (1, 32, side, side)}
    forecast, currents = folder / "forecast.nc", folder / "currents.nc"
    xr.Dataset({"temp": (dims, temp)}, coords=coords).to_netcdf(forecast, encoding={"temp": chunking})
    xr.Dataset({"u": (dims, u), "v": (dims, -u)}, coords=coords).to_netcdf(currents, encoding={"u": chunking, "v": chunking})
    return forecast, currents


def in_memory_prep(forecast: Path, currents: Path, out: Path) -> tuple[float, float]:
    """Wall seconds and peak RSS (GiB) of the in-memory prep, run in a child process."""
    code = f"from auvplan.steps import prep; prep.run({str(forecast)!r}, {str(out)!r}, currents={str(currents)!r})"
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True)
    return time.perf_counter() - start, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 2**20


def equal_fields(a: Path, b: Path) -> bool:
    with xr.open_dataset(a) as left, xr.open_dataset(b) as right:
        return all(np.array_equal(left[n].values, right[n].values, equal_nan=True) for n in left.data_vars)


def bench_prep(scale: float, worker_memory: str) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        forecast, currents = big_forecast(folder, scale)
        cells = xr.open_dataset(forecast).temp[0].size
        print(f"prep: forecast {cells / PAPER_CELLS:.1f}× the paper's cells ({cells:,} per frame, 11 frames), "
              f"2 workers capped at {worker_memory}")
        with cluster(workers=2, memory_limit=worker_memory), PeakMemory() as peak:
            start = time.perf_counter()
            prep.run(forecast, folder / "dask.nc", currents=currents, chunks={"lat": 48, "lon": 48})
            seconds = time.perf_counter() - start
        size = (folder / "dask.nc").stat().st_size / 2**20
        workers = ", ".join(f"{rss / 2**20:.0f}" for rss in sorted(peak.workers.values(), reverse=True)[:2])
        print(f"  dask:      {seconds:6.1f} s · field.nc {size:.0f} MiB · peak RSS client {peak.client / 2**20:.0f} MiB, workers {workers} MiB")
        mem_seconds, mem_peak = in_memory_prep(forecast, currents, folder / "memory.nc")
        print(f"  in memory: {mem_seconds:6.1f} s · peak RSS {mem_peak * 1024:.0f} MiB")
        print(f"  fields equal: {equal_fields(folder / 'dask.nc', folder / 'memory.nc')}")


def bench_assimilate() -> None:
    from benchmarks.assimilate import paper_case

    with tempfile.TemporaryDirectory() as tmp:
        prior, _, obs = paper_case(Path(tmp))
    print(f"assimilate (lpf, {prior.sizes['member']} members × {prior.temp.shape[1:]}, {obs.value.size} samples):")
    start = time.perf_counter()
    reference = run_window(prior, obs, Settings(), np.random.default_rng(0))
    print(f"  this process: {time.perf_counter() - start:6.1f} s")
    for kind, processes in (("threads", False), ("processes", True)):  # auvplan assimilate --workers uses threads
        seconds = {}
        for workers in (1, 2):
            with cluster(workers=workers, processes=processes) as client:
                start = time.perf_counter()
                result = run_window(prior, obs, Settings(), np.random.default_rng(0), client=client)
                seconds[workers] = time.perf_counter() - start
            same = np.array_equal(result.mean, reference.mean, equal_nan=True)
            print(f"  {workers} worker {kind}: {seconds[workers]:6.1f} s · analysis equal to this process's: {same}")
        print(f"  speed-up 1 → 2 worker {kind}: {seconds[1] / seconds[2]:.2f}×")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=20.0, help="cells per frame, in units of the paper's")
    parser.add_argument("--worker-memory", default="600MB", help="memory cap of each of the 2 workers")
    parser.add_argument("--skip-assimilate", action="store_true")
    args = parser.parse_args()
    bench_prep(args.scale, args.worker_memory)
    if not args.skip_assimilate:
        bench_assimilate()


if __name__ == "__main__":
    main()
