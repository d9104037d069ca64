"""One GE-D3QN update (and each other core's) at demo and paper size,
today's float32 form against the fast forms, in the same run.

- ``fp32 (old)``: float32, contiguous NCDHW tensors, the target network re-encoding the 21
  frames every update (the update before issue #12);
- ``fp32 fast``: channels-last 3-D tensors, the target's frame encodings cached between target
  copies, fused Adam (the same numbers up to rounding, the layout and the work differ);
- ``bf16 fast``: the same under bfloat16 autocast (``precision: bfloat16``; AMX / AVX-512-BF16
  on CPU), the loss and the optimiser in float32.

Demo size: the default synthetic ocean (1/6°: 3 × 32 × 31 × 31 global input) with
examples/train/demo.yaml's widths; paper size: 0.1° (3 × 32 × 51 × 51) with
examples/train/paper.yaml's widths. Both with the Table-4 fleet (5 AUVs), minibatch 64 sequences
× 20 steps, Adam. The variants are timed interleaved (best of ``--repeats``), so load from
other jobs hits them alike; acting is one round of 8 episodes with the trainer's network.

    .venv/bin/python -m benchmarks.train [--device cpu|cuda] [--repeats 3] [--cores gru,lstm,rnn,none] [--sizes demo,paper]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd
import torch

from auvplan.agents import dqn
from auvplan.agents.config import load_train_config
from auvplan.agents.cores import CORES
from auvplan.agents.trainer import Trainer
from auvplan.env import FleetEnv, Scenario
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from auvplan.ocean.synth import SynthConfig, simulate

ROOT = Path(__file__).parents[1]
SCENARIO = ROOT / "examples" / "scenarios" / "table4.yaml"
SIZES = {"demo": (1 / 6, "demo.yaml"), "paper": (0.1, "paper.yaml")}


def field_at(resolution: float):
    ocean = simulate(SynthConfig(resolution=resolution, members=1))
    temp = ocean.forecast.temp
    return build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))


def seconds(fn, device) -> float:
    if device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    fn()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return time.perf_counter() - start


def old_update(trainer: Trainer, batch: dict):
    """The float32 update as it was: contiguous tensors, the target encoding every frame each time, Adam unfused."""
    online = trainer.online.to(memory_format=torch.contiguous_format)
    optimizer = torch.optim.Adam(online.parameters(), lr=trainer.config.learning_rate, fused=False)
    target = trainer.target.to(memory_format=torch.contiguous_format)
    frames = trainer.global_frames.contiguous()
    cfg = trainer.config

    def update():
        loss = dqn.td_loss(online, target, batch, frames, dqn.Objective(cfg.gamma, cfg.loss))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(online.parameters(), cfg.grad_clip)
        optimizer.step()

    return update


def bf16_supported(device) -> bool:
    """Whether this device runs bfloat16 updates (on a CPU: AMX or AVX-512-BF16); without, the bf16 row is left out."""
    return device.type == "cuda" or bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())


def measure(label: str, field, config_path: Path, device, repeats: int, cores: list[str]) -> None:
    scenario = Scenario.from_yaml(SCENARIO)
    for core in cores:
        base = replace(load_train_config(config_path).with_overrides(agent=core), learning_starts=64, batch_size=64, target_update_every=10**6)
        precisions = (("fp32 (old)", "float32"), ("fp32 fast", "float32")) + ((("bf16 fast", "bfloat16"),) if bf16_supported(device) else ())
        variants = {name: Trainer(FleetEnv(field, scenario, n_envs=base.n_envs), replace(base, precision=precision), seed=0, device=device)
                    for name, precision in precisions}
        first = variants["fp32 (old)"]
        while len(first.replay) < base.batch_size:
            first.replay.add(**first.play_round()[2])
        batch = first.batch_tensors(first.replay.sample(base.batch_size))
        updates = {name: (old_update(t, batch) if name == "fp32 (old)" else (lambda t=t, b=batch: t.update(b))) for name, t in variants.items()}
        best = dict.fromkeys(updates, float("inf"))
        for fn in updates.values():
            fn()  # warm-up
        for _ in range(repeats):
            for name, fn in updates.items():
                best[name] = min(best[name], seconds(fn, device))
        play = seconds(variants[precisions[-1][0]].play_round, device)
        steps = base.n_envs * first.env.steps
        old = best["fp32 (old)"]
        cells = " · ".join(f"{name} {ms * 1000:7.1f} ms ({old / ms:4.2f}×)" for name, ms in best.items())
        print(f"{label:5s} {core:4s}: {cells} · acting {steps / play:6.0f} env-steps/s ({base.n_envs} envs × {scenario.n_auv} AUVs)", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cores", default=",".join(CORES))
    parser.add_argument("--sizes", default="demo,paper")
    args = parser.parse_args()
    device = torch.device(args.device)
    print(f"device: {device}{' (' + torch.cuda.get_device_name() + ')' if device.type == 'cuda' else ''}, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads, bf16 {'supported' if torch.ops.mkldnn._is_mkldnn_bf16_supported() else 'not supported'}; "
          "minibatch 64 sequences × 20 steps = 1280 TD terms; ratios against fp32 (old)")
    for size in args.sizes.split(","):
        resolution, config = SIZES[size]
        measure(size, field_at(resolution), ROOT / "examples" / "train" / config, device, args.repeats, args.cores.split(","))


if __name__ == "__main__":
    main()
