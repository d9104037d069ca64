from dataclasses import asdict

import pytest
import torch

from auvplan.agents.config import NetworkConfig
from auvplan.agents.cores import CORES
from auvplan.agents.networks import QNetwork, build_network, dueling, layer_stacks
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


@pytest.mark.parametrize("downsample", ["pool", "stride"])
def test_rebuilt_from_kwargs_alone(downsample):
    net = QNetwork((3, 10, 20, 30), 7, 81, {**asdict(TINY_NETWORK), "global_downsample": downsample})
    twin = build_network(net.kwargs)
    twin.load_state_dict(net.state_dict())
    x = (torch.randn(1, 4, 32), torch.randn(1, 4, 3, 5, 5, 5), torch.randn(1, 4, 7))
    torch.testing.assert_close(twin(*x)[0], net(*x)[0])


def test_layer_stacks_give_the_3d_convolution():
    """The first layer runs as a 2-D convolution over layer stacks: the 3-D convolution's sums, from raw frames or stacks."""
    torch.manual_seed(0)
    net = QNetwork((3, 10, 20, 30), 7, 81, asdict(TINY_NETWORK))
    frames = torch.randn(4, 3, 10, 20, 30)
    reference = net.global_encoder.fc(net.global_encoder.conv(frames))  # torch's Conv3d on the frames
    torch.testing.assert_close(net.encode_global(frames), reference, rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(net.encode_global(layer_stacks(frames)), net.encode_global(frames))
    stacks = layer_stacks(frames)
    assert stacks.shape == (4, 10, 20, 30, 3, 3)
    torch.testing.assert_close(stacks[:, 0, ..., 0], torch.zeros(4, 20, 30, 3))  # above the top layer: zero
    torch.testing.assert_close(stacks[:, 1, ..., 0], frames[:, :, 0].permute(0, 2, 3, 1))  # layer 1's upper neighbour is layer 0


@pytest.mark.parametrize("pools", [((1, 2, 2), (2, 2, 2)), ((2, 2, 2), (1, 2, 2))])
def test_strided_downsample_is_the_convolution_at_the_windows_first_cells(pools):
    """``global_downsample: stride``: each layer's output is the padded 3³ convolution kept at every window's first cell
    (layer stacks included, a depth stride too), with the pooled encoder's shapes."""
    torch.manual_seed(0)
    network = {**asdict(TINY_NETWORK), "global_pool": pools, "global_downsample": "stride"}
    net, pooled = QNetwork((3, 10, 19, 30), 7, 81, network), QNetwork((3, 10, 19, 30), 7, 81, {**network, "global_downsample": "pool"})
    frames = torch.randn(4, 3, 10, 19, 30)
    encoder = net.global_encoder
    x = frames
    for conv in encoder.conv[::2]:  # [conv, ReLU] per layer
        full = torch.nn.functional.conv3d(x, conv.weight, conv.bias, padding=1)
        x = torch.relu(full[:, :, :: conv.stride[0], :: conv.stride[1], :: conv.stride[2]])
    torch.testing.assert_close(net.encode_global(frames), encoder.fc(x), rtol=1e-4, atol=1e-5)
    assert x.shape == pooled.global_encoder.conv(frames).shape
    assert net.encode_global(frames).shape == pooled.encode_global(frames).shape == (4, 32)
