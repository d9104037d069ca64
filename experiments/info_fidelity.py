"""Fidelity of the information score: does the score of a path set
rank path sets the way the filter's analysis does?

For each ocean (``auvplan synth DIR/oceanS --seed S``, prepped with ``--ensemble``; seeds 0, 1, 2 by
default, the oceans the earlier experiments used, never the suite's 100 and up) and Table 4's fleet:
``--random`` random path sets and the planned ones (lawnmower, greedy, info-greedy, info-rollout, and
serial-greedy and the oracle of :mod:`experiments.oracle`). Each path set gets three scores, all from its samples in the
order the fleet takes them (the starts, then each step AUV by AUV):

* ``r_info``: the sum of the environment's ``r_info`` (°C², before ``info_scale``), replayed through
  ``FleetEnv.sample_info`` — what info-greedy, info-rollout and the learner on ``sampling: info``
  optimise (the starts condition the later samples but are not scored, as in an episode);
* ``serial``: the exact expected variance reduction of the serial square-root update on the full
  ensemble (:class:`experiments.oracle.SerialEnsemble`, Gaussian taper of the filter's radii,
  R-localised), prior-only;
* ``truth serial``: the drop of the mean's squared error against the truth in the same serial update
  with the true values (what the oracle optimises; it needs the truth, so it is a reference only).

and four realised outcomes, with the lpf and the letkf (32 members, propagation, 0.1 °C): the drop
of the summed ensemble variance (prior − analysis spread², °C², over the water and the frames) and
the analysis-RMSE gain over the prior (the paper's score, %). The table gives, per score and outcome,
Spearman's rank correlation over the path sets of each ocean, as the mean over the oceans and per
ocean.

    PYTHONPATH=. .venv/bin/python -m experiments.info_fidelity --work results-fidelity --seeds 0 1 2 --random 12

``--twins WORK`` scores instead the path sets that :mod:`experiments.twins` scored in expectation on a suite
work folder (``WORK/oceanS/twins``: their tracks and their gains over random, averaged over the twin truths): per
ocean, Spearman's ρ over the sets of ``r_info`` and of the serial update's drop with the expected gain, and over all
oceans Pearson's r of each planner's score relative to info-greedy's with its gain minus info-greedy's — does a
higher score than info-greedy's mean a higher expected gain?

    PYTHONPATH=. .venv/bin/python -m experiments.info_fidelity --twins results-suite --seeds 100 101 102
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.stats import pearsonr, spearmanr

from auvplan.da.methods import make_filter
from auvplan.da.serial import SerialEnsemble
from auvplan.da.window import Settings
from auvplan.env import FleetEnv, Scenario
from auvplan.steps import assimilate
from experiments.common import MEMBERS, SCENARIO, file_name, ocean, planned
from experiments.oracle import ensemble_and_truth, registered

PLANNED = ("lawnmower", "greedy", "info-greedy", "info-rollout", "serial-greedy", "oracle")
SCORES = ("r_info", "serial", "truth serial")
OUTCOMES = ("lpf variance drop", "letkf variance drop", "lpf RMSE gain", "letkf RMSE gain")


def samples(paths: Path, env: FleetEnv) -> tuple[np.ndarray, np.ndarray]:
    """Index positions ``(steps + 1, n_auv, 3)`` and frames ``(steps + 1,)`` of a paths file (obs 0: the starts)."""
    with xr.open_dataset(paths) as ds:
        pos = env.grid.to_index(ds.lon.values, ds.lat.values, ds.layer.values)  # [A, S, 3]
    return np.swapaxes(pos, 0, 1), np.arange(pos.shape[1])


def r_info_sum(env: FleetEnv, pos: np.ndarray, frames: np.ndarray) -> float:
    """The environment's ``r_info`` of the samples after the starts, each conditioned on the earlier ones, °C²."""
    env.reset()  # records the starts (unscored)
    total = sum(float(env.sample_info(pos[k][None], int(frames[k])).sum()) for k in range(1, len(frames)))
    return total / env.info_scale


def serial_scores(ensemble: SerialEnsemble, env: FleetEnv, pos: np.ndarray, frames: np.ndarray) -> tuple[float, float]:
    """Summed expected variance drop and truth-aware squared-error drop of the samples in turn (°C²); updates ``ensemble``."""
    variance = error = 0.0
    for k, frame in enumerate(frames):
        for cell in np.stack(env.grid.nearest_cell(pos[k]), axis=-1):
            variance += float(ensemble.variance_drop(cell[None], int(frame))[0])
            error += float(ensemble.error_drop(cell[None], int(frame))[0])
            ensemble.assimilate(cell, int(frame))
    return variance, error


def realised(folder: Path, paths: list[Path], method: str) -> dict[Path, tuple[float, float]]:
    """Per path set: the drop of the summed ensemble variance (°C²) and the RMSE gain over the prior (%), ``method``'s analysis."""
    field = xr.open_dataset(folder / "field.nc")
    prior, _ = ensemble_and_truth(folder, field, MEMBERS)
    water = np.isfinite(prior).all(axis=(0, 1))  # (L, H, W)
    prior_variance = float(np.var(prior[:, :, water], axis=0, ddof=1).sum())
    out = folder / f"fidelity-{method}.nc"
    scored = assimilate.run(folder / "ensemble.nc", paths[0], out, truth_path=folder / "truth.nc", members=MEMBERS, compare=paths[1:],
                            settings=Settings(make_filter(method)), overwrite=True)
    return {item.paths: (prior_variance - float(np.nansum(item.result.spread.astype(np.float64) ** 2)),
                         100 * (1 - item.record.score / item.record.score_prior)) for item in scored}


