"""Ensembles made from the forecast alone, measured where the answer is known.

On a fresh synthetic ocean each method of ``auvplan ensemble`` builds a prior from the forecast (``series``: from a
longer ``synth --hours`` run of the same ocean's product) *without* the true ensemble; info-greedy (and, with
``--rollout``, info-rollout) plans on a field prepped with it; every plan is scored with the true prior, against the
truth and against ``--twins`` twin truths of the true ensemble (member j the truth, the others the prior), as the gain
in analysis RMSE over random paths; and each method's ensemble is used as the assimilation's prior for the same samples
(those of info-greedy on the true ensemble), its analysis RMSE against the truth compared with the true prior's and
with the free forecast's. ``lagged`` is not measured: synth makes one forecast issue.

Targets (issue 39): the best method keeps ≥ 80 % of the gain over random that the same planner reaches with the true
ensemble, and as a prior its analysis RMSE is ≤ 1.1 × the true prior's and below the free forecast's.

    OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python -m experiments.ensemble_methods --oceans 1000 --resolution 0.333 \\
        --layers 12 --members 16 -o results-ensemble

Prints a table per ocean and writes ``OUT/ensemble_methods.json``. ``--nature`` is passed to synth (the fraternal
world, where synth has it).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

import auvplan
from auvplan.da.methods import make_filter
from auvplan.da.window import Settings, score
from auvplan.loaders import prior_from, truth_from
from auvplan.ocean.frames import frame_times, interpolate_time
from auvplan.steps import assimilate as assimilate_step

METHODS = {  # label → auvplan.ensemble options (the forecast's own ensemble, no truth seen)
    "perturb": {"method": "perturb"},
    "perturb+displace": {"method": "perturb", "displacement_km": 25.0},
    "series": {"method": "series", "running_days": 10.0},
}


def scenario(layers: int) -> dict:
    """Three AUVs from the eastern edge at mid-depth layers, sampling the value of information (as table4-info)."""
    mid = max(1, layers // 2)
    return {
        "name": "ensemble-methods", "currents": True, "step_hours": 6.0,
        "fleet": {"speed_kmh": 7.0, "heading_deg": 180.0, "starts": [[117.0, 16.5, mid], [117.0, 17.5, max(1, mid - 1)], [117.0, 18.5, mid]]},
        "rewards": {"d_min_km": 10.0, "k_collab": 0.0, "sampling": "info", "current_factor": False}}


def made_ensembles(ocean: dict, series: xr.Dataset, members: int, seed: int) -> dict[str, xr.Dataset]:
    """The true ensemble and each method's (:data:`METHODS`), all at the field's 21 frames."""
    out = {"true": ocean["ensemble"]}
    for label, options in METHODS.items():
        extra = {"series": series} if options["method"] == "series" else {}
        out[label] = auvplan.ensemble(ocean["forecast"], members=members, seed=seed, **options, **extra)
    return out


def plans(fields: dict[str, xr.Dataset], ocean: dict, fleet: dict, random_seeds: int, rollout: bool) -> dict[str, xr.Dataset]:
    """``{label: paths}``: random paths on the true field, info-greedy (and info-rollout) on each ensemble's field."""
    out = {f"random-{s}": auvplan.plan(fields["true"], fleet, planner="random", truth=ocean["truth"], seed=s) for s in range(random_seeds)}
    for label, field in fields.items():
        for planner in ("info-greedy", *(("info-rollout",) if rollout else ())):
            out[f"{planner} ({label})"] = auvplan.plan(field, fleet, planner=planner, truth=ocean["truth"], seed=0)
    return out


def gains(prior: xr.Dataset, truth: xr.DataArray, paths: dict[str, xr.Dataset], settings: Settings, twins: int) -> dict[str, dict]:
    """Per plan: analysis RMSE with the true prior against the truth and each twin, and the gain over the random mean."""
    path_sets = list(paths.items())
    options = assimilate_step.Options(settings, twins=twins)
    _, scored = assimilate_step.analyse(prior, truth, path_sets, options)
    rmse = np.array([s.record.score for s in scored])
    twin = np.array(assimilate_step.twin_scores(prior, path_sets, options)) if twins else np.zeros((len(paths), 0))
    random = np.array([label.startswith("random") for label in paths])
    out = {}
    for i, label in enumerate(paths):
        entry = {"rmse": float(rmse[i]), "gain_truth": float(1 - rmse[i] / rmse[random].mean())}
        if twins:
            entry["gain_twins"] = float(np.mean(1 - twin[i] / twin[random].mean(axis=0)))
        out[label] = entry
    return out


