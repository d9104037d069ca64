"""The Figure-6 Q-network: global and local 3-D CNNs, a recurrent core, dueling heads.

::

    global (C_g, L, H, W) ─ [conv3d 3³ · ReLU · maxpool]×n ─ flatten ─ fc ─┐
    local  (3, 5, 5, 5)   ─ [conv3d 2³ · ReLU]×m ─ flatten ─ fc ───────────┼─ concat ─ core ─ fc ─┬─ V (1)
    self   (k,) ──────────────────────────────────────────────────────────┘  (gru/lstm/rnn/none) └─ A (81)
                                                                              Q = V + A − mean_a A

(With ``global_downsample: stride`` each global layer is a strided 3³ convolution · ReLU instead.)

The global encoder runs on frames, not on AUV-steps: a batch encodes each distinct frame once
and gathers the features (:meth:`QNetwork.encode_global`), since every AUV of every episode
sees the same 21 frames. Its first convolution runs as a 2-D convolution over layer stacks
(:func:`layer_stacks`: each layer with the layers above and below as channels): the same sums
as the 3-D convolution, ~1.5× faster on a CPU with its 3 input channels; a trainer stacks the
field once.
"""

from __future__ import annotations

from dataclasses import asdict

import torch
import torch.nn.functional as F
from torch import nn

from auvplan.agents.config import NetworkConfig
from auvplan.agents.cores import CORES
from auvplan.schema import from_dict, plain

Hidden = torch.Tensor | tuple[torch.Tensor, torch.Tensor] | None


class GlobalEncoder(nn.Module):
    """3-D CNN over ``(F, C_g, L, H, W)`` frames → ``(F, features)``.

    Each layer is a 3³ convolution (padding 1) that shrinks the grid by its ``pools`` window: with
    ``downsample="pool"`` a max-pool after the convolution, with ``"stride"`` the convolution's stride
    (it is computed at the window's first cells only); the output shapes are the same.
    """

    def __init__(self, in_shape: tuple[int, int, int, int], channels, pools, features: int, downsample: str = "pool"):
        super().__init__()
        layers, width = [], in_shape[0]
        for out, pool in zip(channels, pools):
            if downsample == "stride":
                layers += [nn.Conv3d(width, out, 3, padding=1, stride=tuple(pool)), nn.ReLU(inplace=True)]
            else:  # max-pool before ReLU: the same values (ReLU is monotone) on a tensor 4-8× smaller
                layers += [nn.Conv3d(width, out, 3, padding=1), nn.MaxPool3d(tuple(pool), ceil_mode=True), nn.ReLU(inplace=True)]
            width = out
        self.conv = nn.Sequential(*layers)
        with torch.no_grad():
            flat = self.conv(torch.zeros((1,) + tuple(in_shape))).numel()
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(flat, features), nn.ReLU())

    @classmethod
    def of(cls, in_shape: tuple[int, int, int, int], cfg: NetworkConfig) -> GlobalEncoder:
        """The encoder a :class:`NetworkConfig` describes, for frames of ``in_shape`` ``(C_g, L, H, W)``."""
        return cls(tuple(in_shape), cfg.global_channels, cfg.global_pool, cfg.global_features, cfg.global_downsample)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        """``(F, C_g, L, H, W)`` frames, or their :func:`layer_stacks` ``(F, L, H, W, C_g, 3)``, → ``(F, features)``."""
        stacks = frames if frames.ndim == 6 else layer_stacks(frames)
        first = self.conv[0]
        depth_stride, *plane_stride = first.stride
        stacks = stacks[:, ::depth_stride]  # a stride in depth keeps every other layer's stack
        n, L, H, W, C, _ = stacks.shape
        x = stacks.reshape(n * L, H, W, 3 * C).permute(0, 3, 1, 2)  # [n·L, 3C, H, W], channels-last
        y = F.conv2d(x, first.weight.flatten(1, 2), first.bias, padding=1, stride=plane_stride)  # the 3³ kernel as a 3² one over (channel, Δlayer)
        y = y.permute(0, 2, 3, 1).reshape((n, L) + y.shape[2:] + (-1,)).permute(0, 4, 1, 2, 3)  # [n, O, L', H', W'], channels-last 3-D
        return self.fc(self.conv[1:](y))


def layer_stacks(frames: torch.Tensor) -> torch.Tensor:
    """``(F, C, L, H, W)`` → ``(F, L, H, W, C, 3)``: each cell's values in the layer above, its own and the one below
    (zero beyond the top and the bottom), what a 3 × 3 × 3 convolution with padding 1 reads in depth."""
    L = frames.shape[2]
    padded = F.pad(frames, (0, 0, 0, 0, 1, 1))
    return torch.stack([padded[:, :, d : d + L] for d in range(3)], dim=-1).permute(0, 2, 3, 4, 1, 5).contiguous()


