"""Benchmark of issue #6: assimilation speed at paper size, and the Lorenz-96 twin experiment.

Paper size: 64 members on 32 × 51 × 51 (0.1°), 21 frames, 5 AUVs on random paths sampling the
truth, with propagation. The prior is the synthetic forecast perturbed into 64 members, each
advanced with the forecast's currents. Prints the time per analysis step of each method and the
whole window for lpf (target ≤ 20 s on the 2-core CPU). Then the Lorenz-96 analysis RMSE of
each filter at N = 10, 20, 40 (1000 cycles after 200 of spin-up; DAPPER's LETKF at N = 10: ~0.2).

    .venv/bin/python -m benchmarks.assimilate
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from auvplan.da.cycle import METHODS, Settings, run_window, score
from auvplan.da.lorenz96 import twin
from auvplan.da.perturb import perturbed_members
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from auvplan.ocean.synth import SynthConfig, simulate
from auvplan.steps import assimilate, plan

SCENARIO = Path(__file__).parents[1] / "examples" / "scenarios" / "table4.yaml"


def paper_case(folder: Path):
    ocean = simulate(SynthConfig(resolution=0.1, members=1))
    temp = ocean.forecast.temp
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))
    field.to_netcdf(folder / "field.nc")
    ocean.truth.to_netcdf(folder / "truth.nc")
    plan.run(folder / "field.nc", SCENARIO, folder / "paths.nc", planner="random", truth=folder / "truth.nc", seed=0)
    members = perturbed_members(field.temp, 64, np.random.default_rng(0))
    prior = xr.Dataset({"temp": members, "u": field.u.expand_dims(member=64), "v": field.v.expand_dims(member=64)})
    truth = assimilate.truth_on(prior, folder / "truth.nc")
    obs, _ = assimilate.load_observations(folder / "paths.nc", truth, 0.1, np.random.default_rng(0))
    return prior, truth, obs


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        prior, truth, obs = paper_case(Path(tmp))
    print(f"prior: {prior.sizes['member']} members × {prior.temp.shape[1:]} (time, depth, lat, lon); {obs.value.size} samples from 5 AUVs")
    for method in METHODS:
        start = time.perf_counter()
        result = run_window(prior, obs, Settings(method=method), np.random.default_rng(0))
        seconds = time.perf_counter() - start
        print(f"{method:5s}: {seconds / 21:5.2f} s per analysis step (propagation included), window {seconds:6.1f} s"
              f"{'  (target ≤ 20 s)' if method == 'lpf' else ''} · RMSE prior {score(result.prior_mean, truth.values):.4f} → "
              f"analysis {score(result.mean, truth.values):.4f} °C")
    print("Lorenz-96 (40 variables, F = 8, all observed, R = I), time-mean analysis RMSE:")
    for method in ("letkf", "lpf", "pf"):
        row = "  ".join(f"N={n}: {twin(method, n, cycles=1000, spinup=200):.3f}" for n in (10, 20, 40))
        print(f"  {method:5s} {row}")


if __name__ == "__main__":
    main()
