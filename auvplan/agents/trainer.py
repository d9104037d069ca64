"""The training loop of Algorithm 1: play rounds of episodes, store them, learn from minibatches.

A round plays ``n_envs`` episodes at once in one vectorised environment; each AUV acts
ε-greedily on its own Q-values, carrying its recurrent state across the steps (centralised
training with one shared network, decentralised execution). The round's sequences go into
the replay; then the round's minibatches (``update_every`` environment steps each, or
``minibatches_per_round``) are each used for ``batch_reuse`` gradient steps. With
``eval_every`` the policy is also played at ε = 0 (:meth:`Trainer.evaluate`).

Updates run on channels-last 3-D tensors (the same numbers, ~2× faster 3-D convolutions on
CPU), the global encoder's first convolution on the field's layer stacks (made once, see
:func:`auvplan.agents.networks.layer_stacks`), and, with ``precision: bfloat16``, under
bfloat16 autocast. The target network's frame encodings are kept until its next copy, its
Q-values of a minibatch over the minibatch's ``batch_reuse`` steps, and the online network's
frame encodings from an evaluation to the next round's play.

The loop's phases (``env``: environment steps, resets and masks; ``act``: network calls and
choices while playing; ``replay``: recording, storing, sampling and rebuilding batches;
``update``; ``eval``: the ε = 0 rounds; ``io``: logs and checkpoints, timed by
:mod:`auvplan.agents.runs`) are timed when :attr:`Trainer.clock` is set (benchmarks/throughput.py);
off, each costs one attribute test.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass

import numpy as np
import torch

from auvplan.agents import dqn
from auvplan.agents.config import TrainConfig
from auvplan.agents.networks import QNetwork, layer_stacks
from auvplan.agents.replay import SequenceBatch, SequenceReplay
from auvplan.env.fleet import FleetEnv
from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.observation import SELF_FEATURES


@dataclass
class EpisodeLog:
    """One row of train_log.csv."""

    episode: int
    fleet_reward: float
    mean_reward_per_auv: float
    epsilon: float
    loss: float
    wall_time: float
    gradient_steps: int
    eval_reward: float  # mean fleet reward of the ε = 0 evaluation after this episode's round, NaN when none ran


def bf16_supported(device: torch.device) -> bool:
    """Whether ``device`` runs bfloat16 fast (AVX-512-BF16/AMX on a CPU, a bf16 GPU)."""
    if device.type == "cuda":
        return torch.cuda.is_bf16_supported()
    return torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported()


def resolve_precision(precision: str, device: torch.device) -> str:
    """The precision the updates run in: ``auto`` is bfloat16 where the device runs it fast, else float32;
    ``bfloat16`` on a device without it is refused (a one-line :class:`ConfigError`)."""
    from auvplan.errors import ConfigError

    if precision == "auto":
        return "bfloat16" if bf16_supported(device) else "float32"
    if precision == "bfloat16" and not bf16_supported(device):
        raise ConfigError(f"precision: bfloat16 is not supported on this {device.type.upper()} (no AVX-512-BF16/AMX or bf16 GPU); "
                          "use float32 or auto")
    return precision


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


def free_cores() -> tuple[int, float]:
    """The cores this process may run on (``os.sched_getaffinity``, else ``os.cpu_count``) and the 1-minute load average
    (runnable processes; ``os.getloadavg``, 0 where the system has none)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):
        load = 0.0
    return cores, load


def auto_threads(cores: int, load: float) -> int:
    """Intra-op torch threads for a training on ``cores`` cores at 1-minute load ``load``: 1 on 2 cores or fewer, else the
    cores the load leaves free (at least 1).

    Torch's intra-op threads wait for each other at every operation, so a thread that waits for a core stalls the
    others: beside other busy processes two threads on 2 cores trained several times slower than one
    (docs/training.md, "Threads").
    """
    if cores <= 2:
        return 1
    return max(1, min(cores, math.floor(cores - load + 0.5)))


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


_OFF = contextlib.nullcontext()


