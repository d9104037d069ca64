"""Assimilation at paper size, today's code against a reference commit, and Lorenz-96.

Paper size: 64 members on 32 × 51 × 51 (0.1°), 21 frames, 5 AUVs on random paths sampling the
truth, with propagation: ``auvplan synth --resolution 0.1 --members 64``, ``prep``, ``plan
--planner random`` (or ``--data DIR`` holding ensemble.nc, truth.nc and paths.nc from them).

The reference is the code of commit :data:`REFERENCE` (before issue #14), extracted with ``git
archive`` into a temporary folder; each measurement runs in a child process with either tree
first on ``PYTHONPATH``, the reference and the current code alternately on the same files.
Printed: for each filter the seconds of the window (``run_window``, propagation included) and of
reading the ensemble, old and new, wall and CPU (on a shared machine the CPU seconds are the
steadier figure), the ratios, and how far the analyses differ (the pf's noise is drawn anew: its
analyses are compared at jitter 0 and by their score against the truth); then the whole ``auvplan
assimilate --method lpf --members 64`` command, old and new, and the difference of the two
analysis.nc files. The new code's compiled kernels (numba) are cached on disk by the first run
of a fresh install; run the benchmark twice to leave that compilation out; then the Lorenz-96 analysis RMSE of each filter at N = 10, 20, 40
(1000 cycles after 200 of spin-up; DAPPER's LETKF at N = 10: ~0.2).

    .venv/bin/python -m benchmarks.assimilate [--data DIR] [--methods lpf pf letkf] [--skip-command] [--skip-lorenz]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.contracts import paths_upgraded
from auvplan.da.lorenz96 import twin
from auvplan.da.methods import FILTERS
from auvplan.da.window import score

ROOT = Path(__file__).parents[1]
REFERENCE = "7386923"  # "lpf and letkf: name each block's points once", the last commit before issue #14
SCENARIO = ROOT / "examples" / "scenarios" / "table4.yaml"

# runs in a child process against whichever auvplan is first on the path; the old API had Settings(method=…)
# and its loaders in steps.assimilate
WINDOW = """
import json, sys, time
import numpy as np
import auvplan
try:
    from auvplan.da import window as cycle
except ImportError:  # before da/cycle.py was renamed da/window.py
    from auvplan.da import cycle
try:
    from auvplan import loaders
except ImportError:  # before the loaders left the assimilate step
    from auvplan.steps import assimilate as loaders
data, method, out, jitter = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
start, cpu = time.perf_counter(), time.process_time()
prior = loaders.load_prior(data + "/ensemble.nc", 64, np.random.default_rng(0))
read, read_cpu = time.perf_counter() - start, time.process_time() - cpu
try:
    from auvplan.da.observe import ObsModel
    noise = ObsModel(0.1)
except ImportError:  # before the observation model was one object
    noise = 0.1
obs, _ = loaders.load_observations(data + "/paths.nc", None, noise, np.random.default_rng(0))
try:
    from auvplan.da.methods import make_filter
    settings = cycle.Settings(make_filter(method, jitter=jitter))
except ImportError:
    settings = cycle.Settings(method=method, jitter=jitter)
start, cpu = time.perf_counter(), time.process_time()
result = cycle.run_window(prior, obs, settings, np.random.default_rng(0))
window, window_cpu = time.perf_counter() - start, time.process_time() - cpu
np.savez(out, mean=result.mean, spread=result.spread, ess=result.ess)
print(json.dumps({"read": read, "read_cpu": read_cpu, "window": window, "window_cpu": window_cpu, "package": auvplan.__file__}))
"""


def reference_tree(folder: Path) -> Path:
    """The ``auvplan`` package of :data:`REFERENCE`, extracted under ``folder``."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", REFERENCE, "auvplan"], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    return folder


def child(tree: Path, *args: str) -> subprocess.CompletedProcess:
    """``python args`` in ``tree`` with ``tree`` first on the path (``python -c`` puts the working folder first)."""
    env = os.environ | {"PYTHONPATH": str(tree)}
    return subprocess.run([sys.executable, *args], check=True, capture_output=True, text=True, env=env, cwd=tree)


def paper_case(folder: Path) -> Path:
    """The paper-size synthetic ocean, field and random paths of 5 AUVs in ``folder``."""
    cli = ("-c", "from auvplan.cli import main; main()")
    child(ROOT, *cli, "synth", str(folder), "--resolution", "0.1", "--members", "64", "--seed", "0")
    child(ROOT, *cli, "prep", str(folder / "forecast.nc"), "--currents", str(folder / "currents.nc"), "-o", str(folder / "field.nc"))
    child(ROOT, *cli, "plan", "--field", str(folder / "field.nc"), "--scenario", str(SCENARIO), "--planner", "random",
          "--truth", str(folder / "truth.nc"), "-o", str(folder / "paths.nc"))
    return folder


def differ(a: np.ndarray, b: np.ndarray) -> str:
    """Largest absolute difference (NaN where both are NaN counts as equal)."""
    if np.array_equal(a, b, equal_nan=True):
        return "identical"
    return f"max |Δ| {np.nanmax(np.abs(a - b)):.2e}"


