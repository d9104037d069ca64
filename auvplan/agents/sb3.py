"""GE-D3QN's encoders as a Stable-Baselines3 features extractor (needs stable-baselines3, the ``test`` extra).

``policy_kwargs=dict(features_extractor_class=FleetFeaturesExtractor,
features_extractor_kwargs=dict(global_frames=env.fleet.global_frames))`` with
:class:`~auvplan.env.gymnasium.JointFleetEnv`, :class:`~auvplan.env.sb3.FleetVecEnv` (``env.vector.fleet``)
or :class:`~auvplan.env.vector.FleetVectorEnv`: each AUV's :class:`~auvplan.agents.encoders.FleetEncoder`
features (the encoders' weights shared by the AUVs), concatenated AUV after AUV.
"""

from __future__ import annotations

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from auvplan.agents.config import NetworkConfig
from auvplan.agents.encoders import FleetEncoder


class FleetFeaturesExtractor(BaseFeaturesExtractor):
    """The fleet's joint observation → ``(B, n_auv · features [+ 192])``.

    Parameters
    ----------
    observation_space
        The adapter's ``Dict`` observation space of one environment: ``frame``, ``local`` ``(n_auv, 3, 5, 5, 5)``,
        ``self`` ``(n_auv, 7)`` and, with ``observation="summary"``, ``summary`` (appended as it is, flattened).
    global_frames, network
        As for :class:`~auvplan.agents.encoders.FleetEncoder`.
    """

    def __init__(self, observation_space: spaces.Dict, global_frames: np.ndarray | torch.Tensor, network: NetworkConfig | dict | None = None):
        encoder = FleetEncoder(global_frames, network)
        n_auv = observation_space["self"].shape[0]
        summary = int(np.prod(observation_space["summary"].shape)) if "summary" in observation_space.spaces else 0
        super().__init__(observation_space, n_auv * encoder.features + summary)
        self.encoder = encoder

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        frame = observations["frame"].argmax(dim=-1)  # SB3 hands the Discrete frame over one-hot, (B, T)
        features = self.encoder(frame, observations["local"], observations["self"]).flatten(1)
        if "summary" in observations:
            features = torch.cat([features, observations["summary"].flatten(1)], dim=-1)
        return features
