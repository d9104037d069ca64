"""How the information reward is composed, for info-greedy (and greedy on the same reward): a tuning figure.

On oceans the evaluation suite does not use (synth seeds 201–203 by default), Table 4's fleet, lpf
with 32 members: the analysis-RMSE gain over the mean of 3 random path sets of info-greedy when
the scenario's rewards block is Eq. 9's (``(1 + r_cur)`` on the sampling term, ``k_collab`` 0.01),
without the current factor, without the distance term of ``r_collab``, or without both. The
planner is told to use the scenario's composition here (``information_only`` is bypassed), so the
rows compare the compositions themselves.

    python -m experiments.composition [--seeds 201 202 203]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

import auvplan
from auvplan.contracts import scored_paths
from auvplan.env import Scenario
from auvplan.planners import info_greedy
from experiments.common import INFO_SCENARIO, MEMBERS

BASE = Scenario.from_yaml(INFO_SCENARIO)
EQ9 = replace(BASE.rewards, current_factor=True, k_collab=0.01)
VARIANTS = {
    "Eq. 9 (current factor, k_collab 0.01)": EQ9,
    "no current factor": replace(EQ9, current_factor=False),
    "no distance term (k_collab 0)": replace(EQ9, k_collab=0.0),
    "neither": replace(EQ9, current_factor=False, k_collab=0.0),
}


def gains(seed: int) -> dict[str, float]:
    """``{composition: gain over random %}`` of info-greedy on ocean ``seed``."""
    ocean = auvplan.synth(seed=seed)
    field = auvplan.prepare(ocean["forecast"], ocean["currents"], ocean["ensemble"])
    sets = [auvplan.plan(field, BASE, planner="random", seed=s, truth=ocean["truth"]) for s in range(3)]
    for rewards in VARIANTS.values():
        scored_as_is = lambda cfg, rewards=rewards: rewards  # noqa: E731 - the scenario's own composition
        original, info_greedy.information_only = info_greedy.information_only, scored_as_is
        try:
            sets.append(auvplan.plan(field, replace(BASE, rewards=rewards), planner="info-greedy", truth=ocean["truth"]))
        finally:
            info_greedy.information_only = original
    analysis = auvplan.assimilate(ocean["ensemble"], sets[0], truth=ocean["truth"], members=MEMBERS, compare=sets[1:])
    scores = [record.score for record in scored_paths(json.loads(analysis.attrs["compare"]), "analysis")]
    random = float(np.mean(scores[:3]))
    return {name: 100 * (random - score) / random for name, score in zip(VARIANTS, scores[3:])}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[201, 202, 203])
    seeds = parser.parse_args().seeds
    tic, table = time.perf_counter(), {}
    for seed in seeds:
        table[seed] = gains(seed)
        print(f"ocean {seed}: " + ", ".join(f"{k} {v:+.1f} %" for k, v in table[seed].items()) + f" ({time.perf_counter() - tic:.0f} s)",
              flush=True)
    print("\n| composition | " + " | ".join(f"ocean {s}" for s in seeds) + " | mean |\n|---|" + "---|" * (len(seeds) + 1))
    for name in VARIANTS:
        values = [table[s][name] for s in seeds]
        print(f"| {name} | " + " | ".join(f"{v:+.1f} %" for v in values) + f" | {np.mean(values):+.1f} % |")


if __name__ == "__main__":
    main()