class LocalEncoder(nn.Module):
    """3-D CNN over ``(N, 3, 5, 5, 5)`` patches (2×2×2 kernels, no pooling) → ``(N, features)``."""

    def __init__(self, channels, features: int, patch: int = 5):
        super().__init__()
        layers, width, size = [], 3, patch
        for out in channels:
            layers += [nn.Conv3d(width, out, 2), nn.ReLU()]
            width, size = out, size - 1
        self.conv = nn.Sequential(*layers, nn.Flatten())
        self.fc = nn.Sequential(nn.Linear(width * size**3, features), nn.ReLU())

    def forward(self, patches: torch.Tensor) -> torch.Tensor:
        x = patches.contiguous()
        for layer in self.conv:  # contiguous weights, whatever the module's layout: oneDNN's fast path for 5³ patches (~20 % faster)
            x = F.conv3d(x, layer.weight.contiguous(), layer.bias) if isinstance(layer, nn.Conv3d) else layer(x)
        return self.fc(x)


class QNetwork(nn.Module):
    """Dueling Q-network with a core from the table of :mod:`auvplan.agents.cores`.

    Parameters
    ----------
    global_shape
        ``(C_g, L, H, W)`` of one global frame.
    self_dim
        Length of the self state.
    n_actions
        Size of the action set (81).
    network
        Widths and core, as a dict of :class:`NetworkConfig` fields (kept in checkpoints).
    """

    def __init__(self, global_shape, self_dim: int, n_actions: int, network: dict):
        super().__init__()
        cfg = from_dict(NetworkConfig, network, "network")
        self.kwargs = {"global_shape": list(global_shape), "self_dim": self_dim, "n_actions": n_actions, "network": plain(asdict(cfg))}
        self.core_kind = cfg.core
        self.global_encoder = GlobalEncoder.of(global_shape, cfg)
        self.local_encoder = LocalEncoder(cfg.local_channels, cfg.local_features)
        width = cfg.global_features + cfg.local_features + self_dim
        self.core = CORES[cfg.core].build(width, cfg.hidden)
        self.fc = nn.Sequential(nn.Linear(cfg.hidden, cfg.fc), nn.ReLU())
        self.value = nn.Linear(cfg.fc, 1)
        self.advantage = nn.Linear(cfg.fc, n_actions)

    def encode_global(self, frames: torch.Tensor) -> torch.Tensor:
        """``(F, C_g, L, H, W)`` frames, or their :func:`layer_stacks`, → ``(F, global_features)``."""
        return self.global_encoder(frames)

    def initial_hidden(self, batch: int, device=None) -> Hidden:
        """Zero recurrent state for ``batch`` sequences (None for a stateless core)."""
        return self.core.initial_hidden(batch, device)

    def step(self, frame_features: torch.Tensor, obs: dict, hidden: Hidden = None):
        """Q-values ``(n_envs · n_auv, A)`` for one environment observation, the state carried.

        ``frame_features`` ``(T, G)`` are the encoded global frames; each AUV gathers its frame's row.
        """
        device = frame_features.device
        n_envs, n_auv = obs["self"].shape[:2]
        n = n_envs * n_auv
        q, hidden = self(
            frame_features[torch.as_tensor(obs["frame"], device=device)].repeat_interleave(n_auv, dim=0)[:, None],
            torch.as_tensor(obs["local"].reshape((n, 1) + obs["local"].shape[2:]), device=device),
            torch.as_tensor(obs["self"].reshape(n, 1, -1), device=device),
            hidden,
        )
        return q[:, 0], hidden

    def forward(self, global_features: torch.Tensor, local: torch.Tensor, self_state: torch.Tensor, hidden: Hidden = None):
        """Q-values of sequences.

        Parameters
        ----------
        global_features
            ``(B, T, G)`` encoded global frames, one per step.
        local
            ``(B, T, 3, 5, 5, 5)``.
        self_state
            ``(B, T, k)``.
        hidden
            Recurrent state carried in (zero if None).

        Returns
        -------
        q : ``(B, T, n_actions)``
        hidden : the state after the last step (None for ``none``)
        """
        B, T = local.shape[:2]
        local_features = self.local_encoder(local.reshape((B * T,) + local.shape[2:])).reshape(B, T, -1)
        x = torch.cat([global_features, local_features, self_state], dim=-1)  # [B, T, width]
        h, hidden = self.core(x, hidden)
        z = self.fc(h)
        return dueling(self.value(z), self.advantage(z)), hidden  # [B, T, A]


def dueling(value: torch.Tensor, advantage: torch.Tensor) -> torch.Tensor:
    """Eq. 16: ``Q = V + A − mean_a A`` (``value`` ``[..., 1]``, ``advantage`` ``[..., A]``)."""
    return value + advantage - advantage.mean(dim=-1, keepdim=True)


def build_network(kwargs: dict) -> QNetwork:
    """Rebuild a network from the ``kwargs`` stored in a checkpoint."""
    return QNetwork(kwargs["global_shape"], kwargs["self_dim"], kwargs["n_actions"], kwargs["network"])
