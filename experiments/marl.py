"""TorchRL's MAPPO and IQL on Table 4's fleet, through the PettingZoo adapter's small observation.

A documented example as much as an experiment: TorchRL's ``PettingZooWrapper`` over
``auvplan.env.pettingzoo.parallel_env(..., observation="local")`` (each AUV observes the frame index,
its 5 × 5 × 5 patch and its self state: 383 numbers, against 92,639 with the field per agent), the
field held once in :class:`~auvplan.agents.encoders.FleetEncoder` (GE-D3QN's global and local CNNs,
the weights shared by the AUVs), and TorchRL's own losses:

- **MAPPO**: a masked categorical actor on each AUV's features, a centralised critic (each AUV's
  features with the fleet's mean), ``ClipPPOLoss`` with GAE;
- **IQL**: independent Q-learners sharing one network, masked ε-greedy exploration, ``DQNLoss``
  (double DQN, soft target updates) on a replay of ``--buffer`` transitions.

Each trains for ``--minutes`` of wall time on one thread, then plays one episode greedily (Table 4 has
no start jitter: one episode is the policy's deterministic fleet reward) and prints the fleet reward,
the frames trained, the env-steps/s of collection and the peak memory (max RSS) of the process.
With ``--rmse`` the greedy paths are also assimilated (lpf, 32 members) beside random and greedy paths.

Needs torchrl (a venv of its own: ``pip install "torch==2.13.0" torchrl`` then ``pip install -e '.[marl]'``;
run it from the repository root, as below)::

    python -m experiments.marl --algorithm mappo --minutes 4
    python -m experiments.marl --algorithm iql --minutes 4 --buffer 20000
"""

from __future__ import annotations

import argparse
import resource
import time
from pathlib import Path

import numpy as np

from experiments.common import SCENARIO, demo_field

GROUP = "auv"  # TorchRL groups the agents auv_0 … auv_4 by their name's prefix
NETWORK = {"global_channels": [4, 8, 16], "global_pool": [[1, 2, 2], [2, 2, 2], [2, 2, 2]], "global_features": 64,
           "local_channels": [8, 16], "local_features": 32}  # examples/train/cpu.yaml's widths


def keys(*names: str) -> list[tuple[str, ...]]:
    """The nested TorchRL keys of the adapter's observation entries."""
    return [(GROUP, "observation", "observation", name) for name in names]


def make_env(field, scenario, seed: int):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    from auvplan.env.pettingzoo import parallel_env

    return PettingZooWrapper(parallel_env(field, scenario, seed=seed, observation="local"), categorical_actions=True, return_state=False)


def heads(global_frames, outputs: int, centralised: bool = False):
    """A :class:`FleetEncoder` and an MLP per AUV (``(B, n_auv, outputs)``); ``centralised``: each AUV's features with the
    fleet's mean (the critic's global view)."""
    import torch
    from torch import nn

    from auvplan.agents.encoders import FleetEncoder

    class Head(nn.Module):
        def __init__(self):
            super().__init__()
            self.encoder = FleetEncoder(global_frames, NETWORK)
            width = self.encoder.features * (2 if centralised else 1)
            self.mlp = nn.Sequential(nn.Linear(width, 128), nn.ReLU(), nn.Linear(128, outputs))

        def forward(self, frame, local, self_state):
            features = self.encoder(frame, local, self_state)  # [..., n_auv, F]
            if centralised:
                features = torch.cat([features, features.mean(dim=-2, keepdim=True).expand_as(features)], dim=-1)
            return self.mlp(features)

    return Head()


