"""Does the learned planner beat greedy on reward and random paths on the analysis?

On the synthetic oceans of ``--oceans`` (``auvplan synth DIR --seed S``, then ``auvplan prep``),
Table 4's fleet with currents: trains GE-D3QN with ``--config`` (examples/train/cpu.yaml) for
each of ``--seeds`` under a budget of ``--minutes`` of training per run, plans with each run's
best policy, plans greedy, lawnmower and random paths (random: one set per seed), assimilates
every path set (lpf, 32 members) and prints per ocean the fleet reward and the analysis RMSE of
each planner, mean ± 95 % CI over seeds, and the learned planner's RMSE gain over random
(paired by seed), then over all oceans (the mean of the oceans' gains and the CI of all the
paired differences). ``--train-scenario`` trains on another scenario of the same fleet, e.g.
``examples/scenarios/table4-info.yaml`` (the value-of-information reward of issue #13; the
fields are prepped with ``--ensemble`` for it); every path set is still planned on Table 4's
scenario, so fleet rewards stay Eq. 10's and comparable with greedy's. Draws ``WORK/learning_curves.png``: fleet reward against episodes and against
training time (training episodes smoothed, ε = 0 evaluations as dots), greedy's reward as a line.

Runs train ``--jobs`` at a time, one torch thread each. Finished steps are kept, so an
interrupted experiment continues where it stopped.

    .venv/bin/python -m experiments.learning [--work learning] [--minutes 18] [--seeds 0 1 2] [--oceans 0 1] [--jobs 2]
        [--train-scenario examples/scenarios/table4-info.yaml]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from auvplan.da.methods import make_filter
from auvplan.da.window import Settings
from auvplan.stats import mean_ci
from auvplan.steps import assimilate
from experiments.common import MEMBERS, ROOT, SCENARIO, ocean

AUVPLAN = [str(Path(sys.executable).parent / "auvplan")]  # the console script beside this interpreter
DONE = "benchmark-done"  # marks a run folder whose training finished, naming its scenario (checkpoint.pt appears first)


def sh(*args, env: dict | None = None) -> None:
    subprocess.run([*AUVPLAN, *map(str, args)], check=True, stdout=subprocess.DEVNULL, env=env)


def plan(folder: Path, name: str, *how) -> Path:
    out = folder / "paths" / f"{name}.nc"
    if not out.exists():
        out.parent.mkdir(exist_ok=True)
        sh("plan", "--field", folder / "field.nc", "--scenario", SCENARIO, *how, "--truth", folder / "truth.nc", "-o", out, "--overwrite")
    return out


def train_all(jobs: list[tuple[Path, int]], config: Path, scenario: Path, parallel: int) -> None:
    """Train every (ocean folder, seed) not trained yet, ``parallel`` at a time, one torch thread each; a run
    finished on another scenario stops the experiment (an empty marker, from before the scenario was recorded, is
    Table 4's)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    for folder, seed in jobs:
        marker = folder / "runs" / f"gru-s{seed}" / DONE
        trained_on = (marker.read_text().strip() or SCENARIO.name) if marker.exists() else scenario.name
        if trained_on != scenario.name:
            raise SystemExit(f"{marker.parent} was trained on {trained_on}, not {scenario.name}: give another --work")
    todo = [(f, s) for f, s in jobs if not (f / "runs" / f"gru-s{s}" / DONE).exists()]
    running: list[subprocess.Popen] = []
    while todo or running:
        while todo and len(running) < parallel:
            folder, seed = todo.pop(0)
            run_dir = folder / "runs" / f"gru-s{seed}"
            subprocess.run(["rm", "-rf", str(run_dir)], check=True)
            running.append(subprocess.Popen([*AUVPLAN, "train", "--field", str(folder / "field.nc"), "--scenario", str(scenario),
                                             "--config", str(config), "--seed", str(seed), "--device", "cpu", "-o", str(run_dir)],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        running[0].wait()
        if running[0].returncode:
            raise SystemExit(f"training failed: {running[0].args}")
        (Path(running.pop(0).args[-1]) / DONE).write_text(scenario.name)


def fleet_reward(paths: Path) -> float:
    metrics = json.loads(paths.with_suffix(".metrics.json").read_text())["metrics"]
    return float(metrics["fleet"]["reward"])


def score_all(folder: Path, paths: dict[str, list[Path]]) -> dict[str, list[float]]:
    """Analysis RMSE (°C) of every path set: lpf, 32 members, one assimilation call per ocean."""
    cache = folder / "scores.json"
    flat = [p for group in paths.values() for p in group]
    if not cache.exists():
        scored = assimilate.run(folder / "ensemble.nc", flat[0], folder / "analysis.nc", truth_path=folder / "truth.nc",
                                settings=Settings(make_filter("lpf")), members=MEMBERS, compare=flat[1:], overwrite=True)
        cache.write_text(json.dumps({str(s.paths): s.record.score for s in scored}))
    rmse = json.loads(cache.read_text())
    return {name: [rmse[str(p)] for p in group] for name, group in paths.items()}


def cell(values) -> str:
    mean, half = mean_ci(values)
    return f"{mean:8.4f} ± {half:.4f}" if abs(mean) < 10 else f"{mean:7.1f} ± {half:5.1f}"


def report(oceans: dict[int, Path], seeds: list[int]) -> None:
    gains = []
    for s, folder in oceans.items():
        paths = {"learned": [plan(folder, f"learned-s{k}", "--checkpoint", folder / "runs" / f"gru-s{k}") for k in seeds],
                 "greedy": [plan(folder, "greedy", "--planner", "greedy")], "lawnmower": [plan(folder, "lawnmower", "--planner", "lawnmower")],
                 "random": [plan(folder, f"random-s{k}", "--planner", "random", "--seed", k) for k in seeds]}
        rmse = score_all(folder, paths)
        print(f"\nocean seed {s} (Table 4 fleet, currents; lpf, 32 members; {len(seeds)} seeds)")
        print(f"{'planner':10s} {'fleet reward':>16s} {'analysis RMSE °C':>20s}")
        for name, group in paths.items():
            print(f"{name:10s} {cell([fleet_reward(p) for p in group]):>16s} {cell(rmse[name]):>20s}")
        gain = 100 * (1 - np.array(rmse["learned"]) / np.array(rmse["random"]))
        gains.append(gain)
        mean, half = mean_ci(gain)
        greedy = fleet_reward(paths["greedy"][0])
        print(f"learned vs random RMSE: {mean:+.1f} % ± {half:.1f} (paired by seed; > 0 is better) · "
              f"learned reward ≥ greedy in {sum(fleet_reward(p) >= greedy for p in paths['learned'])}/{len(seeds)} seeds")
    mean, half = mean_ci(np.concatenate(gains))
    print(f"\nall oceans: learned vs random RMSE {np.mean([g.mean() for g in gains]):+.1f} % (mean of the oceans' means); "
          f"95 % CI of the {sum(g.size for g in gains)} paired differences {mean - half:+.1f} … {mean + half:+.1f} %")


def curves(oceans: dict[int, Path], seeds: list[int], out: Path, trained_on: Path = SCENARIO) -> Path:
    """The learning curves; greedy's Eq. 10 reward as a line when the runs were trained on Eq. 10 (``trained_on``
    Table 4's scenario): another scenario's training rewards are in its own units."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(oceans), 2, figsize=(11, 3.6 * len(oceans)), squeeze=False)
    for row, (s, folder) in zip(axes, oceans.items()):
        greedy = fleet_reward(folder / "paths" / "greedy.nc")
        for k, colour in zip(seeds, ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#8c564b")):
            log = pd.read_csv(folder / "runs" / f"gru-s{k}" / "train_log.csv")
            smooth = log.fleet_reward.rolling(40, min_periods=1).mean()
            evals = log.dropna(subset=["eval_reward"])
            for ax, x in zip(row, ("episode", "wall_time")):
                ax.plot(log[x], smooth, color=colour, alpha=0.6, label=f"seed {k}: training (mean of 40)")
                ax.plot(evals[x], evals.eval_reward, "o", color=colour, markersize=3, label=f"seed {k}: ε = 0 evaluation")
        for ax, xlabel in zip(row, ("episode", "training time (s)")):
            if trained_on.resolve() == SCENARIO.resolve():
                ax.axhline(greedy, color="#ff7f0e", linestyle="--", label="greedy")
            ax.set(xlabel=xlabel, ylabel=f"fleet reward ({trained_on.stem})", title=f"ocean seed {s}")
        row[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--work", type=Path, default=Path("learning"))
    parser.add_argument("--config", type=Path, default=ROOT / "examples" / "train" / "cpu.yaml")
    parser.add_argument("--minutes", type=float, default=18.0, help="training budget per run (max_minutes)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--oceans", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--jobs", type=int, default=2, help="training runs at a time (one thread each)")
    parser.add_argument("--train-scenario", type=Path, default=SCENARIO, help="scenario to train on (planning uses Table 4's)")
    args = parser.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    config = args.work / "train.yaml"
    config.write_text(yaml.safe_dump({**yaml.safe_load(args.config.read_text()), "max_minutes": args.minutes}, sort_keys=False))
    oceans = {s: ocean(args.work, s) for s in args.oceans}
    train_all([(folder, k) for folder in oceans.values() for k in args.seeds], config, args.train_scenario, args.jobs)
    print(f"config {args.config} with max_minutes {args.minutes}, trained on {args.train_scenario.name}; work folder {args.work}")
    report(oceans, args.seeds)
    print(f"\nlearning curves: {curves(oceans, args.seeds, args.work / 'learning_curves.png', args.train_scenario)}")


if __name__ == "__main__":
    main()
