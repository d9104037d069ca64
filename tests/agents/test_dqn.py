import math

import pytest
import torch

from auvplan.agents import dqn


def test_epsilon_schedule():
    assert dqn.epsilon(0, 1.0, 1e-4, 0.995) == pytest.approx(1.0)
    assert dqn.epsilon(1, 1.0, 1e-4, 0.995) == pytest.approx(1e-4 + (1 - 1e-4) * 0.995)
    assert dqn.epsilon(600, 1.0, 0.0, 0.995) == pytest.approx(0.995**600)
    assert dqn.epsilon(100_000, 1.0, 1e-4, 0.995) == pytest.approx(1e-4)
    steps_to_floor = math.log(0.012) / math.log(0.995)
    assert 40 * 20 < steps_to_floor < 45 * 20  # per step at 20 steps/episode: ~44 episodes


def test_double_dqn_target_by_hand():
    next_online = torch.tensor([[[1.0, 3.0, 2.0], [0.5, 0.1, 0.2]]])  # argmax: 1, then 0
    next_target = torch.tensor([[[10.0, 20.0, 30.0], [40.0, 50.0, 60.0]]])  # values taken: 20, 40 (not the max 30/60)
    rewards = torch.tensor([[1.0, 2.0]])
    dones = torch.tensor([[False, True]])
    y = dqn.double_dqn_targets(next_online, next_target, rewards, dones, gamma=0.9)
    torch.testing.assert_close(y, torch.tensor([[1.0 + 0.9 * 20.0, 2.0]]))


def test_targets_update_hard_and_soft():
    online, target = torch.nn.Linear(2, 1), torch.nn.Linear(2, 1)
    with torch.no_grad():
        online.weight.fill_(1.0), target.weight.fill_(0.0)
    dqn.update_target(target, online, tau=0.25)
    torch.testing.assert_close(target.weight, torch.full((1, 2), 0.25))
    dqn.update_target(target, online, tau=None)
    torch.testing.assert_close(target.weight, online.weight)