def prior_rmse(ensembles: dict[str, xr.Dataset], paths: xr.Dataset, truth_ds: xr.Dataset, settings: Settings) -> dict[str, float]:
    """Analysis RMSE against the truth of each ensemble as the prior, for the same samples (°C). Temperature only for
    all (the methods' members carry none of their own currents), so the propagation carries no increment by currents."""
    out = {}
    for label, ens in ensembles.items():
        prior = prior_from(ens[["temp"]], label, None, np.random.default_rng(0))
        truth = truth_from(prior, truth_ds, "truth").compute()
        _, (scored,) = assimilate_step.analyse(prior, truth, [("samples", paths)], assimilate_step.Options(settings))
        out[label] = scored.record.score
        out.setdefault("_prior_mean_" + label, scored.record.score_prior)
    return out


def free_forecast_rmse(ocean: dict, truth: xr.DataArray) -> float:
    """The deterministic forecast, interpolated to the frames, against the truth (°C; the paper's score)."""
    temp = ocean["forecast"]["t"].where(ocean["forecast"]["t"] > -9.0)
    framed = interpolate_time(temp, frame_times(temp.time.values[0], truth.sizes["time"], pd.Timedelta("6h")))
    return score(framed.transpose("time", "depth", "lat", "lon").values, truth.values)


def one_ocean(seed: int, args) -> dict:
    config = {"seed": seed, "resolution": args.resolution, "layers": args.layers, "members": args.members}
    if args.nature:
        config["nature"] = args.nature
    started = time.monotonic()
    ocean = auvplan.synth(**config)
    series = auvplan.synth(**(config | {"members": 1, "hours": args.series_hours}))["forecast"]
    ensembles = made_ensembles(ocean, series, args.members, seed)
    fields = {label: auvplan.prepare(ocean["forecast"], ocean["currents"], ensemble=ens) for label, ens in ensembles.items()}
    fleet = scenario(args.layers)
    paths = plans(fields, ocean, fleet, args.random_seeds, args.rollout)
    settings = Settings(make_filter(args.method, "experiment"))
    true_prior = prior_from(ocean["ensemble"], "true", None, np.random.default_rng(0))
    truth = truth_from(true_prior, ocean["truth"], "truth").compute()
    result = {"seed": seed, "config": config, "plans": gains(true_prior, truth, paths, settings, args.twins),
              "prior_rmse": prior_rmse(ensembles, paths["info-greedy (true)"], ocean["truth"], settings),
              "free_forecast_rmse": free_forecast_rmse(ocean, truth),
              "spread": {label: float(ens["temp"].std("member").mean()) for label, ens in ensembles.items()},
              "seconds": time.monotonic() - started}
    return result


def report(result: dict, rollout: bool) -> None:
    plans, priors, free = result["plans"], result["prior_rmse"], result["free_forecast_rmse"]
    print(f"\nocean {result['seed']} ({result['seconds']:.0f} s): free forecast RMSE {free:.3f} °C")
    print(f"{'ensemble':18s} {'spread °C':>9s} {'planner':12s} {'gain truth':>10s} {'share':>6s} {'gain twins':>10s} {'share':>6s} "
          f"{'prior RMSE':>10s} {'÷ true':>6s}")
    for planner in ("info-greedy", *(("info-rollout",) if rollout else ())):
        ref = plans[f"{planner} (true)"]
        for label in ("true", *METHODS):
            entry = plans[f"{planner} ({label})"]
            twin = (f"{100 * entry['gain_twins']:9.1f}% {entry['gain_twins'] / ref['gain_twins']:6.2f}" if "gain_twins" in entry
                    else f"{'':10s} {'':6s}")
            prior = f"{priors[label]:10.3f} {priors[label] / priors['true']:6.2f}" if planner == "info-greedy" else ""
            print(f"{label:18s} {result['spread'][label]:9.3f} {planner:12s} {100 * entry['gain_truth']:9.1f}% "
                  f"{entry['gain_truth'] / ref['gain_truth']:6.2f} {twin} {prior}")


def arguments(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--oceans", type=int, nargs="+", default=[1000],
                        help="synth seeds of the oceans (the tuning block 1000–1099; not the test set 300–347, docs/evaluation.md)")
    parser.add_argument("--resolution", type=float, default=1 / 3)
    parser.add_argument("--layers", type=int, default=12)
    parser.add_argument("--members", type=int, default=16)
    parser.add_argument("--series-hours", type=float, default=24 * 60.0, help="length of the longer synth run for --method series, h")
    parser.add_argument("--random-seeds", type=int, default=4)
    parser.add_argument("--twins", type=int, default=4)
    parser.add_argument("--method", default="lpf", help="the filter")
    parser.add_argument("--rollout", action="store_true", help="also plan info-rollout on each ensemble")
    parser.add_argument("--nature", default=None, help="synth's nature (e.g. fraternal), where synth has it")
    parser.add_argument("-o", "--output", type=Path, default=Path("results-ensemble"))
    return parser.parse_args(argv)


def main(argv=None) -> None:
    args = arguments(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    results = []
    for seed in args.oceans:
        results.append(one_ocean(seed, args))
        report(results[-1], args.rollout)
        (args.output / "ensemble_methods.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
