"""Does more of Eq. 10's reward give a better analysis? Fleet reward against analysis RMSE.

Reads analysis files written by ``auvplan assimilate --compare`` (the experiment pipelines',
the learning experiment's) and, for each path set they scored, the fleet reward in the paths'
``.metrics.json``. Prints per analysis file the Spearman rank correlation of fleet reward and
analysis RMSE over all its path sets and over the learned ones alone (a negative ρ: more reward,
lower RMSE), then the mean over the files, and draws the fleet reward against the RMSE gain over
the file's random paths, one colour per planner. With ``--parts``, each path set's reward split
into Eq. 9's terms (from the paths file): the gradient reward Σ r_grad, the current bonus
Σ r_cur · r_grad, the cooperation Σ r_collab and the penalties Σ r_obst + r_range.

    .venv/bin/python -m experiments.reward_rmse results-cpu/*/analysis.nc [--figure docs/reward_vs_rmse.png] [--parts]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.stats import spearmanr

from auvplan.contracts import scored_paths

LEARNED = ("GE-D3QN", "LE-D3QN", "RE-D3QN", "D3QN")


def path_sets(analysis: Path) -> list[dict]:
    """``[{"name", "path", "planner", "reward", "rmse"}, …]`` of the path sets ``analysis`` compares (those with metrics)."""
    with xr.open_dataset(analysis) as ds:
        records = scored_paths(json.loads(ds.attrs["compare"]), analysis)
    rows = []
    for record in records:
        name = Path(record.paths).name
        candidates = [analysis.parent / "paths" / name, analysis.parent / name]
        metrics = next((p.with_suffix(".metrics.json") for p in candidates if p.with_suffix(".metrics.json").exists()), None)
        if metrics is not None:
            reward = json.loads(metrics.read_text())["metrics"]["fleet"]["reward"]
            rows.append({"name": name, "path": metrics.with_name(name), "planner": record.planner, "reward": float(reward),
                         "rmse": float(record.score)})
    return rows


def rho(rows: list[dict]) -> float:
    """Spearman ρ of fleet reward and RMSE (NaN with fewer than 5 path sets: with 3 or 4 it is a coin's worth)."""
    if len(rows) < 5:
        return float("nan")
    return float(spearmanr([r["reward"] for r in rows], [r["rmse"] for r in rows]).statistic)


def parts(path: Path) -> dict[str, float]:
    """Fleet sums of Eq. 9's terms over a paths file's moves."""
    with xr.open_dataset(path) as ds:
        term = {name: np.nan_to_num(ds[name].values) for name in ("r_grad", "r_cur", "r_collab", "r_obst", "r_range")}
    return {"gradient": term["r_grad"].sum(), "current bonus": (term["r_cur"] * term["r_grad"]).sum(),
            "cooperation": term["r_collab"].sum(), "penalties": (term["r_obst"] + term["r_range"]).sum()}


def figure(sets: dict[str, list[dict]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points: dict[str, list[tuple[float, float]]] = {}  # planner: (fleet reward, % gain over its file's random paths)
    for rows in sets.values():
        random = [r["rmse"] for r in rows if r["planner"] == "random"]
        for r in rows if random else []:
            points.setdefault(r["planner"], []).append((r["reward"], 100 * (1 - r["rmse"] / np.mean(random))))
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for planner, colour in zip(sorted(points), plt.cm.tab10.colors):
        ax.scatter(*zip(*points[planner]), s=14, color=colour, label=planner)
    ax.axhline(0, color="grey", lw=0.8)
    ax.set_xlabel("fleet reward (Eq. 10)")
    ax.set_ylabel("analysis RMSE gain over random paths (%)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("analyses", type=Path, nargs="+")
    parser.add_argument("--figure", type=Path)
    parser.add_argument("--parts", action="store_true", help="print each path set's reward split into Eq. 9's terms")
    args = parser.parse_args()
    sets = {str(path): path_sets(path) for path in args.analyses}
    print("| analysis | path sets | ρ(reward, RMSE), all | learned only |\n|---|---|---|---|")
    both, learned = [], []
    for name, rows in sets.items():
        ours = [r for r in rows if r["planner"] in LEARNED]
        both.append(rho(rows))
        learned.append(rho(ours))
        print(f"| {name} | {len(rows)} | {both[-1]:+.2f} | {learned[-1]:+.2f} ({len(ours)}) |")
    mean = lambda values: f"{np.nanmean(values):+.2f}" if np.isfinite(values).any() else "n/a"  # noqa: E731
    print(f"| mean | | {mean(both)} | {mean(learned)} |")
    if args.parts:
        print("\n| analysis | path set | planner | reward | gradient | current bonus | cooperation | penalties | RMSE °C |")
        print("|---|---|---|---|---|---|---|---|---|")
        for name, rows in sets.items():
            for r in rows:
                terms = " | ".join(f"{value:.1f}" for value in parts(r["path"]).values())
                print(f"| {name} | {r['name']} | {r['planner']} | {r['reward']:.1f} | {terms} | {r['rmse']:.4f} |")
    if args.figure:
        figure(sets, args.figure)
        print(f"figure: {args.figure}")


if __name__ == "__main__":
    main()
