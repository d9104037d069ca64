"""Time to plan 5 AUVs × 21 steps with the paper-size GE-D3QN network.

A paper-size field (3 × 32 × 51 × 51 global input, 0.1°) from the synthetic ocean, the
Table-4 fleet, an (untrained) paper-size GE-D3QN checkpoint written and loaded as
``auvplan plan`` does. Prints the best of several rollouts: the whole rollout (network and
environment) and the network's share. The paper reports 0.85 s on an RTX 3070.

    .venv/bin/python benchmarks/plan.py

Target: ≤ 0.25 s on this CPU.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import torch

from auvplan.agents import checkpoint
from auvplan.agents.config import load_train_config
from auvplan.agents.trainer import Trainer
from auvplan.env import FleetEnv, Scenario
from auvplan.planners import rollout
from auvplan.planners.learned import LearnedPlanner
from benchmarks.train import ROOT, SCENARIO, field_at


def main() -> None:
    field = field_at(0.1)
    scenario = Scenario.from_yaml(SCENARIO)
    env = FleetEnv(field, scenario)
    trainer = Trainer(env, load_train_config(ROOT / "examples" / "train" / "paper.yaml"), seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "checkpoint.pt"
        checkpoint.save(path, {"model_kwargs": trainer.online.kwargs, "trainer": trainer.state_dict(), "n_auv": scenario.n_auv, "agent": "GE-D3QN"})
        planner = LearnedPlanner(path, env)
        rollout(env, planner)  # warm-up
        best_total, best_net = float("inf"), float("inf")
        for _ in range(5):
            start = time.perf_counter()
            result = rollout(env, planner)
            best_total = min(best_total, time.perf_counter() - start)
            best_net = min(best_net, result.compute_seconds)
    params = sum(p.numel() for p in planner.net.parameters())
    print(f"GE-D3QN paper size ({params / 1e6:.1f} M parameters), 5 AUVs × 21 steps on {torch.get_num_threads()} CPU threads: "
          f"{best_total:.3f} s per plan (network {best_net:.3f} s)  (target ≤ 0.25 s; paper: 0.85 s on an RTX 3070)")


if __name__ == "__main__":
    main()
