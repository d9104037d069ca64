from dataclasses import asdict

import pytest
import torch

from auvplan.agents.config import NetworkConfig
from auvplan.agents.cores import CORES
from auvplan.agents.networks import QNetwork, build_network, dueling
from tests.agents.conftest import TINY_NETWORK


@pytest.mark.parametrize("core", list(CORES))
def test_shapes_through_each_core(core):
    network = asdict(NetworkConfig(**{**TINY_NETWORK.__dict__, "core": core}))
    net = QNetwork((3, 10, 20, 30), 7, 81, network)
    features = net.encode_global(torch.zeros(21, 3, 10, 20, 30))
    assert features.shape == (21, 32)
    q, hidden = net(features[None].expand(5, -1, -1), torch.zeros(5, 21, 3, 5, 5, 5), torch.zeros(5, 21, 7))
    assert q.shape == (5, 21, 81)
    if core == "none":
        assert hidden is None
    else:
        h = hidden[0] if core == "lstm" else hidden
        assert h.shape == (1, 5, 64)
        # the recurrent state carries information: stepping one at a time equals unrolling
        step_q, state = [], None
        for t in range(3):
            out, state = net(features[None, t : t + 1].expand(5, -1, -1), torch.zeros(5, 1, 3, 5, 5, 5), torch.zeros(5, 1, 7), state)
            step_q.append(out)
        torch.testing.assert_close(
            torch.cat(step_q, dim=1), net(features[None, :3].expand(5, -1, -1), torch.zeros(5, 3, 3, 5, 5, 5), torch.zeros(5, 3, 7))[0]
        )


def test_paper_size_global_input():
    net = QNetwork((3, 32, 51, 51), 7, 81, asdict(NetworkConfig()))
    assert net.encode_global(torch.zeros(2, 3, 32, 51, 51)).shape == (2, 256)


def test_dueling_combination():
    q = dueling(torch.tensor([[1.0]]), torch.tensor([[1.0, 2.0, 3.0]]))
    torch.testing.assert_close(q, torch.tensor([[0.0, 1.0, 2.0]]))  # 1 + A − mean(A) = 1 + A − 2
    shifted = dueling(torch.tensor([[1.0]]), torch.tensor([[11.0, 12.0, 13.0]]))
    torch.testing.assert_close(shifted, q)  # a constant in A is absorbed: V is identifiable


def test_rebuilt_from_kwargs_alone():
    net = QNetwork((3, 10, 20, 30), 7, 81, asdict(TINY_NETWORK))
    twin = build_network(net.kwargs)
    twin.load_state_dict(net.state_dict())
    x = (torch.randn(1, 4, 32), torch.randn(1, 4, 3, 5, 5, 5), torch.randn(1, 4, 7))
    torch.testing.assert_close(twin(*x)[0], net(*x)[0])
