"""Planners scored in expectation over twin truths: the same path sets against several truths per ocean.

One truth per ocean puts 2–4 points of noise on a path set's RMSE gain (where that truth's own errors happen to lie),
more than the planners differ by. Here each of ``--truths`` members of an ocean's ensemble is the truth in turn
(a perfect-model twin: the prior is the other members), so a planner's gain is averaged over truths drawn from the
distribution the planners plan with. The planners are deterministic given the field and the seed, so the tracks
are the suite's own; each is re-planned with ``--truth`` member j so that its samples come from that truth
(noise 0.1 °C), and assimilated with the lpf (the other members). The field's information tables are the
suite's, built from all members (member j is one of 32 there): every planner reads the same tables, and those that
read them at plan time (info-greedy, info-rollout) see the truth's member in their prior covariance. With
``--own-fields`` each twin's field is prepped from its own prior instead (``prep --ensemble prior.nc``, ~1 min a twin)
and every planner plans on it, so no planner sees the truth; results then go to ``twins-own-fields/``. The
experiment-only ``oracle`` and ``serial-greedy`` (``--planners``, :mod:`experiments.oracle`) are built per twin instead: their
ensemble is the twin's prior (the other members), the oracle's truth member j, so the oracle's tracks change with the truth.

Per ocean and planner: the gain over the mean of the random sets, its mean and standard deviation over the
truths, and the mean difference from info-greedy with a 95 % CI over the truths (paired by truth); over the
oceans, the mean of the per-ocean expected differences with a 95 % CI, and with the oracle each planner's share of
the oracle's mean expected gain. Oceans are a ``experiments.suite`` work folder's (``WORK/oceanS`` with field.nc and
ensemble.nc, made there with ``auvplan synth --seed S`` and ``prep --ensemble`` where missing); results are kept in ``WORK/oceanS/twins/gains.json``.

    PYTHONPATH=. .venv/bin/python -m experiments.twins --work results-suite --oceans 100 101 --truths 8 \\
        --checkpoint "GE-D3QN (info)=RUNS/ocean{seed}" --rollout "GE-D3QN + rollout=RUNS/ocean{seed}"
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.stats import mean_ci
from auvplan.steps import assimilate, plan, prep
from experiments.common import SCENARIO, VARIANTS, add_test_set_option, check_test_set, figure, file_name, ocean
from experiments.oracle import registered

TWIN_ORACLES = ("oracle", "serial-greedy")  # experiments.oracle's planners, built per twin from its prior and truth


def planner_runs(seed: int, args) -> dict[str, dict]:
    """``{label: plan.run keyword arguments}`` of one ocean: the random seeds, the planners (a suite variant such as
    ``info-greedy-serial`` is its planner with its options), each checkpoint, each checkpoint's rollout (and with info-greedy as a second base)."""
    runs = {f"random-{s}": {"planner": "random", "seed": s} for s in range(args.random_seeds)}
    for name in args.planners:
        planner, options = VARIANTS.get(name, (name, {}))
        runs[name] = {"planner": planner, "seed": 0} | ({"planner_options": options} if options else {})
    runs |= {label: {"checkpoint": Path(pattern.format(seed=seed)), "seed": 0} for label, pattern in args.checkpoint}
    for patterns, options in ((args.rollout, {}), (args.joint_rollout, {"planner_options": {"with_info_greedy": True}})):
        runs |= {label: {"planner": "info-rollout", "checkpoint": Path(pattern.format(seed=seed)), "seed": 0} | options
                 for label, pattern in patterns}
    return runs


