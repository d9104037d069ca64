"""What the experiments share: the fleet, the synthetic oceans, planned path sets and the gain figure.

An experiment's work folder holds one folder per ocean, ``WORK/oceanS`` (``auvplan synth --seed S`` and
its field.nc prepped with ``--ensemble``), made once and reused by every experiment that scores that ocean.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.ocean.synth import SynthConfig
from auvplan.stats import mean_ci
from auvplan.steps import plan, prep, synth

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "table4.yaml"  # Table 4's fleet with currents: every experiment plans it
INFO_SCENARIO = ROOT / "examples" / "scenarios" / "table4-info.yaml"  # the same fleet on the value of information
MEMBERS = 32  # the lpf's members in every scored assimilation
VARIANTS = {"info-greedy-serial": ("info-greedy", {"score": "serial"}), "info-greedy-reward": ("info-greedy", {"score": "reward"}),
            "info-rollout-serial": ("info-rollout", {"score": "serial"}), "info-rollout-reward": ("info-rollout", {"score": "reward"}),
            "oracle-rollout": ("oracle-rollout", {})}  # label → (planner, planner options): a planner with non-default options


def seed_list(text: str) -> list[int]:
    """``"2000-2007"`` or ``"1,2,5"`` → seeds."""
    if "-" in text:
        lo, hi = (int(x) for x in text.split("-"))
        return list(range(lo, hi + 1))
    return [int(x) for x in text.split(",")]


TEST_SET = range(300, 348)  # drawn once: verdicts only (docs/evaluation.md; 300 retired, never a verdict ocean)
VERDICTS = ROOT / "docs" / "verdicts"  # where a --test-set run writes its tables, and nothing else does


def add_test_set_option(parser: argparse.ArgumentParser) -> None:
    """``--test-set``: the only way to run the test oceans 300–347 (docs/evaluation.md)."""
    parser.add_argument("--test-set", action="store_true",
                        help="a verdict run on the pre-registered test oceans 300-347: the defaults only, tables to docs/verdicts/")


def check_test_set(parser: argparse.ArgumentParser, args: argparse.Namespace, seeds, tuning: dict[str, bool]) -> None:
    """Refuse test oceans without ``--test-set``, and with it any ocean outside the test set or any option of ``tuning``
    (option → whether it was given): a verdict is never tuned (docs/evaluation.md). One line, exit 2 (argparse's error)."""
    test = [s for s in seeds if s in TEST_SET]
    if test and not args.test_set:
        parser.error(f"oceans {test[0]}… are the test set (300-347): only a --test-set run may use them (docs/evaluation.md)")
    if args.test_set:
        if len(test) < len(list(seeds)):
            parser.error("--test-set runs the test oceans 300-347 only")
        given = [option for option, on in tuning.items() if on]
        if given:
            parser.error(f"--test-set runs the defaults only: {given[0]} is a tuning option (docs/evaluation.md)")


def ocean_folder(work: Path, seed: int, nature: str = "identical") -> Path:
    """``work/ocean<seed>``, ``-fraternal`` appended for that nature (an experiment's folder of the ocean of ``seed``)."""
    return work / (f"ocean{seed}" if nature == "identical" else f"ocean{seed}-{nature}")


def ocean(work: Path, seed: int, nature: str = "identical") -> Path:
    """:func:`ocean_folder`: the synthetic ocean of ``seed`` and its field.nc (with ensemble tables), made once."""
    folder = ocean_folder(work, seed, nature)
    if not (folder / "ensemble.nc").exists():
        synth.run(folder, SynthConfig(seed=seed, nature=nature), overwrite=True)
    if not (folder / "field.nc").exists():
        prep.run(folder / "forecast.nc", folder / "field.nc", currents=folder / "currents.nc", ensemble=folder / "ensemble.nc", overwrite=True)
    return folder


def demo_field() -> tuple[xr.Dataset, Path]:
    """The demo field (synth seed 0, prep with currents), in memory, and its ocean folder (in a temporary folder kept for the run)."""
    folder = Path(tempfile.mkdtemp(prefix="auvplan-experiment-"))
    synth.run(folder / "ocean", SynthConfig(seed=0))
    field = prep.run([folder / "ocean" / "forecast.nc"], folder / "field.nc", currents=[folder / "ocean" / "currents.nc"]).load()
    return field, folder / "ocean"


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


def figure(by_label: dict[str, np.ndarray], path: Path, title: str) -> None:
    """Each planner's per-ocean gains ``by_label`` (%, dots, one colour per ocean) and their mean with its 95 % CI."""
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
