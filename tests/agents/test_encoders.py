"""GE-D3QN's encoders for other learners (issue #26, item 2): a torch module and an SB3 features extractor."""

from dataclasses import asdict

import numpy as np
import pytest
import torch

from auvplan.agents.encoders import FleetEncoder
from auvplan.agents.networks import QNetwork
from auvplan.agents.trainer import torch_threads
from auvplan.env.gymnasium import JointFleetEnv
from tests.agents.conftest import TINY_NETWORK
from tests.env.conftest import scenario, varied_field

STARTS = [[112.5, 18.0, 5], [113.0, 18.6, 3]]


@pytest.fixture(scope="module")
def env():
    return JointFleetEnv(varied_field(), scenario(STARTS, currents=True))


def test_the_encoder_is_the_trained_networks_encoders_on_frames_by_index(env):
    frames = env.fleet.global_frames
    torch.manual_seed(0)
    net = QNetwork(frames.shape[1:], 7, 81, asdict(TINY_NETWORK))
    encoder = FleetEncoder.from_network(net, frames)
    assert encoder.features == 32 + 32 + 7 and "stacks" not in encoder.state_dict()  # the field is not saved as weights
    obs, _ = env.reset(seed=0)
    local, self_state = torch.as_tensor(obs["local"]), torch.as_tensor(obs["self"])  # (2 AUVs, ...)
    frame = torch.tensor([3, 7])  # one frame per AUV
    with torch.no_grad():
        out = encoder(frame, local, self_state)
        expected_global = net.encode_global(torch.as_tensor(frames))[frame]
        np.testing.assert_allclose(out[:, :32], expected_global, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(out[:, 32:64], net.local_encoder(local), rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(out[:, 64:], self_state)
        one_hot = torch.nn.functional.one_hot(frame, len(frames))  # TorchRL's encoding of a Discrete observation
        torch.testing.assert_close(encoder(one_hot, local, self_state), out)
        shared = encoder(torch.tensor([5]), local[None], self_state[None])  # one frame for an environment's AUVs
        assert shared.shape == (1, 2, 71)
        np.testing.assert_allclose(shared[0, :, :32], net.encode_global(torch.as_tensor(frames[5:6])).expand(2, -1), rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="trained on frames of shape"):
        FleetEncoder.from_network(net, frames[:, :, :5])


def test_sb3_ppo_learns_with_the_features_extractor(env, tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    monkeypatch.setenv("SB3_LOGDIR", str(tmp_path))
    from stable_baselines3 import PPO

    from auvplan.agents.sb3 import FleetFeaturesExtractor
    from auvplan.env.sb3 import FleetVecEnv

    vec = FleetVecEnv(varied_field(), scenario(STARTS, currents=True), num_envs=2, seed=0, observation="summary")
    kwargs = {"features_extractor_class": FleetFeaturesExtractor,
              "features_extractor_kwargs": {"global_frames": vec.vector.fleet.global_frames, "network": TINY_NETWORK}}
    with torch_threads(1):
        model = PPO("MultiInputPolicy", vec, n_steps=20, batch_size=40, n_epochs=1, seed=0, device="cpu", policy_kwargs=kwargs)
        before = [p.detach().clone() for p in model.policy.features_extractor.encoder.parameters()]
        model.learn(80)
    extractor = model.policy.features_extractor
    assert extractor.features_dim == 2 * 71 + 192
    assert any(not torch.equal(a, b) for a, b in zip(before, extractor.encoder.parameters()))  # the encoders learn
    obs = vec.reset()
    tensors, _ = model.policy.obs_to_tensor(obs)
    with torch.no_grad():
        features = extractor(tensors)
        expected = extractor.encoder(torch.as_tensor(obs["frame"]), tensors["local"], tensors["self"])
    np.testing.assert_allclose(features[:, :142], expected.flatten(1), rtol=1e-6)
    np.testing.assert_allclose(features[:, 142:], obs["summary"].reshape(2, -1), rtol=1e-6)
