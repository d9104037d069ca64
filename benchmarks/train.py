"""Benchmark of issue #4: training speed of each core at demo and paper size, against the
straightforward update (global encoder on every step of every sequence) in the same run.

Demo size: the default synthetic ocean (1/6°: 3 × 32 × 31 × 31 global input) with
examples/train/demo.yaml's widths; paper size: 0.1° (3 × 32 × 51 × 51) with
examples/train/paper.yaml's widths. Both with the Table-4 fleet (5 AUVs), minibatch 64 sequences
× 20 steps. At paper size the straightforward update of a full minibatch needs ~20 GiB of
activations, more than this machine has free, so it is timed on 4 sequences and scaled ×16
(its cost is linear in the batch); the line says so.

    .venv/bin/python benchmarks/train.py [--device cpu|cuda] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd
import torch

from auvplan.agents import dqn
from auvplan.agents.config import CORES, load_train_config
from auvplan.agents.trainer import Trainer
from auvplan.env import FleetEnv, Scenario
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from auvplan.ocean.synth import SynthConfig, simulate

ROOT = Path(__file__).parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "table4.yaml"


def field_at(resolution: float):
    ocean = simulate(SynthConfig(resolution=resolution, members=1))
    temp = ocean.forecast.temp
    return build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))


def timed(fn, repeats: int, device) -> float:
    """Best wall seconds of ``repeats`` calls after one warm-up."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        if device.type == "cuda":
            torch.cuda.synchronize()
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize()
        best = min(best, time.perf_counter() - start)
    return best


def measure(label: str, field, config_path: Path, device, repeats: int, naive_sequences: int | None) -> None:
    scenario = Scenario.from_yaml(SCENARIO)
    for core in CORES:
        config = load_train_config(config_path).with_overrides(agent=core)
        config = replace(config, learning_starts=config.batch_size)
        trainer = Trainer(FleetEnv(field, scenario, n_envs=config.n_envs), config, seed=0, device=device)
        while len(trainer.replay) < config.batch_size:
            trainer.replay.add(**trainer.play_round()[2])
        batch = trainer.batch_tensors(trainer.replay.sample(config.batch_size))

        def update(sub=batch, dedup=True, trainer=trainer, config=config):
            loss = dqn.td_loss(trainer.online, trainer.target, sub, trainer.global_frames, config.gamma, config.loss, dedup)
            trainer.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            trainer.optimizer.step()

        fast = timed(update, repeats, device)
        if naive_sequences is None:
            naive, note = timed(lambda: update(dedup=False), repeats, device), ""
        else:
            small = {k: v[:naive_sequences] for k, v in batch.items()}
            naive = timed(lambda small=small: update(small, dedup=False), repeats, device) * config.batch_size / naive_sequences
            note = f" (timed on {naive_sequences} sequences, ×{config.batch_size // naive_sequences})"
        play = timed(trainer.play_round, 1, device)
        steps = config.n_envs * trainer.env.steps
        print(
            f"{label:5s} {core:4s}: {1 / fast:6.2f} updates/s ({fast * 1000:7.1f} ms) · straightforward {naive * 1000:9.1f} ms{note} "
            f"→ {naive / fast:5.1f}× · acting {steps / play:7.0f} env-steps/s ({config.n_envs} envs × {scenario.n_auv} AUVs)"
        )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"device: {device}{' (' + torch.cuda.get_device_name() + ')' if device.type == 'cuda' else ''}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads; minibatch 64 sequences × 20 steps = 1280 TD terms")
    measure("demo", field_at(1 / 6), ROOT / "examples" / "train" / "demo.yaml", device, args.repeats, None)
    measure("paper", field_at(0.1), ROOT / "examples" / "train" / "paper.yaml", device, args.repeats, 4 if device.type == "cpu" else None)


if __name__ == "__main__":
    main()