def ratio(old: dict, new: dict, key: str) -> str:
    """``old → new s (ratio×)`` of wall seconds ``key`` and of CPU seconds ``key_cpu``."""
    cpu = key + "_cpu"
    return (f"wall {old[key]:6.2f} → {new[key]:5.2f} s ({old[key] / new[key]:4.1f}×), "
            f"CPU {old[cpu]:6.2f} → {new[cpu]:5.2f} s ({old[cpu] / new[cpu]:4.1f}×)")


def run_pair(data: Path, trees: dict, folder: Path, method: str, jitter: float) -> tuple[dict, dict]:
    """The window of ``method`` run by the old and the new tree on the same files: their timings and results."""
    runs = {}
    for name, tree in trees.items():
        out = folder / f"{name}-{method}.npz"
        runs[name] = json.loads(child(tree, "-c", WINDOW, str(data), method, str(out), str(jitter)).stdout.strip().splitlines()[-1])
        runs[name]["result"] = dict(np.load(out))
    assert runs["old"]["package"] != runs["new"]["package"], "both runs imported the same auvplan"
    return runs["old"], runs["new"]


def agreement(old: dict, new: dict) -> str:
    """How far the old and new means, spreads and ESS differ."""
    return ", ".join(f"{key} {differ(old['result'][key], new['result'][key])}" for key in ("mean", "spread", "ess"))


def bench_filters(data: Path, trees: dict, folder: Path, methods: list[str]) -> None:
    """Each filter's window, old and new, at the default jitter of 0.1 prior spreads. The pf's noise is drawn
    differently now (with the prior's covariance, from N × N random numbers): its analyses are compared at
    jitter 0, where the two must be equal, and by their score against the truth at 0.1."""
    print(f"filters (run_window, propagation included) on {data}: old = commit {REFERENCE}, new = this tree")
    with xr.open_dataset(data / "truth.nc") as truth:
        true = truth.temp.transpose("time", "depth", "lat", "lon").values
    for method in methods:
        old, new = run_pair(data, trees, folder, method, 0.1)
        print(f"  {method:5s} window: {ratio(old, new, 'window')} · {agreement(old, new)}")
        print(f"        read of the ensemble: {ratio(old, new, 'read')}")
        if method == "pf":
            scores = " / ".join(f"{score(run['result']['mean'], true):.5f}" for run in (old, new))
            print(f"        score against the truth, old / new noise: {scores} °C")
            print(f"        at jitter 0: {agreement(*run_pair(data, trees, folder, method, 0.0))}")


def bench_command(data: Path, trees: dict, folder: Path) -> None:
    print("whole command: auvplan assimilate --method lpf --members 64 (with --truth), wall and CPU time of the process")
    runs = {}
    for name, tree in trees.items():
        args = ["assimilate", "--prior", str(data / "ensemble.nc"), "--obs", str(data / "paths.nc"), "--truth", str(data / "truth.nc"),
                "--method", "lpf", "--members", "64", "-o", str(folder / f"{name}.nc"), "--overwrite"]
        before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        child(tree, "-c", "from auvplan.cli import main; main()", *args)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        runs[name] = {"command": time.perf_counter() - start, "command_cpu": after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime}
    with xr.open_dataset(folder / "old.nc") as old, xr.open_dataset(folder / "new.nc") as new:
        agreement = ", ".join(f"{key} {differ(old[key].values, new[key].values)}" for key in ("temp_mean", "temp_spread", "temp_prior_mean"))
        scores = f"score {old.attrs['score_analysis_degC']:.5f} / {new.attrs['score_analysis_degC']:.5f} °C"
    print(f"  {ratio(runs['old'], runs['new'], 'command')} · {agreement} · {scores}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, help="folder with ensemble.nc, truth.nc and paths.nc (default: made here)")
    parser.add_argument("--skip-lorenz", action="store_true")
    parser.add_argument("--methods", nargs="+", choices=list(FILTERS), default=list(FILTERS), help="filters to time")
    parser.add_argument("--skip-command", action="store_true", help="do not time the whole command")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        data = args.data or paper_case(folder / "ocean")
        trees = {"old": reference_tree(folder / "reference"), "new": ROOT}
        with xr.open_dataset(data / "ensemble.nc") as ensemble, xr.open_dataset(data / "paths.nc") as stored:
            paths = paths_upgraded(stored)
            print(f"prior: {dict(ensemble.temp.sizes)}; {int(paths['valid'].sum())} samples from {paths.sizes['trajectory']} AUVs")
        bench_filters(data, trees, folder, args.methods)
        if not args.skip_command:
            bench_command(data, trees, folder)
    if not args.skip_lorenz:
        print("Lorenz-96 (40 variables, F = 8, all observed, R = I), time-mean analysis RMSE:")
        for method in ("letkf", "lpf", "pf"):
            row = "  ".join(f"N={n}: {twin(method, n, cycles=1000, spinup=200):.3f}" for n in (10, 20, 40))
            print(f"  {method:5s} {row}")


if __name__ == "__main__":
    main()
