"""Training and network configuration (Table 1 of the paper, plus what it leaves open)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from auvplan.agents.cores import CORES
from auvplan.choices import DOWNSAMPLES
from auvplan.schema import from_dict, load_yaml, validated

PRECISIONS = ("float32", "bfloat16", "auto")
FLAGS = {"network.core": "--agent", "episodes": "--episodes", "max_minutes": "--max-minutes", "threads": "--threads"}  # keys the command line sets


@dataclass(frozen=True)
class NetworkConfig:
    """Widths of the Figure-6 network (the paper gives only the kernels, pooling and GRU size).

    Attributes
    ----------
    core
        A name in :data:`auvplan.agents.cores.CORES`: ``gru`` (GE-D3QN), ``lstm`` (LE-D3QN), ``rnn``
        (RE-D3QN), ``none`` (D3QN), or one registered since.
    global_channels, global_pool
        Output channels of each 3×3×3 convolution over the global input and the max-pooling
        window after it (``[1, 2, 2]`` or ``[2, 2, 2]``).
    global_downsample
        How each global layer shrinks the grid by its ``global_pool`` window: ``pool`` (the paper's
        convolution then max-pooling) or ``stride`` (the convolution computed at the window's
        corners only, a strided convolution: the same output shapes at ~2.6× less work per update
        on a CPU, issue #25).
    global_features
        Width of the fully connected layer after the global convolutions.
    local_channels, local_features
        The same for the local 3 × 5 × 5 × 5 input (2×2×2 kernels, no pooling).
    hidden
        Width of the recurrent core (the paper: 256 GRU units); for ``none``, of a dense layer.
    fc
        Width of the fully connected layer before the dueling heads.
    """

    core: str = "gru"
    global_channels: tuple[int, ...] = (8, 16, 32)
    global_pool: tuple[tuple[int, int, int], ...] = ((1, 2, 2), (2, 2, 2), (2, 2, 2))
    global_downsample: str = "pool"
    global_features: int = 256
    local_channels: tuple[int, ...] = (16, 32)
    local_features: int = 64
    hidden: int = 256
    fc: int = 128


@dataclass(frozen=True)
class TrainConfig:
    """Everything ``auvplan train`` needs besides the field and the scenario.

    Attributes
    ----------
    network
        See :class:`NetworkConfig`.
    episodes
        Total episodes of the run (``--episodes`` overrides; the paper: 5000).
    n_envs
        Episodes played in parallel per round (one vectorised environment).
    learning_rate, gamma
        Adam's step size and the discount (Table 1: 1e-4, 0.9).
    epsilon_initial, epsilon_final, epsilon_decay
        Eq. 23: ``ε = ε_f + (ε_i − ε_f) · ε_decay ** c`` (Table 1: 1, 1e-4, 0.995).
    epsilon_per
        What the counter ``c`` counts: ``episode`` (default) or ``step``.
    batch_size, batch_reuse
        Sequences (one AUV's whole episode each) per minibatch and gradient steps per
        minibatch (Table 1: 64, 4).
    minibatches_per_round
        Minibatches drawn after each round of ``n_envs`` episodes (when ``update_every`` is null).
    update_every
        Algorithm 1's f_c: one minibatch (used ``batch_reuse`` times) per this many environment
        steps (one move of one environment's fleet); null: ``minibatches_per_round`` per round.
        A round's minibatches are drawn after its episodes end. At 20 moves per episode,
        ``update_every: 4`` with ``batch_reuse: 4`` is 20 gradient steps per episode.
    replay_capacity
        Transitions the replay holds (Table 1: 1e6).
    learning_starts
        Sequences in the replay before learning begins.
    target_update_every, polyak_tau
        Hard target copy every this many gradient steps, or Polyak averaging with ``tau``.
    loss
        ``huber`` or ``mse``.
    grad_clip
        Gradient-norm clip, or None.
    checkpoint_every
        Episodes between checkpoints (one is also written at the end).
    n_step
        Steps of reward summed before bootstrapping (1: the paper's one-step target).
    reward_scale
        Factor on rewards in the TD target (the log keeps the unscaled rewards).
    guided_exploration
        Share of the exploratory (ε) actions taken from the one-step greedy of the training reward (each AUV
        in turn takes the move its reward preview ranks first, :meth:`FleetEnv.candidate_rewards` with
        ``sequential``) instead of uniformly among the allowed actions; 0 (default): uniform, as in the paper.
        The replay then holds trajectories of the myopic baseline to learn the long-run values from.
    action_mask
        Mask the actions the environment knows hit an obstacle or leave the region, in acting
        (greedy and random choices) and in the target's argmax.
    eval_every, eval_episodes
        Every ``eval_every`` episodes (and at the end), play ``eval_episodes`` at ε = 0 and log
        their mean fleet reward; the best policy so far is kept as best.pt. Null: no evaluation.
    precision
        ``float32``, ``bfloat16`` (autocast of the updates; refused where the device lacks it) or ``auto``
        (bfloat16 where the device runs it fast, else float32).
    max_minutes
        Stop after the round in which the run's training time passes this (null: no limit).
    threads
        Intra-op torch threads of the run; null (default): chosen at the start from the cores the load leaves free
        (:func:`auvplan.agents.trainer.auto_threads`: 1 on 2 cores), and written to the run's config.yaml as chosen.
        A run's weights depend on it (torch splits reductions by threads).
    """

    network: NetworkConfig = field(default_factory=NetworkConfig)
    episodes: int = 5000
    n_envs: int = 8
    learning_rate: float = 1e-4
    gamma: float = 0.9
    epsilon_initial: float = 1.0
    epsilon_final: float = 1e-4
    epsilon_decay: float = 0.995
    epsilon_per: str = "episode"
    batch_size: int = 64
    batch_reuse: int = 4
    minibatches_per_round: int = 1
    replay_capacity: int = 1_000_000
    learning_starts: int = 64
    target_update_every: int = 100
    polyak_tau: float | None = None
    loss: str = "huber"
    grad_clip: float | None = 10.0
    checkpoint_every: int = 50
    update_every: int | None = None
    n_step: int = 1
    reward_scale: float = 1.0
    action_mask: bool = False
    guided_exploration: float = 0.0
    eval_every: int | None = None
    eval_episodes: int = 1
    precision: str = "float32"
    max_minutes: float | None = None
    threads: int | None = None

    def problems(self) -> list[str]:
        """One message per bad key, each starting with the key."""
        checks = [
            ("network.core", self.network.core in CORES, f"must be one of {', '.join(CORES)}"),
            ("epsilon_per", self.epsilon_per in ("episode", "step"), "must be episode or step"),
            ("loss", self.loss in ("huber", "mse"), "must be huber or mse"),
            ("network.global_pool", len(self.network.global_pool) == len(self.network.global_channels), "needs one window per channel entry"),
            ("network.global_downsample", self.network.global_downsample in DOWNSAMPLES, f"must be one of {', '.join(DOWNSAMPLES)}"),
            ("episodes", self.episodes >= 1, "must be at least 1"),
            ("learning_rate", 0 < self.learning_rate < 1, "must be in (0, 1)"),
            ("epsilon_initial", 0.0 <= self.epsilon_final <= self.epsilon_initial <= 1.0, "needs 0 ≤ epsilon_final ≤ epsilon_initial ≤ 1"),
            ("batch_reuse", self.batch_reuse >= 1, "must be at least 1"),
            ("minibatches_per_round", self.minibatches_per_round >= 1, "must be at least 1"),
            ("replay_capacity", self.replay_capacity >= 1000, "must hold at least 1000 transitions"),
            ("learning_starts", self.learning_starts >= 0, "must not be negative"),
            ("target_update_every", self.target_update_every >= 1, "must be at least 1"),
            ("grad_clip", self.grad_clip is None or self.grad_clip > 0, "must be positive or null"),
            ("network", min(self.network.global_channels + self.network.local_channels
                            + (self.network.global_features, self.network.local_features, self.network.hidden, self.network.fc)) >= 1,
             "every width must be at least 1"),
            ("n_envs", self.n_envs >= 1, "must be at least 1"),
            ("batch_size", self.batch_size >= 1, "must be at least 1"),
            ("gamma", 0.0 <= self.gamma <= 1.0, "must be in [0, 1]"),
            ("epsilon_decay", 0.0 < self.epsilon_decay <= 1.0, "must be in (0, 1]"),
            ("polyak_tau", self.polyak_tau is None or 0.0 < self.polyak_tau <= 1.0, "must be in (0, 1]"),
            ("checkpoint_every", self.checkpoint_every >= 1, "must be at least 1"),
            ("update_every", self.update_every is None or self.update_every >= 1, "must be at least 1 environment step, or null"),
            ("n_step", self.n_step >= 1, "must be at least 1"),
            ("reward_scale", self.reward_scale > 0, "must be positive"),
            ("guided_exploration", 0.0 <= self.guided_exploration <= 1.0, "must be in [0, 1]"),
            ("eval_every", self.eval_every is None or self.eval_every >= 1, "must be at least 1, or null"),
            ("eval_episodes", self.eval_episodes >= 1, "must be at least 1"),
            ("precision", self.precision in PRECISIONS, f"must be one of {', '.join(PRECISIONS)}"),
            ("max_minutes", self.max_minutes is None or self.max_minutes > 0, "must be positive, or null"),
            ("threads", self.threads is None or self.threads >= 1, "must be at least 1, or null (chosen from the free cores)"),
        ]
        return [f"{key}: {message}" for key, ok, message in checks if not ok]

    def minibatches(self, env_steps_before: int, env_steps_after: int) -> int:
        """Minibatches (each used ``batch_reuse`` times) due after a round that took the environment step
        counter from ``env_steps_before`` to ``env_steps_after``."""
        if self.update_every is None:
            return self.minibatches_per_round
        return env_steps_after // self.update_every - env_steps_before // self.update_every

    def with_overrides(self, agent: str | None = None, episodes: int | None = None, max_minutes: float | None = None,
                       threads: int | None = None) -> TrainConfig:
        """The config with the command line's ``--agent``, ``--episodes``, ``--max-minutes`` and ``--threads`` applied."""
        out = self if threads is None else replace(self, threads=threads)
        if agent is not None:
            out = replace(out, network=replace(out.network, core=agent))
        if episodes is not None:
            out = replace(out, episodes=episodes)
        if max_minutes is not None:
            out = replace(out, max_minutes=max_minutes)
        return validated(out, "command line", FLAGS)


def load_train_config(path: str | Path | None) -> TrainConfig:
    """Read a training YAML (every key optional); the defaults without a path."""
    if path is None:
        return TrainConfig()
    return from_dict(TrainConfig, load_yaml(path), str(path))


def train_config_from_dict(data: dict, source: str = "checkpoint") -> TrainConfig:
    """Rebuild a config stored as plain data (e.g. in a checkpoint)."""
    return from_dict(TrainConfig, data, source)
