"""The training loop of Algorithm 1: play rounds of episodes, store them, learn from minibatches.

A round plays ``n_envs`` episodes at once in one vectorised environment; each AUV acts
ε-greedily on its own Q-values, carrying its recurrent state across the steps (centralised
training with one shared network, decentralised execution). The round's sequences go into
the replay; then ``minibatches_per_round`` minibatches are each used for ``batch_reuse``
gradient steps.
"""

from __future__ import annotations

import contextlib
import copy
import math
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass

import numpy as np
import torch

from auvplan.agents import dqn
from auvplan.agents.config import TrainConfig
from auvplan.agents.networks import QNetwork
from auvplan.agents.replay import SequenceBatch, SequenceReplay
from auvplan.env.fleet import SELF_FEATURES, FleetEnv
from auvplan.env.kinematics import N_ACTIONS


@dataclass
class EpisodeLog:
    """One row of train_log.csv."""

    episode: int
    fleet_reward: float
    mean_reward_per_auv: float
    epsilon: float
    loss: float
    wall_time: float


def resolve_device(name: str) -> torch.device:
    """``auto`` → CUDA when available, else CPU; ``cuda`` without a GPU is an error."""
    from auvplan.errors import ConfigError

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda: no CUDA device is available")
    if name not in ("cpu", "cuda"):
        raise ConfigError(f"--device must be auto, cpu or cuda, got '{name}'")
    return torch.device(name)


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` intra-op torch threads, then restore the previous number.

    A run's weights depend on the thread count (reductions split differently), so runs meant
    to be identical must use the same number.
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


class Trainer:
    """Online and target networks, optimiser, replay, counters and generators of one run."""

    def __init__(self, env: FleetEnv, config: TrainConfig, seed: int = 0, device: torch.device | str = "cpu"):
        self.env, self.config, self.device = env, config, torch.device(device)
        self.rng = np.random.default_rng(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            self.online = QNetwork(env.global_frames.shape[1:], len(SELF_FEATURES), N_ACTIONS, _network_dict(config)).to(self.device)
        self.target = copy.deepcopy(self.online)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.learning_rate)
        self.replay = SequenceReplay(config.replay_capacity, env.steps, seed=seed + 1)
        self.global_frames = torch.from_numpy(np.ascontiguousarray(env.global_frames)).to(self.device)
        self.env_seed = seed + 2
        self.episodes = self.updates = self.epsilon_counter = self.env_steps = 0
        self.wall_time = 0.0

    # -- acting ---------------------------------------------------------------------------
    def current_epsilon(self) -> float:
        cfg = self.config
        return dqn.epsilon(self.epsilon_counter, cfg.epsilon_initial, cfg.epsilon_final, cfg.epsilon_decay)

    def _tensor(self, array: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        return torch.as_tensor(array, dtype=dtype, device=self.device)

    @torch.no_grad()
    def play_round(self, n_episodes: int | None = None) -> tuple[list[float], list[float], dict[str, np.ndarray]]:
        """Play ``n_episodes`` (default ``n_envs``) episodes at once; return their fleet rewards,
        the ε of each step and the sequences."""
        cfg = self.config
        n_episodes = n_episodes or self.env.n_envs
        env = self.env if n_episodes == self.env.n_envs else self.env.resized(n_episodes)
        obs = env.reset(seed=self.env_seed + self.episodes)
        n = env.n_envs * env.n_auv
        features = self.online.encode_global(self.global_frames)  # [T, G]: weights are fixed during a round
        hidden = self.online.initial_hidden(n, self.device)
        record = _Recorder(env)
        epsilons, fleet = [], np.zeros(env.n_envs)
        done = False
        while not done:
            eps = self.current_epsilon()
            epsilons.append(eps)
            q, hidden = self.online.step(features, obs, hidden)
            greedy = q.argmax(dim=-1).cpu().numpy()
            explore = self.rng.random(n) < eps
            actions = np.where(explore, self.rng.integers(0, N_ACTIONS, n), greedy).reshape(env.n_envs, env.n_auv)
            obs, reward, done, _ = env.step(actions)
            record.step(actions, reward, done)
            fleet += reward.sum(axis=1)
            self.env_steps += env.n_envs
            if cfg.epsilon_per == "step":
                self.epsilon_counter += env.n_envs
        if cfg.epsilon_per == "episode":
            self.epsilon_counter += env.n_envs
        return fleet.tolist(), epsilons, record.sequences()

    # -- learning -------------------------------------------------------------------------
    def batch_tensors(self, batch: SequenceBatch) -> dict[str, torch.Tensor]:
        """Rebuild observations of a replay batch: local patches re-cut from the field, self states."""
        env = self.env
        local = np.empty(batch.pos.shape[:2] + (3, 5, 5, 5), np.float32)
        for frame in np.unique(batch.frames):
            where = batch.frames == frame
            local[where] = env.local_patches(batch.pos[where].astype(np.float64), int(frame))
        self_state = env.self_state(batch.pos.astype(np.float64), batch.heading, batch.pitch, batch.frames)
        return {
            "frames": self._tensor(batch.frames, torch.long),
            "local": self._tensor(local),
            "self": self._tensor(self_state),
            "actions": self._tensor(batch.actions, torch.long),
            "rewards": self._tensor(batch.rewards),
            "dones": self._tensor(batch.dones, torch.bool),
        }

    def learn(self) -> float:
        """Minibatch updates after a round; mean loss, or NaN while the replay warms up."""
        cfg = self.config
        if len(self.replay) < cfg.learning_starts:
            return math.nan
        losses = []
        for _ in range(cfg.minibatches_per_round):
            batch = self.batch_tensors(self.replay.sample(cfg.batch_size))
            for _ in range(cfg.batch_reuse):
                loss = dqn.td_loss(self.online, self.target, batch, self.global_frames, cfg.gamma, cfg.loss)
                self.optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if cfg.grad_clip is not None:
                    torch.nn.utils.clip_grad_norm_(self.online.parameters(), cfg.grad_clip)
                self.optimizer.step()
                self.updates += 1
                if cfg.polyak_tau is not None or self.updates % cfg.target_update_every == 0:
                    dqn.update_target(self.target, self.online, cfg.polyak_tau)
                losses.append(loss.item())
        return float(np.mean(losses))

    def train_round(self, n_episodes: int | None = None) -> list[EpisodeLog]:
        """One round: play, store, learn; the log rows of its episodes."""
        start = time.perf_counter()
        fleet, epsilons, sequences = self.play_round(n_episodes)
        self.replay.add(**sequences)
        loss = self.learn()
        self.wall_time += time.perf_counter() - start
        rows = [
            EpisodeLog(self.episodes + i + 1, reward, reward / self.env.n_auv, epsilons[0], loss, round(self.wall_time, 3))
            for i, reward in enumerate(fleet)
        ]
        self.episodes += len(fleet)
        return rows

    # -- state ----------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """Everything needed to continue exactly: weights, optimiser, replay, counters, generators."""
        return {
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.replay.state_dict(),
            "counters": {"episodes": self.episodes, "updates": self.updates, "epsilon_counter": self.epsilon_counter,
                         "env_steps": self.env_steps, "wall_time": self.wall_time},
            "epsilon": self.current_epsilon(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.replay.load_state_dict(state["replay"])
        counters = state["counters"]
        self.episodes, self.updates = int(counters["episodes"]), int(counters["updates"])
        self.epsilon_counter, self.env_steps = int(counters["epsilon_counter"]), int(counters["env_steps"])
        self.wall_time = float(counters["wall_time"])
        self.rng.bit_generator.state = state["rng"]


class _Recorder:
    """Collects one round's per-AUV sequences in replay layout."""

    def __init__(self, env: FleetEnv):
        self.env = env
        self.frames, self.pos, self.heading, self.pitch = [env.t], [env.pos.copy()], [env.heading.copy()], [env.pitch.copy()]
        self.actions, self.rewards, self.dones = [], [], []

    def step(self, actions, reward, done) -> None:
        env = self.env
        self.frames.append(env.t)
        self.pos.append(env.pos.copy())
        self.heading.append(env.heading.copy())
        self.pitch.append(env.pitch.copy())
        self.actions.append(actions)
        self.rewards.append(reward)
        self.dones.append(np.full(reward.shape, done))

    def sequences(self) -> dict[str, np.ndarray]:
        """``(n_envs · n_auv, T[+1], …)`` arrays, one row per AUV episode."""
        env = self.env
        n = env.n_envs * env.n_auv

        def rows(items):  # [T, E, A, ...] → [E·A, T, ...]
            stacked = np.stack(items, axis=0)
            return np.moveaxis(stacked, 0, 2).reshape((n, len(items)) + stacked.shape[3:])

        frames = np.broadcast_to(np.array(self.frames)[None], (n, len(self.frames)))
        return {
            "frames": frames, "pos": rows(self.pos), "heading": rows(self.heading), "pitch": rows(self.pitch),
            "actions": rows(self.actions), "rewards": rows(self.rewards), "dones": rows(self.dones),
        }


def _network_dict(config: TrainConfig) -> dict:
    return asdict(config.network)
