"""The vectorised adapters against one environment per fleet: env-steps per second.

Table 4's fleet (five AUVs, currents) on the demo field (the synthetic ocean of seed 0 at 1/6°:
32 layers × 31 × 31, 21 frames), random actions, one thread. In one process, env-steps per second
(one env-step: one fleet's joint move) of

- Stable-Baselines3's ``DummyVecEnv`` of 8 :class:`~auvplan.env.gymnasium.JointFleetEnv` against
  :class:`~auvplan.env.sb3.FleetVecEnv` of 64 environments (target: ≥ 20×);
- Gymnasium's ``SyncVectorEnv`` of 8 ``JointFleetEnv`` against :class:`~auvplan.env.vector.FleetVectorEnv` of 64;
- with ``--learn``, sb3-contrib's ``MaskablePPO`` collecting and learning through each SB3 environment
  (the same PPO settings; the network's work per sample is the same, so this ratio is smaller).

    python -m benchmarks.vecenv [--seconds 5] [--learn]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

SCENARIO = Path(__file__).parents[1] / "examples" / "scenarios" / "table4.yaml"


def demo_field():
    """The demo field (synth seed 0, prep with currents), in memory."""
    from auvplan.ocean.synth import SynthConfig
    from auvplan.steps import prep, synth

    with tempfile.TemporaryDirectory() as tmp:
        synth.run(Path(tmp) / "ocean", SynthConfig(seed=0))
        return prep.run([Path(tmp) / "ocean" / "forecast.nc"], Path(tmp) / "field.nc", currents=[Path(tmp) / "ocean" / "currents.nc"]).load()


def rate(step, n_envs: int, seconds: float) -> float:
    """Env-steps per second of ``step()`` (one call: ``n_envs`` env-steps) over about ``seconds``."""
    step()
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step()
        done += n_envs
    return done / (time.perf_counter() - start)


def stepping(vec, sample, n_envs: int, seconds: float, sb3: bool) -> float:
    """Env-steps/s of random actions through a vectorised environment (SB3's ``step`` or Gymnasium's)."""
    if sb3:
        vec.reset()
    else:
        vec.reset(seed=0)
    return rate(lambda: vec.step(sample()), n_envs, seconds)


def learning(vec, n_envs: int, seconds: float) -> float:
    """Env-steps/s of MaskablePPO's collection and updates (rollouts of 2 episodes per environment, 1 epoch)."""
    from sb3_contrib import MaskablePPO

    model = MaskablePPO("MultiInputPolicy", vec, n_steps=40, batch_size=320, n_epochs=1, seed=0)
    per_call = 40 * n_envs
    return rate(lambda: model.learn(per_call, reset_num_timesteps=False), per_call, seconds) if seconds else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="timing of each row")
    parser.add_argument("--learn", action="store_true", help="also MaskablePPO's learning throughput")
    args = parser.parse_args()
    import gymnasium
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from auvplan.env import JointFleetEnv, Scenario
    from auvplan.env.sb3 import FleetVecEnv
    from auvplan.env.vector import FleetVectorEnv

    torch.set_num_threads(1)
    field, scenario = demo_field(), Scenario.from_yaml(SCENARIO)
    rng = np.random.default_rng(0)
    small, large = 8, 64

    def sample(n):
        return lambda: rng.integers(0, 81, (n, scenario.n_auv))

    rows = []
    dummy = DummyVecEnv([lambda: JointFleetEnv(field, scenario)] * small)
    ours = FleetVecEnv(field, scenario, num_envs=large, seed=0)
    rows.append(("SB3 VecEnv", stepping(dummy, sample(small), small, args.seconds, True), stepping(ours, sample(large), large, args.seconds, True)))
    sync = gymnasium.vector.SyncVectorEnv([lambda: JointFleetEnv(field, scenario)] * small)
    vector = FleetVectorEnv(field, scenario, num_envs=large, seed=0)
    rows.append(("Gymnasium VectorEnv", stepping(sync, sample(small), small, args.seconds, False),
                 stepping(vector, sample(large), large, args.seconds, False)))
    if args.learn:
        rows.append(("MaskablePPO learn", learning(dummy, small, 2 * args.seconds), learning(ours, large, 2 * args.seconds)))
    print(f"Table 4 fleet ({scenario.n_auv} AUVs), field {tuple(field.temp.shape)}, torch threads 1")
    print(f"{'interface':<22} {'8 JointFleetEnv':>18} {'FleetEnv ×64':>14} {'ratio':>7}")
    for name, one, many in rows:
        print(f"{name:<22} {one:>14,.0f} /s {many:>11,.0f} /s {many / one:>6.1f}×")


if __name__ == "__main__":
    main()