def twin_gains(folder: Path, member: int, runs: dict[str, dict], random_seeds: int, own_field: bool = False) -> dict[str, float]:
    """Each run's RMSE gain over the random sets' mean, %, with ``member`` of ``folder/ensemble.nc`` as the truth; planned
    on ``folder/field.nc``, or with ``own_field`` on a field prepped from the twin's prior (the other members)."""
    work = folder / results_folder(own_field) / f"member{member}"
    work.mkdir(parents=True, exist_ok=True)
    with xr.open_dataset(folder / "ensemble.nc") as ensemble:
        ensemble.isel(member=member).drop_vars("member", errors="ignore").to_netcdf(work / "truth.nc")
        ensemble.drop_isel(member=member).to_netcdf(work / "prior.nc")
        members = ensemble.sizes["member"] - 1
    field = work / "field.nc" if own_field else folder / "field.nc"
    if own_field and not all((work / file_name(label)).exists() for label in runs):
        prep.run(folder / "forecast.nc", field, currents=folder / "currents.nc", ensemble=work / "prior.nc", overwrite=True)
    paths = {}
    with twin_oracles(folder, work, members, runs):
        for label, options in runs.items():
            paths[label] = work / file_name(label)
            if not paths[label].exists():
                plan.run(field, SCENARIO, paths[label], truth=work / "truth.nc", overwrite=True, **options)
    labels = list(paths)
    scored = assimilate.run(work / "prior.nc", paths[labels[0]], work / "analysis.nc", truth_path=work / "truth.nc", members=members,
                            compare=[paths[k] for k in labels[1:]], overwrite=True)
    for name in ("prior.nc", "analysis.nc", "field.nc"):  # 0.2 GB each on the suite's grid
        (work / name).unlink(missing_ok=True)
    rmse = dict(zip(labels, (s.record.score for s in scored)))
    reference = np.mean([rmse[f"random-{s}"] for s in range(random_seeds)])
    return {label: 100 * (1 - value / reference) for label, value in rmse.items()}


def twin_oracles(folder: Path, work: Path, members: int, runs: dict[str, dict]):
    """Register the oracle and the serial greedy among ``runs`` for one twin: ``work/prior.nc``'s ``members`` members
    are their ensemble, ``work/truth.nc`` the oracle's truth (the member that is the truth is not in the prior)."""
    with xr.open_dataset(folder / "field.nc") as field:
        frames = field.coords.to_dataset().load()
    return registered(work, frames, [name for name in TWIN_ORACLES if name in runs], members, ensemble="prior.nc")


def results_folder(own_fields: bool) -> str:
    """The ocean's subfolder of a protocol's twins: planned on the suite's field, or on each twin's own."""
    return "twins-own-fields" if own_fields else "twins"


