"""GE-D3QN's encoders (Figure 6) for other learners, as a plain torch module.

::

    frame index (...)       ─ field held once (T, 3, L, H, W) ─ global CNN ─┐
    local (..., 3, 5, 5, 5) ─ local CNN ────────────────────────────────────┼─ concat ─ (..., G + F_l + 7)
    self  (..., 7) ─────────────────────────────────────────────────────────┘

:class:`FleetEncoder` holds the field once (as :func:`~auvplan.agents.networks.layer_stacks`, a
buffer that is not saved with the weights) and looks each observation's frame up by index, so the
small observations of :mod:`auvplan.env.views` (``frame``, ``local``, ``self``) are all a learner
stores; each distinct frame of a batch is encoded once. Use it from TorchRL in a
``TensorDictModule`` over the PettingZoo adapter's ``("agents", "observation", key)`` entries
(``observation="local"``), or in plain torch; :class:`auvplan.agents.sb3.FleetFeaturesExtractor`
is the same for Stable-Baselines3's policies. :meth:`FleetEncoder.from_network` copies a trained
Q-network's encoders (a checkpoint of ``auvplan train``).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from auvplan.agents.config import NetworkConfig
from auvplan.agents.networks import GlobalEncoder, LocalEncoder, QNetwork, layer_stacks
from auvplan.env.observation import SELF_FEATURES
from auvplan.schema import from_dict


class FleetEncoder(nn.Module):
    """The global and local CNNs of GE-D3QN and the self state, per AUV.

    Parameters
    ----------
    global_frames
        ``(T, 3, L, H, W)`` float32, the environment's ``global_frames`` (held once, on the module's device).
    network
        The widths: a :class:`~auvplan.agents.config.NetworkConfig` or a dict of its fields (default: the paper's);
        its core and heads are not used.

    Attributes
    ----------
    features
        Width of the output: ``global_features + local_features + 7``.
    """

    def __init__(self, global_frames: np.ndarray | torch.Tensor, network: NetworkConfig | dict | None = None):
        super().__init__()
        cfg = network if isinstance(network, NetworkConfig) else from_dict(NetworkConfig, network or {}, "network")
        frames = torch.as_tensor(np.ascontiguousarray(global_frames), dtype=torch.float32)
        self.global_encoder = GlobalEncoder.of(frames.shape[1:], cfg)
        self.local_encoder = LocalEncoder(cfg.local_channels, cfg.local_features)
        self.register_buffer("stacks", layer_stacks(frames), persistent=False)  # the field is data, not weights
        self.features = cfg.global_features + cfg.local_features + len(SELF_FEATURES)

    @classmethod
    def from_network(cls, network: QNetwork, global_frames: np.ndarray | torch.Tensor) -> FleetEncoder:
        """A copy of a trained Q-network's encoders (``auvplan.agents.checkpoint.load(path).network()``) on ``global_frames``,
        which must have the grid it was trained on."""
        kwargs = network.kwargs
        if tuple(kwargs["global_shape"]) != tuple(np.shape(global_frames)[1:]):
            raise ValueError(f"global_frames: the network was trained on frames of shape {tuple(kwargs['global_shape'])}, "
                             f"got {tuple(np.shape(global_frames)[1:])}")
        encoder = cls(global_frames, kwargs["network"])
        encoder.global_encoder.load_state_dict(network.global_encoder.state_dict())
        encoder.local_encoder.load_state_dict(network.local_encoder.state_dict())
        return encoder

    def forward(self, frame: torch.Tensor, local: torch.Tensor, self_state: torch.Tensor) -> torch.Tensor:
        """Features of AUVs.

        Parameters
        ----------
        frame
            Frame indices (integers, or floats holding them), of shape ``lead`` or any prefix of it (a frame shared by
            the AUVs of an environment: ``(B,)`` against ``lead`` ``(B, n_auv)``), or their one-hot encoding ``lead + (T,)``
            (TorchRL's of a ``Discrete`` observation).
        local
            ``lead + (3, 5, 5, 5)`` patches.
        self_state
            ``lead + (7,)``.

        Returns
        -------
        ``lead + (features,)``
        """
        lead = local.shape[:-4]
        if frame.ndim > len(lead):  # one-hot
            frame = frame.argmax(dim=-1)
        index = frame.reshape(-1)
        index = (index.round() if index.is_floating_point() else index).long()
        unique, inverse = torch.unique(index, return_inverse=True)
        encoded = self.global_encoder(self.stacks[unique])[inverse].reshape(frame.shape + (-1,))
        encoded = encoded.reshape(frame.shape + (1,) * (len(lead) - frame.ndim) + encoded.shape[-1:]).expand(lead + encoded.shape[-1:])
        patches = self.local_encoder(local.reshape((-1,) + local.shape[-4:])).reshape(lead + (-1,))
        return torch.cat([encoded, patches, self_state.to(patches.dtype)], dim=-1)
