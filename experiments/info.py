"""Analysis RMSE of planners that target the gradient, the value of
information (``r_info``) and the truth, on several synthetic oceans.

For each seed: ``auvplan synth DIR/oceanS --seed S``; ``auvplan prep … --ensemble`` → field.nc;
Table 4's fleet planned by random (3 seeds), lawnmower, greedy (gradient), info-greedy and
the oracle (experiment only, :mod:`experiments.oracle`: truth-aware sequential greedy on the serial update with the true
innovations; until issue #22's rework of ``r_info`` it was info-greedy on the prior mean's squared error), plus learned checkpoints given as
``--checkpoint LABEL=PATTERN`` (``{seed}`` in the pattern is the ocean's seed); every path set
assimilated with the lpf (32 members) and scored. Prints mean ± 95 % CI over the oceans, the
improvement over random and each planner's share of the oracle's improvement.

    PYTHONPATH=. .venv/bin/python -m experiments.info --work bench-info --seeds 0 1 2 \\
        --checkpoint "GE-D3QN info=runs/info-{seed}/checkpoint.pt"

Targets: info-greedy ≥ 12 % better than random and better than greedy; GE-D3QN trained with
``sampling: info`` better than info-greedy.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import planners
from auvplan.stats import mean_ci
from auvplan.steps import assimilate, plan
from experiments.common import MEMBERS, SCENARIO, ocean
from experiments.oracle import oracle_factory

RANDOM_SEEDS = (0, 1, 2)
BASELINES = ("lawnmower", "greedy", "info-greedy")


def path_sets(folder: Path, seed: int, checkpoints: dict[str, str], done: set[str]) -> dict[str, list[Path]]:
    """Plan every strategy on one ocean not in ``done``: ``{label: [paths.nc, …]}``."""
    out_dir = folder / "paths"
    out_dir.mkdir(exist_ok=True)
    field, truth = folder / "field.nc", folder / "truth.nc"
    jobs = [(f"random-{s}", "random", None, s) for s in RANDOM_SEEDS] + [(name, name, None, 0) for name in (*BASELINES, "oracle")]
    jobs += [(label, None, Path(pattern.format(seed=seed)), 0) for label, pattern in checkpoints.items()]
    if "oracle" not in done:  # experiment only, registered for this process (it loads the ensemble and the truth)
        with xr.open_dataset(field) as ds:
            planners.BASELINES["oracle"] = oracle_factory(folder, ds.load(), MEMBERS)
    sets: dict[str, list[Path]] = {}
    for label, planner, checkpoint, s in jobs:
        if label.split("-")[0] in done or label in done:
            continue
        if checkpoint is not None and not checkpoint.exists():
            print(f"  {label}: {checkpoint} missing, skipped")
            continue
        target = out_dir / f"{label.replace(' ', '_')}.nc"
        plan.run(field, SCENARIO, target, checkpoint=checkpoint, planner=planner, truth=truth, seed=s, overwrite=True)
        sets.setdefault(label.split("-")[0] if label.startswith("random-") else label, []).append(target)
    return sets


def scores(folder: Path, sets: dict[str, list[Path]]) -> dict[str, float]:
    """Analysis RMSE (lpf, 32 members) of each label: the mean over its path sets."""
    paths = [p for group in sets.values() for p in group]
    if not paths:
        return {}
    scored = assimilate.run(folder / "ensemble.nc", paths[0], folder / "analysis.nc", truth_path=folder / "truth.nc", members=MEMBERS,
                            compare=paths[1:], overwrite=True)
    by_path = {item.paths: item.record.score for item in scored}
    return {label: float(np.mean([by_path[p] for p in group])) for label, group in sets.items()}


def table(results: dict[str, dict[str, float]]) -> str:
    """Markdown: RMSE mean ± 95 % CI over the oceans, gain over random, share of the oracle's gain.

    The share ``(random − planner) / (random − oracle)`` is given per ocean, and averaged over the
    oceans where the oracle beats random (elsewhere it is undefined: "n/a").
    """
    labels = list(dict.fromkeys(label for r in results.values() for label in r))
    header = ("| planner | RMSE °C, mean ± 95 % CI | per ocean | vs random, per ocean | vs random, mean ± 95 % CI "
              "| share of the oracle's gain, per ocean (mean) |")
    lines = [header, "|---|---|---|---|---|---|"]
    for label in labels:
        rows = [r for r in results.values() if label in r]
        gains = [100 * (1 - r[label] / r["random"]) for r in rows]
        shares = [(r["random"] - r[label]) / (r["random"] - r["oracle"]) if r["oracle"] < r["random"] else None for r in rows]
        defined = [x for x in shares if x is not None]
        mean, half = mean_ci([r[label] for r in rows])
        gain, gain_half = mean_ci(gains)
        per_share = ", ".join("n/a" if x is None else f"{100 * x:.0f} %" for x in shares)
        per_ocean, per_gain = ", ".join(f"{r[label]:.4f}" for r in rows), ", ".join(f"{g:+.1f} %" for g in gains)
        lines.append(f"| {label} | {mean:.4f} ± {half:.4f} | {per_ocean} | {per_gain} | {gain:+.1f} ± {gain_half:.1f} % "
                     f"| {per_share} ({100 * np.mean(defined):.0f} %) |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("bench-info"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--checkpoint", action="append", default=[], help="LABEL=PATTERN, {seed} replaced by the ocean's seed")
    args = parser.parse_args()
    checkpoints = dict(item.split("=", 1) for item in args.checkpoint)
    for seed in args.seeds:  # each ocean's scores are kept in WORK/results-S.json; a rerun adds what is missing
        folder, stored = ocean(args.work, seed), args.work / f"results-{seed}.json"
        known = json.loads(stored.read_text()) if stored.exists() else {}
        known |= scores(folder, path_sets(folder, seed, checkpoints, set(known)))
        stored.write_text(json.dumps(known, indent=1))
        print(f"ocean {seed}: " + ", ".join(f"{k} {v:.4f}" for k, v in known.items()), flush=True)
    results = {path.stem: json.loads(path.read_text()) for path in sorted(args.work.glob("results-*.json"))}
    print(table(results))


if __name__ == "__main__":
    main()