def ocean_rows(folder: Path, n_random: int) -> list[dict]:
    """Every path set of one ocean with its scores and outcomes (kept in ``folder/fidelity.json``)."""
    stored = folder / "fidelity.json"
    if stored.exists():
        return json.loads(stored.read_text())
    field = xr.open_dataset(folder / "field.nc").load()
    with registered(folder, field, PLANNED, MEMBERS):
        sets = {f"random-{s}": planned(folder, f"random-{s}", "random", seed=s)[0] for s in range(n_random)}
        sets |= {name: planned(folder, name, name)[0] for name in PLANNED}
    env = FleetEnv(field, Scenario.from_yaml(SCENARIO))
    prior, truth = ensemble_and_truth(folder, field, MEMBERS)
    grid = (field.lon.values, field.lat.values, field.depth.values)
    outcomes = {m: realised(folder, list(sets.values()), m) for m in ("lpf", "letkf")}
    rows = []
    for label, path in sets.items():
        pos, frames = samples(path, env)
        serial, truth_serial = serial_scores(SerialEnsemble(prior, *grid, truth=truth), env, pos, frames)
        rows.append({"set": label, "r_info": r_info_sum(env, pos, frames), "serial": serial, "truth serial": truth_serial,
                     "lpf variance drop": outcomes["lpf"][path][0], "letkf variance drop": outcomes["letkf"][path][0],
                     "lpf RMSE gain": outcomes["lpf"][path][1], "letkf RMSE gain": outcomes["letkf"][path][1]})
    stored.write_text(json.dumps(rows, indent=1))
    return rows


def table(per_ocean: dict[int, list[dict]]) -> str:
    """Markdown: Spearman ρ of each score with each outcome over each ocean's path sets, mean over the oceans (per ocean)."""
    lines = ["| score | " + " | ".join(OUTCOMES) + " |", "|---|" + "---|" * len(OUTCOMES)]
    for score in SCORES:
        cells = []
        for outcome in OUTCOMES:
            rho = [spearmanr([r[score] for r in rows], [r[outcome] for r in rows])[0] for rows in per_ocean.values()]
            cells.append(f"{np.mean(rho):+.2f} ({', '.join(f'{x:+.2f}' for x in rho)})")
        lines.append(f"| {score} | " + " | ".join(cells) + " |")
    n = ", ".join(f"{len(rows)}" for rows in per_ocean.values())
    return "\n".join(lines) + f"\n\nPath sets per ocean (seeds {', '.join(map(str, per_ocean))}): {n}."


def twin_rows(folder: Path) -> dict[str, dict[str, float]]:
    """``{label: {"gain", "r_info", "serial"}}`` of the path sets :mod:`experiments.twins` scored on one suite ocean."""
    gains = json.loads((folder / "twins" / "gains.json").read_text())
    field = xr.open_dataset(folder / "field.nc").load()
    env = FleetEnv(field, Scenario.from_yaml(SCENARIO))
    prior, truth = ensemble_and_truth(folder, field, MEMBERS)
    grid = (field.lon.values, field.lat.values, field.depth.values)
    rows = {}
    for label in gains["0"]:
        pos, frames = samples(folder / "twins" / "member0" / file_name(label), env)
        serial, _ = serial_scores(SerialEnsemble(prior, *grid, truth=truth), env, pos, frames)
        rows[label] = {"gain": float(np.mean([g[label] for g in gains.values()])), "r_info": r_info_sum(env, pos, frames), "serial": serial}
    return rows


def twin_table(per_ocean: dict[int, dict[str, dict[str, float]]]) -> str:
    """Markdown: per score, ρ with the expected gain per ocean (and their mean), and r of (score / info-greedy's − 1) with
    (gain − info-greedy's) over the non-random planners of all oceans."""
    lines = ["| score | ρ with the expected gain, mean (per ocean) | r of score vs info-greedy with gain vs info-greedy (n) |", "|---|---|---|"]
    for score in ("r_info", "serial"):
        rho = [spearmanr([r[score] for r in rows.values()], [r["gain"] for r in rows.values()])[0] for rows in per_ocean.values()]
        pairs = [(rows[k][score] / rows["info-greedy"][score] - 1, rows[k]["gain"] - rows["info-greedy"]["gain"])
                 for rows in per_ocean.values() for k in rows if k != "info-greedy" and not k.startswith("random")]
        r = pearsonr(*zip(*pairs))[0] if len(pairs) > 2 else float("nan")
        lines.append(f"| {score} | {np.mean(rho):+.2f} ({', '.join(f'{x:+.2f}' for x in rho)}) | {r:+.2f} ({len(pairs)}) |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("results-fidelity"))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--random", type=int, default=12, help="random path sets per ocean")
    parser.add_argument("--twins", type=Path, help="a suite work folder scored by experiments.twins: score its path sets instead")
    args = parser.parse_args(argv)
    if args.twins:
        print(twin_table({seed: twin_rows(args.twins / f"ocean{seed}") for seed in args.seeds}))
        return
    per_ocean = {}
    for seed in args.seeds:
        per_ocean[seed] = ocean_rows(ocean(args.work, seed), args.random)
        print(f"ocean {seed}: {len(per_ocean[seed])} path sets", flush=True)
    print(table(per_ocean))


if __name__ == "__main__":
    main()
