"""Choose the filters' inflation defaults in the fraternal world on tuning oceans, then check them on fresh ones.

Per ocean (``auvplan synth --nature fraternal --seed S``, prepped with ``--ensemble``): random
paths (2 seeds), the gradient greedy and info-greedy on table4-info.yaml, sampled from the
fraternal truth by the default sensor; each filter setting assimilates all four path sets. Prints,
per setting, the analysis RMSE's gain over the prior (%, the mean and the worst path set of any
ocean) and the analysis RMSE / spread (calibration, the random-0 set's analysis); writes every
figure to ``--out``.

    OMP_NUM_THREADS=1 python -m experiments.filter_tuning --seeds 1000-1001 --work results-tuning --out docs/data/filter_tuning.json
    OMP_NUM_THREADS=1 python -m experiments.filter_tuning --defaults --seeds 2000-2007 --work results-check --out docs/data/filter_check.json

The settings are tried on the tuning block 1000–1099 only; ``--defaults`` (each filter as it is
by default, nothing to choose) is the only way to run the fresh block 2000–2099 (docs/evaluation.md).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.contracts import scored_paths
from auvplan.da.methods import make_filter
from auvplan.da.window import Settings
from auvplan.steps import assimilate, plan
from experiments.common import INFO_SCENARIO, ocean, seed_list

TUNING, FRESH = range(1000, 1100), range(2000, 2100)
DEFAULTS = {"lpf (default)": {}, "letkf (default)": {}}
PATH_SETS = {"random-0": ("random", 0), "random-1": ("random", 1), "greedy": ("greedy", 0), "info-greedy": ("info-greedy", 0)}
SETTINGS = {
    "lpf": {}, "lpf rtps 0.5": {"rtps": 0.5}, "lpf rtps 0.9": {"rtps": 0.9}, "lpf adaptive": {"adaptive_inflation": True},
    "lpf adaptive rtps 0.5": {"adaptive_inflation": True, "rtps": 0.5}, "lpf adaptive rtps 0.9": {"adaptive_inflation": True, "rtps": 0.9},
    "letkf": {}, "letkf rtps 0.5": {"rtps": 0.5}, "letkf adaptive": {"adaptive_inflation": True},
    "letkf adaptive rtps 0.5": {"adaptive_inflation": True, "rtps": 0.5},
}


def planned_ocean(work: Path, seed: int) -> Path:
    """The fraternal ocean of ``seed`` (:func:`experiments.common.ocean`) with the four path sets, made once."""
    folder = ocean(work, seed, "fraternal")
    for name, (planner, planner_seed) in PATH_SETS.items():
        if not (folder / f"{name}.nc").exists():
            plan.run(folder / "field.nc", INFO_SCENARIO, folder / f"{name}.nc", planner=planner, truth=folder / "truth.nc", seed=planner_seed)
    return folder


def scores(folder: Path, label: str, options: dict) -> dict:
    """Per path set: prior and analysis RMSE (°C) and the analysis RMSE / spread of ``label``'s filter (an analysis
    already in ``folder`` is read back: delete it after a change of the filters)."""
    method = label.split()[0]  # "lpf adaptive rtps 0.5" → lpf
    sets = [folder / f"{name}.nc" for name in PATH_SETS]
    out = folder / f"analysis-{label.replace(' ', '_')}.nc"
    if not out.exists():
        assimilate.run(folder / "ensemble.nc", sets[0], out, truth_path=folder / "truth.nc",
                       settings=Settings(make_filter(method, **options)), compare=sets[1:])
    with xr.open_dataset(out) as analysis:
        records, ratio = scored_paths(json.loads(analysis.attrs["compare"]), out), float(analysis.attrs["rmse_over_spread_analysis"])
    return {name: {"prior": r.score_prior, "analysis": r.score} for name, r in zip(PATH_SETS, records)} | {"ratio_first": ratio}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", required=True)
    parser.add_argument("--work", type=Path, default=Path("results-tuning"))
    parser.add_argument("--out", type=Path)
    parser.add_argument("--defaults", action="store_true", help="each filter's defaults only, on fresh oceans 2000-2099")
    args = parser.parse_args(argv)
    seeds = seed_list(args.seeds)
    allowed, settings = (FRESH, DEFAULTS) if args.defaults else (TUNING, SETTINGS)
    if any(s not in allowed for s in seeds):
        parser.error(f"seeds must lie in {allowed.start}-{allowed.stop - 1} (docs/evaluation.md)")
    results = {}
    for seed in seeds:
        folder = planned_ocean(args.work, seed)
        results[seed] = {label: scores(folder, label, options) for label, options in settings.items()}
        print(f"ocean {seed} done", flush=True)
        if args.out:
            args.out.write_text(json.dumps(results, indent=1))
    print(f"{len(results)} oceans (fraternal), {len(PATH_SETS)} path sets each\n"
          "| setting | gain over prior, mean (%) | worst set's gain (%) | RMSE/spread (random-0): mean, min, max |\n|---|---|---|---|")
    for label in settings:
        gains = np.array([[100 * (1 - r[label][n]["analysis"] / r[label][n]["prior"]) for n in PATH_SETS] for r in results.values()])
        ratio = np.array([r[label]["ratio_first"] for r in results.values()])
        print(f"| {label} | {gains.mean():+.2f} | {gains.min():+.2f} | {ratio.mean():.2f}, {ratio.min():.2f}, {ratio.max():.2f} |")


if __name__ == "__main__":
    main()
