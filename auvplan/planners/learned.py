"""A trained policy from ``auvplan train``: greedy actions, the recurrent state carried across
steps, the global encoder run once per frame (21 encodings per episode, shared by all AUVs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from auvplan.agents import checkpoint
from auvplan.env import FleetEnv


class LearnedPlanner:
    """Greedy in the Q-values of a checkpoint's online network."""

    name = "learned"

    def __init__(self, path: str | Path, env: FleetEnv, device: str | torch.device = "cpu"):
        self.path = Path(path)
        self.payload = checkpoint.load(self.path, device)
        checkpoint.check_compatible(self.payload, self.path, env.global_frames.shape[1:], env.n_auv)
        self.device = torch.device(device)
        # channels-last 3-D layout: ~2× faster 3-D convolutions for inference on CPU (oneDNN)
        self.net = checkpoint.network_from(self.payload).to(self.device, memory_format=torch.channels_last_3d).eval()
        self.agent = self.payload.get("agent", "learned")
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
        return q.argmax(dim=-1).cpu().numpy().reshape(env.n_envs, env.n_auv)
