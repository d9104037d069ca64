from dataclasses import asdict, replace

import torch
from torch import nn

from auvplan.agents import cores
from auvplan.agents.config import TrainConfig
from auvplan.agents.networks import QNetwork
from auvplan.plot.figures import planner_colour
from auvplan.steps.report import planner_order
from tests.agents.conftest import TINY_NETWORK, tiny_env


class ToyCore(nn.Module):
    """A stateful toy: a running sum of a linear map of the inputs."""

    def __init__(self, in_features: int, hidden: int):
        super().__init__()
        self.map = nn.Linear(in_features, hidden)

    def initial_hidden(self, batch, device=None):
        return torch.zeros(batch, 1, self.map.out_features, device=device)

    def forward(self, x, hidden=None):
        h = self.map(x).cumsum(dim=1) + (hidden if hidden is not None else 0.0)
        return h, h[:, -1:]


def test_a_registered_core_builds_steps_and_appears_in_report_and_figures(monkeypatch):
    monkeypatch.setitem(cores.CORES, "toy", cores.Core("toy", "TOY-D3QN", "#123456", ToyCore))  # removed again after the test
    assert TrainConfig(network=replace(TINY_NETWORK, core="toy")).problems() == []  # the config check reads the table
    env = tiny_env(2)
    net = QNetwork(env.global_frames.shape[1:], 7, 81, {**asdict(TINY_NETWORK), "core": "toy"})
    assert isinstance(net.core, ToyCore)
    features = net.encode_global(torch.from_numpy(env.global_frames.copy()))
    (obs, _), hidden = env.reset(seed=0), net.initial_hidden(2 * env.n_auv)
    for _ in range(2):
        q, hidden = net.step(features, obs, hidden)
        obs, *_ = env.step(q.argmax(-1).numpy().reshape(2, env.n_auv))
    assert q.shape == (2 * env.n_auv, 81) and hidden.abs().sum() > 0
    assert "TOY-D3QN" in planner_order() and planner_colour("TOY-D3QN") == "#123456"


def test_the_paper_agents_are_in_the_table():
    assert {name: core.paper_name for name, core in cores.CORES.items()} == {"gru": "GE-D3QN", "lstm": "LE-D3QN", "rnn": "RE-D3QN", "none": "D3QN"}