class Trainer:
    """Online and target networks, optimiser, replay, counters and generators of one run.

    Attributes
    ----------
    clock
        None (the default: phases untimed), or an object whose ``phase(name)`` returns a context manager
        timing the block as phase ``name`` (see the module docstring); set on the class or an instance.
    """

    clock = None

    def __init__(self, env: FleetEnv, config: TrainConfig, seed: int = 0, device: torch.device | str = "cpu"):
        self.env, self.config, self.device = env, config, torch.device(device)
        self.precision = resolve_precision(config.precision, self.device)
        self.rng = np.random.default_rng(seed)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            net = QNetwork(env.global_frames.shape[1:], len(SELF_FEATURES), N_ACTIONS, _network_dict(config))
        self.online = net.to(self.device, memory_format=torch.channels_last_3d)
        self.target = copy.deepcopy(self.online)
        # fused: one kernel over all parameters per step instead of a dozen elementwise passes (−15 ms per paper-size update)
        self.optimizer = torch.optim.Adam(self.online.parameters(), lr=config.learning_rate, fused=True)
        self.replay = SequenceReplay(config.replay_capacity, env.steps, seed=seed + 1)
        # the field's frames as the global encoder's first convolution reads them (networks.layer_stacks), made once
        self.global_frames = layer_stacks(torch.from_numpy(np.ascontiguousarray(env.global_frames)).to(self.device))
        self.env_seed = seed + 2
        self.episodes = self.updates = self.epsilon_counter = self.env_steps = 0
        self.wall_time = 0.0
        self.best_eval = -math.inf
        self._target_features = None  # the target network's encodings of all frames, until its next update
        self._target_q = None  # (batch, the target network's Q-values of it), until the next batch or target update
        self._online_features = None  # (updates, the online network's encodings of all frames) for acting

    def phase(self, name: str) -> contextlib.AbstractContextManager:
        """A context timing its block as phase ``name`` on :attr:`clock`; a shared no-op when the clock is off."""
        return _OFF if self.clock is None else self.clock.phase(name)

    # -- acting ---------------------------------------------------------------------------
    def current_epsilon(self) -> float:
        cfg = self.config
        return dqn.epsilon(self.epsilon_counter, cfg.epsilon_initial, cfg.epsilon_final, cfg.epsilon_decay)

    def _tensor(self, array: np.ndarray, dtype=torch.float32) -> torch.Tensor:
        return torch.as_tensor(array, dtype=dtype, device=self.device)

    @torch.no_grad()
    def play_round(self, n_episodes: int | None = None) -> tuple[list[float], list[float], dict[str, np.ndarray]]:
        """Play ``n_episodes`` (default ``n_envs``) ε-greedy episodes at once; return their fleet
        rewards, the ε of each step and the sequences."""
        cfg = self.config
        n_episodes = n_episodes or self.env.n_envs
        env = self.env if n_episodes == self.env.n_envs else self.env.resized(n_episodes)
        epsilons = []

        def choose(q: torch.Tensor, mask: np.ndarray | None) -> np.ndarray:
            eps = self.current_epsilon()
            epsilons.append(eps)
            n = q.shape[0]
            explore = self.rng.random(n) < eps
            if mask is None:
                random = self.rng.integers(0, N_ACTIONS, n)
            else:  # uniform over the allowed actions
                random = (self.rng.random((n, N_ACTIONS)) * mask.reshape(n, N_ACTIONS)).argmax(axis=-1)
            if cfg.guided_exploration > 0:
                guided = explore & (self.rng.random(n) < cfg.guided_exploration)
                if guided.any():  # the myopic greedy of the training reward, AUVs in turn, among the allowed actions
                    preview = env.candidate_rewards(sequential=True).reshape(n, N_ACTIONS)
                    if mask is not None:
                        preview = np.where(mask.reshape(n, N_ACTIONS), preview, -np.inf)
                    random = np.where(guided, preview.argmax(axis=-1), random)
            self.env_steps += env.n_envs
            if cfg.epsilon_per == "step":
                self.epsilon_counter += env.n_envs
            return np.where(explore, random, greedy_actions(q, mask))

        fleet, record = self._play(env, self.env_seed + self.episodes, choose, record=True)
        if cfg.epsilon_per == "episode":
            self.epsilon_counter += env.n_envs
        with self.phase("replay"):
            sequences = record.sequences()
        return fleet.tolist(), epsilons, sequences

    @torch.no_grad()
    def evaluate(self) -> float:
        """Mean fleet reward of ``eval_episodes`` played at ε = 0 (the planner's rollout); no state changes."""
        with self.phase("eval"):
            env = self.env.resized(self.config.eval_episodes)
            return float(self._play(env, 0, greedy_actions)[0].mean())

    def _acting_features(self) -> torch.Tensor:
        """The online network's encodings of all frames, kept from the evaluation to the next round's play (the weights
        change only in :meth:`update` and :meth:`load_state_dict`)."""
        if self._online_features is None or self._online_features[0] != self.updates:
            self._online_features = (self.updates, self.online.encode_global(self.global_frames))
        return self._online_features[1]

    def _play(self, env: FleetEnv, seed: int, choose, record: bool = False) -> tuple[np.ndarray, _Recorder | None]:
        """One episode of every environment of ``env``, ``choose(q, mask)`` giving flat actions: fleet rewards
        ``(n_envs,)`` and, with ``record``, the recorded sequences."""
        with self.phase("env"):
            obs, _ = env.reset(seed=seed)
            mask = env.action_mask() if self.config.action_mask else None
        with self.phase("replay"):
            record = _Recorder(env, mask) if record else None
        with self.phase("act"):
            features = self._acting_features()  # [T, G]: weights are fixed during a round
            hidden = self.online.initial_hidden(env.n_envs * env.n_auv, self.device)
        fleet, done = np.zeros(env.n_envs), False
        while not done:
            with self.phase("act"):
                q, hidden = self.online.step(features, obs, hidden)
                actions = choose(q, mask).reshape(env.n_envs, env.n_auv)
            with self.phase("env"):
                obs, reward, terminated, truncated, _ = env.step(actions)
                done = bool((terminated | truncated).all())  # the environments run in lock-step: all end together
                mask = env.action_mask() if self.config.action_mask else None
            if record is not None:
                with self.phase("replay"):
                    record.step(actions, reward, terminated, mask)
            fleet += reward.sum(axis=1)
        return fleet, record

    # -- learning -------------------------------------------------------------------------
    def batch_tensors(self, batch: SequenceBatch) -> dict[str, torch.Tensor]:
        """Rebuild observations of a replay batch: local patches re-cut from the field, self states.

        When every sequence ends with ``done``, the last observation is left out (``[B, T, ...]``): its value is
        never bootstrapped from (:func:`auvplan.agents.dqn.td_loss`).
        """
        env = self.env
        n_obs = batch.actions.shape[1] if batch.dones[:, -1].all() else batch.actions.shape[1] + 1
        frames, pos = batch.frames[:, :n_obs], batch.pos[:, :n_obs].astype(np.float64)
        local = np.empty(pos.shape[:2] + (3, 5, 5, 5), np.float32)
        for frame in np.unique(frames):
            where = frames == frame
            local[where] = env.local_patches(pos[where], int(frame))
        self_state = env.self_state(pos, batch.heading[:, :n_obs], batch.pitch[:, :n_obs], frames)
        tensors = {
            "frames": self._tensor(frames, torch.long),
            "local": self._tensor(local),
            "self": self._tensor(self_state),
            "actions": self._tensor(batch.actions, torch.long),
            "rewards": self._tensor(batch.rewards),
            "dones": self._tensor(batch.dones, torch.bool),
        }
        if self.config.action_mask and batch.masks is not None:
            mask = np.unpackbits(batch.masks, axis=-1, count=N_ACTIONS).astype(bool)  # [B, T+1, A]
            tensors["masks"] = self._tensor(mask | ~mask.any(axis=-1, keepdims=True), torch.bool)  # unrecorded: all allowed
        return tensors

    def update(self, batch: dict[str, torch.Tensor]) -> float:
        """One gradient step on a tensor batch (and the target update it triggers); the loss."""
        cfg = self.config
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.precision == "bfloat16"):
            if self._target_features is None or cfg.polyak_tau is not None:  # hard copies: encode the frames once per copy
                with torch.no_grad():
                    self._target_features = self.target.encode_global(self.global_frames)
            if self._target_q is None or self._target_q[0] is not batch:  # a reused batch keeps them until the target changes
                self._target_q = (batch, dqn.target_q(self.target, batch, self.global_frames, target_features=self._target_features))
            objective = dqn.Objective(cfg.gamma, cfg.loss, cfg.n_step, cfg.reward_scale)
            loss = dqn.td_loss(self.online, self.target, batch, self.global_frames, objective, q_target=self._target_q[1])
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(self.online.parameters(), cfg.grad_clip)
        self.optimizer.step()
        self.updates += 1
        if cfg.polyak_tau is not None or self.updates % cfg.target_update_every == 0:
            dqn.update_target(self.target, self.online, cfg.polyak_tau)
            self._target_features = self._target_q = None
        return loss.item()

    def learn(self, minibatches: int) -> float:
        """``minibatches`` minibatches, each for ``batch_reuse`` gradient steps; mean loss, or NaN when none ran
        (also while the replay warms up)."""
        cfg = self.config
        if len(self.replay) < cfg.learning_starts or minibatches < 1:
            return math.nan
        losses = []
        for _ in range(minibatches):
            with self.phase("replay"):
                batch = self.batch_tensors(self.replay.sample(cfg.batch_size))
            with self.phase("update"):
                losses += [self.update(batch) for _ in range(cfg.batch_reuse)]
        return float(np.mean(losses))

    def train_round(self, n_episodes: int | None = None, evaluate: bool = False) -> list[EpisodeLog]:
        """One round: play, store, learn (and evaluate at ε = 0 if asked); the log rows of its episodes."""
        start = time.perf_counter()
        steps_before = self.env_steps
        fleet, epsilons, sequences = self.play_round(n_episodes)
        with self.phase("replay"):
            self.replay.add(**sequences)
        loss = self.learn(self.config.minibatches(steps_before, self.env_steps))
        score = self.evaluate() if evaluate else math.nan
        self.wall_time += time.perf_counter() - start
        rows = [
            EpisodeLog(self.episodes + i + 1, reward, reward / self.env.n_auv, epsilons[0], loss, round(self.wall_time, 3), self.updates,
                       score if i == len(fleet) - 1 else math.nan)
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
                         "env_steps": self.env_steps, "wall_time": self.wall_time, "best_eval": self.best_eval},
            "epsilon": self.current_epsilon(),
            "rng": self.rng.bit_generator.state,
        }

    def start_from(self, network: torch.nn.Module) -> None:
        """Take ``network``'s weights as the online and the target network's (a fine-tune's start); the kept encodings go."""
        for net in (self.online, self.target):
            net.load_state_dict(network.state_dict())
        self._target_features = self._target_q = self._online_features = None

    def load_state_dict(self, state: dict) -> None:
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self._target_features = self._target_q = self._online_features = None
        self.optimizer.load_state_dict(state["optimizer"])
        self.replay.load_state_dict(state["replay"])
        counters = state["counters"]
        self.episodes, self.updates = int(counters["episodes"]), int(counters["updates"])
        self.epsilon_counter, self.env_steps = int(counters["epsilon_counter"]), int(counters["env_steps"])
        self.wall_time = float(counters["wall_time"])
        self.best_eval = float(counters.get("best_eval", -math.inf))
        self.rng.bit_generator.state = state["rng"]


