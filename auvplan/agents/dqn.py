"""Double-DQN learning on whole sequences: the ε schedule, targets, the loss, target updates.

For every agent the minibatch is ``B`` whole AUV episodes (o_0 … o_T, T moves). Recurrent
cores unroll online and target networks over them from a zero state; the D3QN core sees the
same sequences step by step. So one update of every agent has the same ``B · T`` TD terms
(64 × 20 = 1280 at Table-1 settings) on the same data, and only the core differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from auvplan.agents.networks import QNetwork


def epsilon(counter: int, initial: float, final: float, decay: float) -> float:
    """Eq. 23 with the decay read as a per-count factor: ``final + (initial − final) · decay ** counter``.

    (Read literally, ``exp(−c / 0.995)`` would reach the floor after one count.)
    """
    return final + (initial - final) * math.exp(counter * math.log(decay))


def double_dqn_targets(next_q_online, next_q_target, rewards, dones, gamma: float, n_step: int = 1, next_mask=None) -> torch.Tensor:
    """n-step double-DQN targets of sequences ``[B, T]`` (Q inputs ``[B, T, A]`` at s_{t+1}).

    ``y_t = Σ_{k<m} γ^k r_{t+k} + γ^m (1 − done) Q_target(s_{t+m}, argmax_a Q_online(s_{t+m}, a))``
    with ``m = min(n_step, T − t)`` (the sum stops at the episode's end). With ``next_mask``
    ``[B, T, A]`` (True = allowed), the argmax runs over allowed actions only.
    """
    if next_mask is not None:
        next_q_online = next_q_online.masked_fill(~next_mask, -torch.inf)
    best = next_q_online.argmax(dim=-1, keepdim=True)  # [B, T, 1]
    bootstrap = (1.0 - dones.float()) * next_q_target.gather(-1, best).squeeze(-1)  # [B, T]: value after step t
    T = rewards.shape[-1]
    y = torch.zeros_like(rewards)
    for t0 in range(T):  # T ≤ a few dozen steps: a loop over the sequence is cheap
        m = min(n_step, T - t0)
        discounts = gamma ** torch.arange(m, dtype=rewards.dtype, device=rewards.device)
        y[:, t0] = (rewards[:, t0 : t0 + m] * discounts).sum(-1) + gamma**m * bootstrap[:, t0 + m - 1]
    return y


def sequence_q(net: QNetwork, global_frames: torch.Tensor, frames, local, self_state, dedup: bool = True,
               frame_features: torch.Tensor | None = None) -> torch.Tensor:
    """Q-values ``(B, T+1, A)`` of whole sequences unrolled from a zero state.

    ``global_frames`` are the field's frames (or their layer stacks, :func:`auvplan.agents.networks.layer_stacks`).
    With ``dedup``, each distinct frame is encoded once and the features gathered (at most 21
    encodings per batch); without it, the global encoder runs on every step of every sequence
    (the straightforward way, kept for benchmarks). ``frame_features`` ``(F, G)``, the encodings
    of all frames, replace the encoder (the target network's, unchanged between its updates).
    """
    B, T1 = frames.shape
    if frame_features is not None:
        features = frame_features[frames]
    elif dedup:
        unique, inverse = torch.unique(frames, return_inverse=True)
        first = unique.numel() if int(unique[-1]) == unique.numel() - 1 else None  # frames 0 … n−1: a slice, not a copy
        features = net.encode_global(global_frames[:first] if first else global_frames[unique])[inverse]  # [B, T+1, G]
    else:
        features = net.encode_global(global_frames[frames.reshape(-1)]).reshape(B, T1, -1)
    q, _ = net(features, local, self_state)
    return q


def target_q(target: QNetwork, batch: dict, global_frames: torch.Tensor, dedup: bool = True,
             target_features: torch.Tensor | None = None) -> torch.Tensor:
    """The target network's Q-values of a batch's observations, float32 (what :func:`td_loss` bootstraps from)."""
    with torch.no_grad():
        return sequence_q(target, global_frames, batch["frames"], batch["local"], batch["self"], dedup, target_features).float()


@dataclass(frozen=True)
class Objective:
    """What the TD loss fits: the discount ``gamma``, the loss ``kind`` (``"huber"`` or ``"mse"``), ``n_step`` returns
    and the ``reward_scale`` the rewards are multiplied by (a training config's ``gamma``, ``loss``, ``n_step``, ``reward_scale``)."""

    gamma: float
    kind: str = "huber"
    n_step: int = 1
    reward_scale: float = 1.0


def td_loss(online: QNetwork, target: QNetwork, batch: dict, global_frames: torch.Tensor, objective: Objective, dedup: bool = True,
            target_features: torch.Tensor | None = None, q_target: torch.Tensor | None = None) -> torch.Tensor:
    """Mean TD loss of a tensor batch (``frames``, ``local``, ``self``, ``actions``, ``rewards``, ``dones``, optional
    ``masks`` ``[B, T+1, A]``) for ``objective``; float32 whatever precision the Q-values were computed in. ``target_features``:
    the target network's encodings of all frames, if known; ``q_target``: its Q-values of the batch (:func:`target_q`), if known.

    The observations may leave out the last one (``[B, T, ...]``) when every sequence ends there with ``done``:
    its value is never bootstrapped from (its target term is multiplied by zero).
    """
    q = sequence_q(online, global_frames, batch["frames"], batch["local"], batch["self"], dedup).float()  # [B, T(+1), A]
    with torch.no_grad():
        if q_target is None:
            q_target = target_q(target, batch, global_frames, dedup, target_features)
        next_online, next_target = q[:, 1:].detach(), q_target[:, 1:]  # [B, T(−1), A]
        if q.shape[1] == batch["rewards"].shape[1]:  # the terminal last observation left out: any finite value, times zero
            next_online, next_target = F.pad(next_online, (0, 0, 0, 1)), F.pad(next_target, (0, 0, 0, 1))
        masks = batch.get("masks")
        y = double_dqn_targets(next_online, next_target, batch["rewards"] * objective.reward_scale, batch["dones"], objective.gamma,
                               objective.n_step, None if masks is None else masks[:, 1:])  # [B, T]
    taken = q[:, : batch["rewards"].shape[1]].gather(-1, batch["actions"].unsqueeze(-1)).squeeze(-1)  # [B, T]
    return F.smooth_l1_loss(taken, y) if objective.kind == "huber" else F.mse_loss(taken, y)


@torch.no_grad()
def update_target(target: QNetwork, online: QNetwork, tau: float | None) -> None:
    """Hard copy (``tau`` None) or Polyak averaging ``θ' ← τ θ + (1 − τ) θ'``."""
    if tau is None:
        target.load_state_dict(online.state_dict())
        return
    for t, o in zip(target.parameters(), online.parameters()):
        t.lerp_(o, tau)
