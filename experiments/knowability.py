"""How knowable each world's truth is: span share and RMSE / spread of the ensemble in both natures.

For each seed, one fraternal synthetic ocean (``auvplan synth --nature fraternal``: its forecast
and ensemble are the identical world's, bit for bit) and the identical world's truth of the same
seed; prints, per seed and on average, the share of the ensemble mean's squared error inside the
members' anomaly span and RMSE / spread (:mod:`auvplan.da.calibration`), and writes a JSON of
every figure (per layer too) for docs/synthetic-ocean.md.

    python -m experiments.knowability --seeds 2000-2007 --out docs/data/knowability_2000_2007.json

Seeds are chosen by docs/evaluation.md: tuning seeds for choosing the nature's parameters, fresh
seeds for checking the targets.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from auvplan.da.calibration import knowability
from auvplan.ocean.synth import SynthConfig, identical_truth, simulate
from experiments.common import seed_list


def one_seed(seed: int) -> dict:
    config = SynthConfig(seed=seed, nature="fraternal")
    ocean = simulate(config)
    members = ocean.ensemble.temp.values
    worlds = {"fraternal": ocean.truth.temp.values, "identical": identical_truth(config).temp.values}
    out = {"seed": seed, "depth_m": ocean.truth.depth.values.tolist()}
    for world, truth in worlds.items():
        k = knowability(members, truth)
        out[world] = {"span_share": k.span_share, "rmse_over_spread": k.rmse_over_spread, "rmse": k.rmse, "spread": k.spread,
                      "by_layer": {key: np.asarray(v).tolist() for key, v in k.by_layer.items()}}
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", required=True, help="e.g. 2000-2007 or 1000,1001")
    parser.add_argument("--out", type=Path, help="JSON of every figure")
    args = parser.parse_args(argv)
    rows = []
    for seed in seed_list(args.seeds):
        row = one_seed(seed)
        rows.append(row)
        print(f"seed {seed}: " + "  ".join(f"{w}: share {row[w]['span_share']:.3f}, RMSE/spread {row[w]['rmse_over_spread']:.3f}"
                                           for w in ("identical", "fraternal")), flush=True)
    for world in ("identical", "fraternal"):
        share = np.array([r[world]["span_share"] for r in rows])
        ratio = np.array([r[world]["rmse_over_spread"] for r in rows])
        print(f"{world}: span share {share.mean():.3f} (min {share.min():.3f}, max {share.max():.3f}), "
              f"RMSE/spread {ratio.mean():.3f} (min {ratio.min():.3f}, max {ratio.max():.3f}) over {len(rows)} seeds")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