@contextlib.contextmanager
def ocean_lock(folder: Path):
    """Hold ``folder/twins/lock`` while one run works there: two runs on one ocean would delete each other's files."""
    lock = folder / "twins" / "lock"
    lock.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.close(os.open(lock, os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        raise SystemExit(f"{lock}: another experiments.twins run is working on this ocean (delete the file if none is)") from None
    try:
        yield
    finally:
        lock.unlink()


def ocean_gains(folder: Path, seed: int, args) -> dict[str, dict[str, float]]:
    """``{member: {label: gain}}`` of one ocean for the first ``args.truths`` members (kept in twins/gains.json)."""
    stored = folder / results_folder(args.own_fields) / "gains.json"
    runs = planner_runs(seed, args)
    with ocean_lock(folder):
        gains = json.loads(stored.read_text()) if stored.exists() else {}
        for member in range(args.truths):
            if not set(runs) <= set(gains.get(str(member), {})):
                gains[str(member)] = twin_gains(folder, member, runs, args.random_seeds, args.own_fields)
                stored.write_text(json.dumps(gains, indent=1))
                print(f"ocean {seed}, truth = member {member}: " + ", ".join(f"{k} {v:+.1f}" for k, v in gains[str(member)].items()), flush=True)
    return {m: gains[str(m)] for m in range(args.truths)}


def report(results: dict[int, dict], labels: list[str]) -> None:
    """Per ocean, the expected gain and the difference from info-greedy over the truths; over the oceans, their mean."""
    print("| planner | " + " | ".join(f"ocean {s}: gain (sd), vs info-greedy" for s in results) + " | mean over oceans vs info-greedy |")
    print("|---|" + "---|" * (len(results) + 1))
    for label in labels:
        cells, expected = [], []
        for gains in results.values():
            g = np.array([row[label] for row in gains.values()])
            d = g - np.array([row["info-greedy"] for row in gains.values()])
            m, h = mean_ci(d)
            cells.append(f"{g.mean():+.1f} ({g.std(ddof=1):.1f}), {m:+.1f} ± {h:.1f}")
            expected.append(d.mean())
        m, h = mean_ci(np.array(expected)) if len(expected) > 1 else (expected[0], np.nan)
        print(f"| {label} | " + " | ".join(cells) + (f" | {m:+.1f} ± {h:.1f} |" if len(expected) > 1 else f" | {m:+.1f} (one ocean) |"))
    if "oracle" in labels:
        share_of_oracle(results, labels)


def expected_gains(results: dict[int, dict], labels: list[str]) -> dict[str, np.ndarray]:
    """``{label: (oceans,)}`` each planner's gain over random per ocean, its mean over the ocean's truths, %."""
    return {label: np.array([np.mean([row[label] for row in gains.values()]) for gains in results.values()]) for label in labels}


def share_of_oracle(results: dict[int, dict], labels: list[str]) -> None:
    """Over the oceans: each planner's expected gain, its share of the oracle's mean expected gain, and the oceans
    where the oracle's expected gain is the higher."""
    expected = expected_gains(results, labels)
    oracle = expected["oracle"]
    print("\n| planner | expected gain over random, mean ± 95 % CI over oceans | share of the oracle's mean gain "
          "| oceans where the oracle is better |")
    print("|---|---|---|---|")
    for label, g in expected.items():
        m, h = mean_ci(g) if len(g) > 1 else (g[0], np.nan)
        beaten = "—" if label == "oracle" else f"{int(np.sum(oracle > g))} of {len(g)}"
        print(f"| {label} | {m:+.1f} ± {h:.1f} % | {100 * g.mean() / oracle.mean():.0f} % | {beaten} |")


def arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="a experiments.suite work folder (WORK/oceanS)")
    parser.add_argument("--oceans", type=int, nargs="+", default=[100, 101, 102])
    parser.add_argument("--truths", type=int, default=8, help="members 0 … N−1 of each ocean's ensemble, each the truth in turn")
    parser.add_argument("--random-seeds", type=int, default=3)
    parser.add_argument("--planners", nargs="+", default=["info-greedy"],
                        help="baseline planners (info-greedy is always scored), the suite's variants (info-greedy-serial, info-rollout-serial); "
                             "also oracle and serial-greedy (experiments.oracle, per twin)")
    parser.add_argument("--checkpoint", action="append", default=[], type=lambda s: tuple(s.split("=", 1)),
                        help="LABEL=PATTERN of a learned planner, {seed} replaced by the ocean's seed")
    parser.add_argument("--rollout", action="append", default=[], type=lambda s: tuple(s.split("=", 1)),
                        help="LABEL=PATTERN: info-rollout with the checkpoint's policy as its base (plan --planner info-rollout --checkpoint)")
    parser.add_argument("--joint-rollout", action="append", default=[], type=lambda s: tuple(s.split("=", 1)),
                        help="LABEL=PATTERN: the same with info-greedy as a second base (plan … --with-info-greedy)")
    parser.add_argument("--own-fields", action="store_true",
                        help="plan each twin on a field prepped from its own prior (no planner sees the truth's member; ~1 min a twin)")
    parser.add_argument("--figure", type=Path, help="a PNG of each planner's expected gain per ocean and their mean with its 95 %% CI")
    add_test_set_option(parser)
    args = parser.parse_args(argv)
    check_test_set(parser, args, args.oceans, {"--own-fields": args.own_fields,
                                               "--planners with a variant": any(p in VARIANTS for p in args.planners)})
    if "info-greedy" not in args.planners:
        args.planners = ["info-greedy", *args.planners]
    if args.truths < 2 or args.random_seeds < 1:
        parser.error("--truths needs at least 2 and --random-seeds at least 1")
    return args


def main(argv=None) -> None:
    args = arguments(argv)
    results = {seed: ocean_gains(ocean(args.work, seed), seed, args) for seed in args.oceans}
    labels = [*args.planners, *(label for label, _ in args.checkpoint + args.rollout + args.joint_rollout)]
    report(results, labels)
    if args.figure:
        figure(expected_gains(results, labels), args.figure,
               f"Table 4 fleet, lpf, expected over {args.truths} twin truths, {len(results)} oceans ({', '.join(map(str, results))})")
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