class _Recorder:
    """Collects one round's per-AUV sequences in replay layout."""

    def __init__(self, env: FleetEnv, mask: np.ndarray | None):
        self.env = env
        self.frames, self.pos, self.heading, self.pitch = [env.t], [env.pos.copy()], [env.heading.copy()], [env.pitch.copy()]
        self.actions, self.rewards, self.dones, self.masks = [], [], [], [mask]

    def step(self, actions, reward, terminated, mask) -> None:
        env = self.env
        self.masks.append(mask)
        self.frames.append(env.t)
        self.pos.append(env.pos.copy())
        self.heading.append(env.heading.copy())
        self.pitch.append(env.pitch.copy())
        self.actions.append(actions)
        self.rewards.append(reward)
        self.dones.append(np.broadcast_to(terminated[:, None], reward.shape))

    def sequences(self) -> dict[str, np.ndarray]:
        """``(n_envs · n_auv, T[+1], …)`` arrays, one row per AUV episode."""
        env = self.env
        n = env.n_envs * env.n_auv

        def rows(items):  # [T, E, A, ...] → [E·A, T, ...]
            stacked = np.stack(items, axis=0)
            return np.moveaxis(stacked, 0, 2).reshape((n, len(items)) + stacked.shape[3:])

        frames = np.broadcast_to(np.array(self.frames)[None], (n, len(self.frames)))
        out = {
            "frames": frames, "pos": rows(self.pos), "heading": rows(self.heading), "pitch": rows(self.pitch),
            "actions": rows(self.actions), "rewards": rows(self.rewards), "dones": rows(self.dones),
        }
        if self.masks[0] is not None:
            out["masks"] = rows([np.packbits(m, axis=-1) for m in self.masks])  # [E·A, T+1, 11]
        return out


def greedy_actions(q: torch.Tensor, mask: np.ndarray | None) -> np.ndarray:
    """Argmax of ``q`` ``(N, A)`` over the allowed actions of ``mask`` (``(..., A)`` bool, None: all)."""
    if mask is not None:
        q = q.masked_fill(~torch.as_tensor(mask.reshape(q.shape), device=q.device), -torch.inf)
    return q.argmax(dim=-1).cpu().numpy()


def _network_dict(config: TrainConfig) -> dict:
    return asdict(config.network)
