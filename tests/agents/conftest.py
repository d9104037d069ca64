"""A tiny learnable task: gradients strong in the east half, weak in the west; 2 AUVs start mid-field."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.agents.config import NetworkConfig, TrainConfig
from auvplan.env import FleetEnv
from auvplan.schema import validated
from tests.env.conftest import make_field, scenario

TINY_NETWORK = NetworkConfig(
    core="gru", global_channels=(4, 8), global_pool=((1, 2, 2), (2, 2, 2)), global_features=32,
    local_channels=(8,), local_features=32, hidden=64, fc=64,
)


def east_is_better_field():
    field = make_field()
    score = np.full(field["dtemp_rg"].shape[1:], -2.5)
    score[:, :, 15:] = 2.5  # east half: r_grad 8; west half: r_grad -1
    field["dtemp_rg"].values[:] = score[None]
    return field


def tiny_config(core: str = "gru", **overrides) -> TrainConfig:
    base = dict(
        network=NetworkConfig(**{**TINY_NETWORK.__dict__, "core": core}), episodes=16, n_envs=4, learning_rate=1e-3,
        epsilon_decay=0.9, epsilon_final=0.02, batch_size=16, learning_starts=16, target_update_every=10,
        checkpoint_every=8, replay_capacity=20_000,
    )
    return validated(TrainConfig(**{**base, **overrides}), "test")


TINY_SCENARIO = {"starts": [[113.4, 17.6, 5], [113.4, 18.4, 5]], "fleet": {"heading_deg": 90.0}}


def tiny_env(n_envs: int = 4) -> FleetEnv:
    return FleetEnv(east_is_better_field(), scenario(TINY_SCENARIO["starts"], fleet=TINY_SCENARIO["fleet"]), n_envs=n_envs)


@pytest.fixture
def env() -> FleetEnv:
    return tiny_env()
