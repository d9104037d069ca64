"""One analysis step at 20× the paper's cells with 1,000 observations, time and peak memory.

The grid: 32 layers (the synthetic ocean's depths) × 228 × 228 cells of 0.1° (20 × the paper's
32 × 51 × 51), a shelf of land in one corner; ``--members`` random members. The observations: a
fleet of 20 gliders, each diving 0–200 m in a saw-tooth over 6 h at 0.3 m s-1, 50 samples each,
all in one frame. For each count of observations (250, then 1,000) it prints the time of the
neighbour search (the sparse taper), of each localised filter's analysis (lpf, letkf), and once
the time of one propagation step,
the points the observations reach, the taper's memory, the peak memory (tracemalloc) above the
ensemble, and what a dense points × observations taper would have needed.

    .venv/bin/python -m benchmarks.assimilate_scale [--members 32] [--scale 20]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np

from auvplan.da.localize import ocean_taper
from auvplan.da.methods import FILTERS
from auvplan.da.observe import WaterSampler
from auvplan.geo import KM_PER_DEG
from auvplan.ocean.model import OceanGrid, TracerModel
from auvplan.ocean.synth import layer_depths

MiB = 2**20


def grid(scale: float) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
    """Axes ``(depth, lat, lon)`` and the water mask of ``scale`` × the paper's cells."""
    side = int(round(51 * np.sqrt(scale)))
    depth, lat, lon = layer_depths(32), 12 + 0.1 * np.arange(side), 110 + 0.1 * np.arange(side)
    water = np.ones((depth.size, side, side), bool)
    water[20:, : side // 4, : side // 4] = False
    return (depth, lat, lon), water


def gliders(axes, n_obs: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``depth``, ``lat``, ``lon`` of 20 gliders' saw-tooth dives, ``n_obs`` samples in all."""
    _, lat, lon = axes
    each = n_obs // 20
    start_lat, start_lon = rng.uniform(lat[5], lat[-5], 20), rng.uniform(lon[5], lon[-5], 20)
    heading = rng.uniform(0, 2 * np.pi, 20)
    km = np.linspace(0, 0.3 * 6 * 3.6, each)  # 6 h at 0.3 m/s
    obs_lat = start_lat[:, None] + np.cos(heading)[:, None] * km / KM_PER_DEG
    obs_lon = start_lon[:, None] + np.sin(heading)[:, None] * km / (KM_PER_DEG * np.cos(np.deg2rad(start_lat[:, None])))
    dive = 200 * np.abs(((np.arange(each) / 12.5) % 2) - 1)  # 0–200 m and back, 4 dives
    return np.broadcast_to(dive, obs_lat.shape).ravel(), obs_lat.ravel(), obs_lon.ravel()


def measure(func, *args):
    """``(result, seconds, peak MiB)`` of ``func(*args)`` (peak: tracemalloc, above what was allocated before)."""
    tracemalloc.start()
    start = time.perf_counter()
    result = func(*args)
    seconds = time.perf_counter() - start
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return result, seconds, peak / MiB


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=32)
    parser.add_argument("--scale", type=float, default=20.0, help="cells per frame, in units of the paper's 32 × 51 × 51")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    axes, water = grid(args.scale)
    n = int(water.sum())
    X = 20 + rng.normal(size=(args.members, n))
    print(f"grid {water.shape} ({water.size / (32 * 51 * 51):.1f}× the paper's cells), {n:,} water cells, {args.members} members "
          f"(ensemble {X.nbytes / MiB:.0f} MiB)")
    model = TracerModel(OceanGrid(axes[2], axes[1], axes[0], water), kappa_h=0.0, max_dt=21600.0, interpolation="linear")
    u, v = (rng.normal(0, 0.3, (args.members, *water.shape)).astype(np.float32) for _ in range(2))
    increment = (X - 20).astype(np.float32)
    for call in ("first (kernel compiled or loaded)", "second"):
        _, seconds, peak = measure(model.advect_water, increment, (u, u), (v, v), 21600.0)
        print(f"propagation of every member's increment, one step, {call} call: {seconds:.2f} s, peak {peak:.0f} MiB")
    del u, v, increment
    for n_obs in (250, 1000):
        depth, lat, lon = gliders(axes, n_obs, rng)
        HX = WaterSampler(axes, water, depth, lat, lon)(X)
        wet = np.isfinite(HX).all(axis=0)  # samples below the shelf's seabed have no water around them
        depth, lat, lon, HX = depth[wet], lat[wet], lon[wet], HX[:, wet]
        y = HX.mean(axis=0) + rng.normal(0, 0.3, HX.shape[1])
        taper, seconds, peak = measure(ocean_taper, OceanGrid(axes[2], axes[1], axes[0], water), lon, lat, depth, 50.0, 100.0)
        sparse_mib = (taper.weights.data.nbytes + taper.weights.indices.nbytes + taper.weights.indptr.nbytes + taper.points.nbytes) / MiB
        print(f"{HX.shape[1]} observations (20 gliders): neighbour search {seconds:.2f} s, peak {peak:.0f} MiB · "
              f"{taper.points.size:,} points reached "
              f"({taper.weights.nnz:,} pairs, {sparse_mib:.1f} MiB; a dense taper: {n * HX.shape[1] * 8 / 2**30:.1f} GiB)")
        for name, cls in FILTERS.items():
            chosen = cls()
            if not chosen.localised:
                continue  # the global pf does not localise
            (_, effective), seconds, peak = measure(chosen.analyse, X, HX, y, taper, np.random.default_rng(0))
            print(f"  {name:5s}: analysis {seconds:6.2f} s, peak {peak:6.0f} MiB above the ensemble (ESS {effective:.1f})")


if __name__ == "__main__":
    main()
