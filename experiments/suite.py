"""The evaluation suite: every planner's analysis-RMSE gain over random paths on
synthetic oceans that nothing in the repository tunes or trains on.

Oceans: ``auvplan synth DIR/oceanS --seed S`` for S = 100, 101, … (``--oceans``; no other experiment, benchmark,
test or example uses a seed from 100 up), prepped with ``--ensemble``. Fleet: Table 4's
(examples/scenarios/table4.yaml, currents). Per ocean: random paths with ``--random-seeds``
seeds (their mean RMSE is the reference), then each planner of ``--planners`` (random, lawnmower,
greedy, info-greedy, info-rollout, and the experiment-only planners of :mod:`experiments.oracle`:
serial-greedy, the prior-only sequential greedy on the exact serial update of the full ensemble, and
the oracle, its truth-aware version; ``--planners … info-greedy-reward info-rollout-reward oracle-rollout`` adds info-greedy
and info-rollout on the environment's ``r_info`` (``score="reward"``; both default to ``"serial"``) and the oracle's rollout,
not run by default; the suite data stored before 2026-12-22 list info-rollout on ``r_info`` as ``info-rollout`` and on the
serial score as ``info-rollout-serial``), learned checkpoints given as ``--checkpoint LABEL=PATTERN`` (``{seed}``
is the ocean's seed), info-rollout with a checkpoint's policy as its base (``--rollout LABEL=PATTERN``) and, with
``--train-minutes M``, GE-D3QN trained on the ocean for M minutes (``examples/train/cpu.yaml``) on the information
reward (table4-info.yaml) and on the gradient (table4.yaml), and the rollout of the first (``GE-D3QN (info) + rollout``).
Every path set is sampled from the truth (noise 0.1 °C) and assimilated with the
lpf, 32 members; the score is the paper's analysis RMSE.

Per planner: the gain over random per ocean, ``100 (1 − RMSE / RMSE_random)`` %, its mean over the oceans
with a 95 % CI (t; the gains are paired by ocean through their random reference), the mean of the
per-ocean differences from info-greedy with its 95 % CI, the share of the oracle's mean gain
(mean gain / the oracle's mean gain), the oceans where the oracle is better, and the plan time.
Prints the table (markdown) and writes ``WORK/suite.csv`` (one row per ocean and planner) and
``WORK/suite.png``. Each ocean's scores are kept in ``WORK/oceanS/scores.json``; a rerun adds what
is missing. ``--oceans 3`` is the reduced form (a few minutes per ocean on 2 cores). ``--seeds S …`` scores other synth
seeds instead, e.g. ``--seeds 0``: the demo's own ocean against its own truth (not a suite ocean: the defaults were chosen on it).

    PYTHONPATH=. .venv/bin/python -m experiments.suite --work results-suite              # or: make suite
    PYTHONPATH=. .venv/bin/python -m experiments.suite --work results-suite --oceans 3   # make suite SUITE_OCEANS=3
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.stats import mean_ci
from auvplan.steps import assimilate
from experiments.common import (
    INFO_SCENARIO,
    MEMBERS,
    ROOT,
    SCENARIO,
    VARIANTS,
    VERDICTS,
    add_test_set_option,
    check_test_set,
    figure,
    ocean,
    planned,
)
from experiments.oracle import registered

INFO_LEARNER = "GE-D3QN (info)"
TRAINING = {INFO_LEARNER: INFO_SCENARIO, "GE-D3QN (gradient)": SCENARIO}
FIRST_SEED = 100
PLANNER_TEST_OCEANS = range(301, 317)  # the test set's planner oceans (docs/evaluation.md; 300 retired)
PLANNERS = ("random", "lawnmower", "greedy", "info-greedy", "info-rollout", "serial-greedy", "oracle")


def trained(folder: Path, label: str, minutes: float) -> Path:
    """A GE-D3QN run of ``minutes`` on the ocean (cpu.yaml, seed 0, one thread) for the reward of ``label`` (made once)."""
    run = folder / "runs" / label.split("(")[1].rstrip(")")
    if not (run / "benchmark-done").exists():
        subprocess.run(["rm", "-rf", str(run)], check=True)
        subprocess.run([sys.executable, "-m", "auvplan", "-q", "train", "--field", str(folder / "field.nc"), "--scenario",
                        str(TRAINING[label]), "--config", str(ROOT / "examples" / "train" / "cpu.yaml"), "--seed", "0", "--device", "cpu",
                        "--max-minutes", str(minutes), "-o", str(run)], check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
        (run / "benchmark-done").write_text(TRAINING[label].name)
    return run


def path_sets(folder: Path, seed: int, args) -> dict[str, list[tuple[Path, float]]]:
    """Every path set of one ocean: ``{label: [(paths.nc, plan seconds), …]}`` (random: one per seed)."""
    field = xr.open_dataset(folder / "field.nc").load()
    with registered(folder, field, [VARIANTS.get(label, (label,))[0] for label in args.planners], MEMBERS):  # experiment only
        sets = {"random": [planned(folder, f"random-{s}", "random", seed=s) for s in range(args.random_seeds)]}
        rollout = {k: v for k, v in {"horizon": args.horizon, "candidates": args.candidates}.items() if v is not None}
        for label in args.planners:
            name, extra = VARIANTS.get(label, (label, {}))
            if name != "random":
                options = (rollout if name == "info-rollout" else {}) | extra
                sets[label] = [planned(folder, label, name, options=options or None)]
    learned = {label: Path(pattern.format(seed=seed)) for label, pattern in args.checkpoint}
    improved = {label: Path(pattern.format(seed=seed)) for label, pattern in args.rollout}
    if args.train_minutes:
        learned |= {label: trained(folder, label, args.train_minutes) for label in TRAINING}
        improved[f"{INFO_LEARNER} + rollout"] = learned[INFO_LEARNER]
    sets |= {label: [planned(folder, label, checkpoint=path)] for label, path in learned.items()}
    sets |= {label: [planned(folder, label, "info-rollout", checkpoint=path, options=rollout or None)] for label, path in improved.items()}
    return sets


def scores(folder: Path, sets: dict[str, list[tuple[Path, float]]]) -> dict[str, dict[str, float]]:
    """``{label: {"rmse": mean analysis RMSE °C, "seconds": mean plan time}}``, lpf with 32 members, kept in scores.json."""
    stored = folder / "scores.json"
    known = json.loads(stored.read_text()) if stored.exists() else {}
    paths = sorted({p for group in sets.values() for p, _ in group} - {Path(p) for p in known.get("_paths", {})})
    if paths:
        scored = assimilate.run(folder / "ensemble.nc", paths[0], folder / "analysis.nc", truth_path=folder / "truth.nc", members=MEMBERS,
                                compare=paths[1:], overwrite=True)
        known["_paths"] = known.get("_paths", {}) | {str(item.paths): item.record.score for item in scored}
        stored.write_text(json.dumps(known, indent=1))
    rmse = known["_paths"]
    return {label: {"rmse": float(np.mean([rmse[str(p)] for p, _ in group])), "seconds": float(np.mean([s for _, s in group]))}
            for label, group in sets.items()}


def gains(results: dict[int, dict[str, dict[str, float]]], label: str) -> np.ndarray:
    """``(oceans,)`` gain of ``label`` over random per ocean, % (NaN where it was not planned)."""
    return np.array([100 * (1 - r[label]["rmse"] / r["random"]["rmse"]) if label in r else np.nan for r in results.values()])


def table(results: dict[int, dict[str, dict[str, float]]]) -> str:
    """The markdown table of the module docstring."""
    labels = list(dict.fromkeys(label for r in results.values() for label in r))
    oracle = gains(results, "oracle") if "oracle" in labels else None
    base = gains(results, "info-greedy") if "info-greedy" in labels else None
    seeds = ", ".join(str(s) for s in results)
    lines = [f"| planner | gain over random, per ocean (seeds {seeds}) | mean ± 95 % CI | vs info-greedy, mean ± 95 % CI "
             "| share of the oracle's mean gain | oceans where the oracle is better | plan time s, mean (max) |", "|---|---|---|---|---|---|---|"]
    for label in labels:
        g = gains(results, label)
        mean, half = mean_ci(g[np.isfinite(g)])
        diff = mean_ci((g - base)[np.isfinite(g - base)]) if base is not None and label != "info-greedy" else (np.nan, np.nan)
        share = f"{100 * mean / np.nanmean(oracle):.0f} %" if oracle is not None and np.nanmean(oracle) > 0 else "n/a"
        beaten = f"{int(np.sum(oracle > g))} of {int(np.isfinite(g).sum())}" if oracle is not None and label != "oracle" else "—"
        seconds = [r[label]["seconds"] for r in results.values() if label in r]
        lines.append(f"| {label} | {', '.join(f'{x:+.1f}' for x in g)} | {_pm(mean, half)} | {'—' if np.isnan(diff[0]) else _pm(*diff)} "
                     f"| {share} | {beaten} | "
                     f"{np.mean(seconds):.1f} ({np.max(seconds):.1f}) |")
    return "\n".join(lines)


def _pm(mean: float, half: float) -> str:
    """``+m ± h %``; ``+m %`` where the CI is undefined (one ocean)."""
    return f"{mean:+.1f} %" if np.isnan(half) else f"{mean:+.1f} ± {half:.1f} %"


def write_csv(results: dict[int, dict[str, dict[str, float]]], path: Path) -> None:
    """One row per ocean and planner: seed, planner, rmse, random_rmse, gain_percent, plan_seconds."""
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["ocean_seed", "planner", "rmse_degC", "random_rmse_degC", "gain_percent", "plan_seconds"])
        for seed, r in results.items():
            for label, row in r.items():
                gain = 100 * (1 - row["rmse"] / r["random"]["rmse"])
                writer.writerow([seed, label, f"{row['rmse']:.5f}", f"{r['random']['rmse']:.5f}", f"{gain:.3f}", f"{row['seconds']:.3f}"])


def arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("results-suite"))
    parser.add_argument("--oceans", type=int, default=8, help="oceans of seeds 100, 101, … (reduced form: 3)")
    parser.add_argument("--seeds", type=int, nargs="+", help="these synth seeds instead of --oceans (e.g. 0: the demo's ocean, its own truth)")
    parser.add_argument("--random-seeds", type=int, default=3)
    parser.add_argument("--nature", choices=("identical", "fraternal"), default="identical",
                        help="the truth: one more run of the forecast system, or a nature run it lacks (synth --nature)")
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS + tuple(VARIANTS),
                        help="also: info-greedy-reward and info-rollout-reward (score='reward'; info-greedy-serial and "
                             "info-rollout-serial are their defaults), oracle-rollout (the oracle's rollout)")
    parser.add_argument("--horizon", type=int, default=None, help="info-rollout's horizon (default: the planner's)")
    parser.add_argument("--candidates", type=int, default=None, help="info-rollout's candidates (default: the planner's)")
    parser.add_argument("--checkpoint", action="append", default=[], type=lambda s: tuple(s.split("=", 1)),
                        help="LABEL=PATTERN of a learned planner, {seed} replaced by the ocean's seed")
    parser.add_argument("--rollout", action="append", default=[], type=lambda s: tuple(s.split("=", 1)),
                        help="LABEL=PATTERN: info-rollout with the checkpoint's policy as its base (plan --planner info-rollout --checkpoint)")
    parser.add_argument("--train-minutes", type=float, default=0.0, help="train GE-D3QN per ocean and reward for M minutes (off: 0)")
    add_test_set_option(parser)
    args = parser.parse_args(argv)
    if args.oceans < 1 or args.random_seeds < 1 or "random" not in args.planners or any(s < 0 for s in args.seeds or []):
        parser.error("need at least one ocean, one random seed, and random among the planners (seeds ≥ 0)")
    if args.test_set and not args.seeds:
        args.seeds = list(PLANNER_TEST_OCEANS)
    check_test_set(parser, args, args.seeds or range(FIRST_SEED, FIRST_SEED + args.oceans),
                   {"--horizon": args.horizon is not None, "--candidates": args.candidates is not None,
                    "--planners with a variant": any(p in VARIANTS for p in args.planners), "--random-seeds": args.random_seeds != 3})
    return args


def main(argv=None) -> None:
    args = arguments(argv)
    results = {}
    for seed in args.seeds or range(FIRST_SEED, FIRST_SEED + args.oceans):
        tic = time.perf_counter()
        folder = ocean(args.work, seed, args.nature)
        results[seed] = scores(folder, path_sets(folder, seed, args))
        print(f"ocean {seed} ({time.perf_counter() - tic:.0f} s): " + ", ".join(f"{k} {v['rmse']:.4f}" for k, v in results[seed].items()),
              flush=True)
    print(table(results))
    if args.test_set:  # a verdict: its table goes to docs/verdicts/ and nowhere else
        VERDICTS.mkdir(parents=True, exist_ok=True)
        (VERDICTS / f"suite-{args.nature}.md").write_text(f"`python -m experiments.suite --test-set --nature {args.nature}`\n\n{table(results)}\n")
    write_csv(results, args.work / "suite.csv")
    labels = [label for label in dict.fromkeys(label for r in results.values() for label in r) if label != "random"]
    figure({label: gains(results, label) for label in labels}, args.work / "suite.png",
           f"Table 4 fleet, lpf {MEMBERS} members, {len(results)} oceans (seeds {min(results)}–{max(results)})")
    print(f"wrote {args.work / 'suite.csv'}, {args.work / 'suite.png'}")


if __name__ == "__main__":
    main()