def train_mappo(env, global_frames, minutes: float, seed: int):
    """MAPPO for ``minutes``; returns (the greedy policy module, frames collected)."""
    import torch
    from tensordict.nn import TensorDictModule
    from torchrl.collectors import SyncDataCollector
    from torchrl.data import LazyTensorStorage, ReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
    from torchrl.modules import MaskedCategorical, ProbabilisticActor
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    torch.manual_seed(seed)
    inputs = keys("frame", "local", "self")
    actor = ProbabilisticActor(
        TensorDictModule(heads(global_frames, 81), in_keys=inputs, out_keys=[(GROUP, "logits")]),
        in_keys={"logits": (GROUP, "logits"), "mask": (GROUP, "action_mask")}, out_keys=[(GROUP, "action")],
        distribution_class=MaskedCategorical, return_log_prob=True, log_prob_key=(GROUP, "action_log_prob"),
    )
    critic = TensorDictModule(heads(global_frames, 1, centralised=True), in_keys=inputs, out_keys=[(GROUP, "state_value")])
    loss = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01, normalize_advantage=True)
    loss.set_keys(reward=(GROUP, "reward"), action=(GROUP, "action"), value=(GROUP, "state_value"), done=(GROUP, "done"),
                  terminated=(GROUP, "terminated"), sample_log_prob=(GROUP, "action_log_prob"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.9, lmbda=0.95, deactivate_vmap=True)  # the encoder gathers frames (no vmap)
    optimiser = torch.optim.Adam(loss.parameters(), lr=5e-4)
    frames_per_batch = 400  # 20 episodes
    collector = SyncDataCollector(env, actor, frames_per_batch=frames_per_batch, total_frames=-1)
    buffer = ReplayBuffer(storage=LazyTensorStorage(frames_per_batch), sampler=SamplerWithoutReplacement(), batch_size=100)
    frames, deadline = 0, time.perf_counter() + 60 * minutes
    for batch in collector:
        with torch.no_grad():
            loss.value_estimator(batch, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
        buffer.extend(batch.reshape(-1))
        for _ in range(4):  # epochs
            for _ in range(frames_per_batch // 100):
                parts = loss(buffer.sample())
                total = parts["loss_objective"] + parts["loss_critic"] + parts["loss_entropy"]
                optimiser.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 1.0)
                optimiser.step()
        collector.update_policy_weights_()
        frames += batch.numel()
        if time.perf_counter() > deadline:
            break
    collector.shutdown()
    return actor, frames


def train_iql(env, global_frames, minutes: float, seed: int, capacity: int):
    """IQL for ``minutes``; returns (the greedy policy module, frames collected)."""
    import torch
    from tensordict.nn import TensorDictModule, TensorDictSequential
    from torchrl.collectors import SyncDataCollector
    from torchrl.data import LazyTensorStorage, ReplayBuffer
    from torchrl.modules import EGreedyModule, QValueModule
    from torchrl.objectives import DQNLoss, SoftUpdate, ValueEstimators

    torch.manual_seed(seed)
    q = TensorDictSequential(
        TensorDictModule(heads(global_frames, 81), in_keys=keys("frame", "local", "self"), out_keys=[(GROUP, "action_value")]),
        QValueModule(action_space="categorical", action_value_key=(GROUP, "action_value"), action_mask_key=(GROUP, "action_mask"),
                     out_keys=[(GROUP, "action"), (GROUP, "action_value"), (GROUP, "chosen_action_value")]),
    )
    explore = TensorDictSequential(q, EGreedyModule(env.full_action_spec[GROUP, "action"], eps_init=1.0, eps_end=0.05,
                                                    annealing_num_steps=20_000, action_key=(GROUP, "action"),
                                                    action_mask_key=(GROUP, "action_mask")))
    loss = DQNLoss(q, delay_value=True, double_dqn=True, action_space=env.full_action_spec[GROUP, "action"])
    loss.set_keys(action_value=(GROUP, "action_value"), value=(GROUP, "chosen_action_value"), reward=(GROUP, "reward"),
                  done=(GROUP, "done"), terminated=(GROUP, "terminated"), action=(GROUP, "action"))
    loss.make_value_estimator(ValueEstimators.TD0, gamma=0.9)
    target = SoftUpdate(loss, eps=0.99)
    optimiser = torch.optim.Adam(loss.parameters(), lr=5e-4)
    frames_per_batch = 100
    collector = SyncDataCollector(env, explore, frames_per_batch=frames_per_batch, total_frames=-1)
    buffer = ReplayBuffer(storage=LazyTensorStorage(capacity), batch_size=64)
    frames, deadline = 0, time.perf_counter() + 60 * minutes
    for batch in collector:
        buffer.extend(batch.reshape(-1))
        frames += batch.numel()
        explore[-1].step(batch.numel())
        if len(buffer) >= 500:
            for _ in range(25):
                value = loss(buffer.sample())["loss"]
                optimiser.zero_grad()
                value.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
                optimiser.step()
                target.step()
        collector.update_policy_weights_()
        if time.perf_counter() > deadline:
            break
    collector.shutdown()
    return q, frames


def transition_bytes(env, policy) -> int:
    """Bytes of one stored transition of the fleet (observation, action, reward, next observation …), as a replay holds it."""
    import torch

    with torch.no_grad():
        step = env.rollout(1, policy)[0]
    return sum(value.numel() * value.element_size() for value in step.values(True, True))


def greedy_episode(env, policy) -> tuple[float, list[np.ndarray]]:
    """The fleet reward of one greedy episode and its actions ``(n_auv,)`` per step."""
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        rollout = env.rollout(100, policy, break_when_any_done=True)
    return float(rollout["next", GROUP, "reward"].sum()), [a.numpy() for a in rollout[GROUP, "action"]]


def collection_rate(env, policy, seconds: float = 10.0) -> float:
    """Env-steps per second of TorchRL's rollout of ``policy`` through the wrapper."""
    import torch

    steps, start = 0, time.perf_counter()
    with torch.no_grad():
        while time.perf_counter() - start < seconds:
            steps += env.rollout(20, policy).numel()
    return steps / (time.perf_counter() - start)


def rmse(field, scenario, ocean: Path, name: str, actions: list[np.ndarray]) -> dict[str, float]:
    """Analysis RMSE (lpf, 32 members) of the greedy paths ``actions``, of random and of greedy paths, one assimilation."""
    import xarray as xr

    import auvplan
    from auvplan.planners import BASELINES

    class Replay:  # the trained policy's greedy episode as a planner: its actions, step after step
        sampling = None

        def __init__(self, seed: int = 0):
            self.name, self.t = name, 0

        def reset(self, env):
            self.t = 0

        def act(self, env, obs):
            self.t += 1
            return actions[self.t - 1][None]

    BASELINES[name] = Replay
    truth, prior = xr.open_dataset(ocean / "truth.nc").load(), xr.open_dataset(ocean / "ensemble.nc").load()
    planners = ("random", name, "greedy")
    paths = [auvplan.plan(field, scenario, planner=p, truth=truth) for p in planners]
    analysis = auvplan.assimilate(prior, paths[0], truth, compare=paths[1:])
    import json

    from auvplan.contracts import scored_paths

    return {planner: record.score for planner, record in zip(planners, scored_paths(json.loads(analysis.attrs["compare"]), "analysis"))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algorithm", choices=("mappo", "iql"), required=True)
    parser.add_argument("--minutes", type=float, default=4.0, help="wall-clock training budget")
    parser.add_argument("--buffer", type=int, default=20_000, help="IQL's replay capacity (transitions of the fleet)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rmse", action="store_true", help="also assimilate the greedy paths (a few minutes)")
    parser.add_argument("--ocean", type=Path, help="an ocean folder of auvplan synth and its field.nc beside it (default: made anew)")
    args = parser.parse_args()
    import torch

    from auvplan.env import Scenario

    torch.set_num_threads(1)
    if args.ocean is None:
        field, ocean = demo_field()
    else:
        from auvplan.loaders import load_field

        field, ocean = load_field(args.ocean.parent / "field.nc"), args.ocean
    scenario = Scenario.from_yaml(SCENARIO)
    env = make_env(field, scenario, args.seed)
    frames_field = env._env.fleet.global_frames
    start = time.perf_counter()
    if args.algorithm == "mappo":
        policy, frames = train_mappo(env, frames_field, args.minutes, args.seed)
    else:
        policy, frames = train_iql(env, frames_field, args.minutes, args.seed, args.buffer)
    wall = time.perf_counter() - start
    reward, actions = greedy_episode(env, policy)
    rate = collection_rate(env, policy)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**10
    size = transition_bytes(env, policy)
    print(f"{args.algorithm}: {frames} frames ({frames // scenario_steps(env)} episodes) in {wall / 60:.1f} min; "
          f"greedy fleet reward {reward:.1f}; collection {rate:.0f} env-steps/s; peak memory {peak:.0f} MiB; "
          f"one transition {size / 2**10:.1f} KiB (a replay of 1,000,000: {size * 1e6 / 2**30:.1f} GiB)")
    if args.rmse:
        for paths, value in rmse(field, scenario, ocean, args.algorithm, actions).items():
            print(f"  analysis RMSE {paths}: {value:.4f} °C")


def scenario_steps(env) -> int:
    return env._env.fleet.steps


if __name__ == "__main__":
    main()
