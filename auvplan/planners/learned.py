"""A trained policy from ``auvplan train``: greedy actions, the recurrent state carried across
steps, the global encoder run once per frame (21 encodings per episode, shared by all AUVs).

A run folder stands for its best.pt (the best ε = 0 evaluation) when there is one, else its
checkpoint.pt (the last weights); a file is used as it is. A policy trained with
``action_mask`` plans with the same mask.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from auvplan.agents import checkpoint
from auvplan.agents.trainer import greedy_actions
from auvplan.env import FleetEnv


def resolve_checkpoint(path: str | Path) -> Path:
    """``path`` itself, or for a run folder its best.pt, else its checkpoint.pt."""
    path = Path(path)
    if not path.is_dir():
        return path
    best = path / "best.pt"
    return best if best.is_file() else path / "checkpoint.pt"


def describe(path: str | Path) -> tuple[Path, str, str, int | None]:
    """A checkpoint's file (a run folder resolved), agent, training sampling term and seed (its run record's); a missing
    or damaged one is refused."""
    path = resolve_checkpoint(path)
    record = checkpoint.load(path).record
    return path, record.agent, record.sampling, record.seed


class LearnedPlanner:
    """Greedy in the Q-values of a checkpoint's online network."""

    name = "learned"

    def __init__(self, path: str | Path, env: FleetEnv, device: str | torch.device = "cpu"):
        self.path = resolve_checkpoint(path)
        loaded = checkpoint.load(self.path, device)
        loaded.check_compatible(env.global_frames.shape[1:], env.n_auv)
        self._use(loaded.network(), loaded.record, device)

    @classmethod
    def of(cls, network: torch.nn.Module, record: checkpoint.RunRecord, device: str | torch.device = "cpu") -> LearnedPlanner:
        """The planner of a network in memory (e.g. a fine-tuned one) with its run's ``record``."""
        out = cls.__new__(cls)
        out.path = None
        out._use(network, record, device)
        return out

    def _use(self, network: torch.nn.Module, record: checkpoint.RunRecord, device) -> None:
        self.record = record  # the run's agent, seed, training scenario (its sampling term), config
        self.device = torch.device(device)
        # channels-last 3-D layout: ~2× faster 3-D convolutions for inference on CPU (oneDNN)
        self.net = network.to(self.device, memory_format=torch.channels_last_3d).eval()
        self.agent = record.agent
        self.masked = record.masked
        self.features = None
        self.hidden = None

    @torch.no_grad()
    def reset(self, env: FleetEnv) -> None:
        frames = torch.from_numpy(np.ascontiguousarray(env.global_frames)).to(self.device, memory_format=torch.channels_last_3d)
        self.features = self.net.encode_global(frames)  # [T, G]
        self.hidden = self.net.initial_hidden(env.n_envs * env.n_auv, self.device)

    @torch.no_grad()
    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        q, self.hidden = self.net.step(self.features, obs, self.hidden)
        return greedy_actions(q, env.action_mask() if self.masked else None).reshape(env.n_envs, env.n_auv)
