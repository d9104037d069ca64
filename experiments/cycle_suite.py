"""The observe–assimilate loop on several fresh oceans: each planner's gain over random paths per window.

For each ocean (``auvplan synth --seed S --hours 120·W``, seeds 110 and up: used nowhere else), the
loop of ``auvplan cycle`` with random paths and each planner, once per seed, lpf with 32 members;
then the same planners with the information tables from the free ensemble (``plan_on="free"``).
Prints, per window and planner, the analysis-RMSE gain over random paths (mean and 95 % CI of the
paired differences over oceans × seeds), and the gain of planning on the window's forecast over
planning on the free ensemble (same planner, same seeds). Targets: the best planner ≥ 8 % below
random in every window after the first with a CI above zero; forecast better than free.

    python -m experiments.cycle_suite [--oceans 3] [--windows 4] [--seeds 0,1,2] [--planners info-greedy]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from auvplan.ocean.synth import SynthConfig
from auvplan.stats import mean_ci
from auvplan.steps import cycle, synth
from experiments.common import INFO_SCENARIO, MEMBERS, add_test_set_option, check_test_set, ocean_folder

FIRST_SEED = 110
LOOP_TEST_OCEANS = range(317, 323)  # the test set's loop oceans (docs/evaluation.md)


def loops(work: Path, ocean: int, windows: int, planners: list[str], seeds: list[int], plan_on: str, nature: str = "identical") -> list:
    folder = ocean_folder(work, ocean, nature)
    if not (folder / "truth.nc").exists():
        synth.run(folder, SynthConfig(seed=ocean, hours=120.0 * windows, nature=nature), overwrite=True)
    return cycle.run(folder, INFO_SCENARIO, work / f"ocean{ocean}-{plan_on}", cycles=windows, planners=planners, members=MEMBERS, seeds=seeds,
                     overwrite=True, plan_on=plan_on)


def gains(rows, strategy: str, window: int) -> dict[tuple[int, int], float]:
    """``{(ocean, seed): gain over random %}`` of ``strategy`` in ``window``."""
    random = {(r.ocean, r.seed): r.rmse_analysis for r in rows if r.strategy == "random" and r.cycle == window}
    return {(r.ocean, r.seed): 100 * (random[(r.ocean, r.seed)] - r.rmse_analysis) / random[(r.ocean, r.seed)]
            for r in rows if r.strategy == strategy and r.cycle == window}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, default=Path("results-cycle"))
    parser.add_argument("--oceans", type=int, default=3)
    parser.add_argument("--windows", type=int, default=4)
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--planners", nargs="+", default=["info-greedy"])
    parser.add_argument("--nature", choices=("identical", "fraternal"), default="identical", help="the truth (synth --nature)")
    add_test_set_option(parser)
    args = parser.parse_args()
    oceans = LOOP_TEST_OCEANS if args.test_set else range(FIRST_SEED, FIRST_SEED + args.oceans)
    check_test_set(parser, args, oceans, {"--oceans": args.oceans != 3})
    seeds = [int(s) for s in args.seeds.split(",")]
    found = {"forecast": [], "free": []}
    tic = time.perf_counter()
    for ocean in oceans:
        for plan_on in found:
            for row in loops(args.work, ocean, args.windows, args.planners, seeds, plan_on, args.nature):
                row.ocean = ocean
                found[plan_on].append(row)
        print(f"ocean {ocean} done ({time.perf_counter() - tic:.0f} s)", flush=True)
    print(f"\n{len(oceans)} oceans × {len(seeds)} seeds, lpf 32 members, Table 4's fleet (table4-info.yaml)")
    print("window  planner                          gain over random, %: mean ± 95 % CI     forecast − free, points")
    for window in range(args.windows):
        for strategy in args.planners:
            planned = gains(found["forecast"], strategy, window)
            free = gains(found["free"], strategy, window)
            gain, half = mean_ci(planned.values())
            diff, diff_half = mean_ci([planned[key] - free[key] for key in planned])
            print(f"{window + 1:>6}  {strategy:<32} {gain:+6.1f} ± {half:4.1f}   (per ocean: "
                  f"{', '.join(f'{np.mean([v for (o, _), v in planned.items() if o == ocean]):+.1f}' for ocean in sorted({o for o, _ in planned}))})"
                  f"   {diff:+5.1f} ± {diff_half:4.1f}")
    print(f"wall: {time.perf_counter() - tic:.0f} s")


if __name__ == "__main__":
    main()
