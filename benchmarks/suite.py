"""The evaluation suite of issue #22: every planner's analysis-RMSE gain over random paths on
synthetic oceans that nothing in the repository tunes or trains on.

Oceans: ``auvplan synth DIR/oceanS --seed S`` for S = 100, 101, … (``--oceans``; no other benchmark,
test or example uses a seed from 100 up), prepped with ``--ensemble``. Fleet: Table 4's
(examples/scenarios/table4.yaml, currents). Per ocean: random paths with ``--random-seeds``
seeds (their mean RMSE is the reference), then each planner of ``--planners`` (random, lawnmower,
greedy, info-greedy, info-rollout, and the benchmark-only planners of :mod:`benchmarks.oracle`:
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

    PYTHONPATH=. .venv/bin/python -m benchmarks.suite --work results-suite              # or: make suite
    PYTHONPATH=. .venv/bin/python -m benchmarks.suite --work results-suite --oceans 3   # make suite SUITE_OCEANS=3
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
from auvplan.steps import assimilate, plan
from benchmarks.info import ocean  # the synthetic ocean of a seed with its field.nc, made once
from benchmarks.oracle import registered

ROOT = Path(__file__).parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "table4.yaml"
INFO_LEARNER = "GE-D3QN (info)"
TRAINING = {INFO_LEARNER: ROOT / "examples" / "scenarios" / "table4-info.yaml", "GE-D3QN (gradient)": SCENARIO}
FIRST_SEED = 100
PLANNERS = ("random", "lawnmower", "greedy", "info-greedy", "info-rollout", "serial-greedy", "oracle")
VARIANTS = {"info-greedy-serial": ("info-greedy", {"score": "serial"}), "info-greedy-reward": ("info-greedy", {"score": "reward"}),
            "info-rollout-serial": ("info-rollout", {"score": "serial"}), "info-rollout-reward": ("info-rollout", {"score": "reward"}),
            "oracle-rollout": ("oracle-rollout", {})}  # not run by default
MEMBERS = 32


def file_name(label: str) -> str:
    """The paths file of a planner's label: ``GE-D3QN (info)`` → ``GE-D3QN_info.nc``."""
    return f"{label.replace(' ', '_').replace('(', '').replace(')', '')}.nc"


def planned(folder: Path, label: str, planner: str | None = None, checkpoint: Path | None = None, seed: int = 0,
            options: dict | None = None) -> tuple[Path, float]:
    """``folder/paths/<label>.nc`` planned on Table 4's fleet (made once) and the planner's time in seconds."""
    out = folder / "paths" / file_name(label)
    if not out.exists():
        out.parent.mkdir(exist_ok=True)
        plan.run(folder / "field.nc", SCENARIO, out, planner=planner, checkpoint=checkpoint, truth=folder / "truth.nc", seed=seed,
                 overwrite=True, planner_options=options)
    metrics = json.loads(out.with_suffix(".metrics.json").read_text())["metrics"]
    return out, float(metrics["fleet"]["computation_time_s"])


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
    with registered(folder, field, [VARIANTS.get(label, (label,))[0] for label in args.planners], MEMBERS):  # benchmark only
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
        known["_paths"] = known.get("_paths", {}) | {str(item.paths): item.score_analysis for item in scored}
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


def figure(by_label: dict[str, np.ndarray], path: Path, title: str) -> None:
    """Each planner's per-ocean gains ``by_label`` (dots, one colour per ocean) and their mean with its 95 % CI."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(1.3 * len(by_label) + 2, 4))
    for x, g in enumerate(by_label.values()):
        ax.scatter(x + np.linspace(-0.2, 0.2, g.size), g, c=plt.cm.tab10(np.arange(g.size) % 10), s=18, zorder=3)
        mean, half = mean_ci(g[np.isfinite(g)])
        ax.errorbar(x, mean, yerr=0 if np.isnan(half) else half, fmt="_", color="k", markersize=22, capsize=6, zorder=4)
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xticks(range(len(by_label)), list(by_label), rotation=20, ha="right")
    ax.set_ylabel("analysis RMSE gain over random, %")
    ax.set_title(title + "\ndots: oceans; bars: mean ± 95 % CI", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("results-suite"))
    parser.add_argument("--oceans", type=int, default=8, help="oceans of seeds 100, 101, … (reduced form: 3)")
    parser.add_argument("--seeds", type=int, nargs="+", help="these synth seeds instead of --oceans (e.g. 0: the demo's ocean, its own truth)")
    parser.add_argument("--random-seeds", type=int, default=3)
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
    args = parser.parse_args(argv)
    if args.oceans < 1 or args.random_seeds < 1 or "random" not in args.planners or any(s < 0 for s in args.seeds or []):
        parser.error("need at least one ocean, one random seed, and random among the planners (seeds ≥ 0)")
    return args


def main(argv=None) -> None:
    args = arguments(argv)
    results = {}
    for seed in args.seeds or range(FIRST_SEED, FIRST_SEED + args.oceans):
        tic = time.perf_counter()
        folder = ocean(args.work, seed)
        results[seed] = scores(folder, path_sets(folder, seed, args))
        print(f"ocean {seed} ({time.perf_counter() - tic:.0f} s): " + ", ".join(f"{k} {v['rmse']:.4f}" for k, v in results[seed].items()),
              flush=True)
    print(table(results))
    write_csv(results, args.work / "suite.csv")
    labels = [label for label in dict.fromkeys(label for r in results.values() for label in r) if label != "random"]
    figure({label: gains(results, label) for label in labels}, args.work / "suite.png",
           f"Table 4 fleet, lpf {MEMBERS} members, {len(results)} oceans (seeds {min(results)}–{max(results)})")
    print(f"wrote {args.work / 'suite.csv'}, {args.work / 'suite.png'}")


if __name__ == "__main__":
    main()
