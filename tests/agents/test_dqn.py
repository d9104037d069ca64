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


def test_n_step_targets_by_hand():
    next_online = torch.zeros(1, 3, 2)
    next_target = torch.tensor([[[5.0, 0.0], [6.0, 0.0], [7.0, 0.0]]])  # argmax of zeros: action 0
    rewards, dones = torch.tensor([[1.0, 2.0, 4.0]]), torch.tensor([[False, False, True]])
    y = dqn.double_dqn_targets(next_online, next_target, rewards, dones, gamma=0.5, n_step=2)
    # t=0: 1 + .5·2 + .25·Q(s_2)=.25·6; t=1: 2 + .5·4 (the episode ends); t=2: 4
    torch.testing.assert_close(y, torch.tensor([[1.0 + 1.0 + 1.5, 2.0 + 2.0, 4.0]]))


def test_masked_argmax_in_the_target():
    next_online = torch.tensor([[[1.0, 3.0, 2.0]]])
    next_target = torch.tensor([[[10.0, 20.0, 30.0]]])
    mask = torch.tensor([[[True, False, True]]])  # the online favourite (1) is blocked: take 2
    y = dqn.double_dqn_targets(next_online, next_target, torch.zeros(1, 1), torch.tensor([[False]]), 1.0, next_mask=mask)
    torch.testing.assert_close(y, torch.tensor([[30.0]]))


@pytest.mark.skipif(not torch.ops.mkldnn._is_mkldnn_bf16_supported(), reason="no bfloat16 on this CPU")
def test_bf16_loss_and_gradients_match_fp32():
    """bfloat16 keeps 8 mantissa bits (relative rounding 2^-9 ≈ 0.2 % per value); over the network's sums the errors
    partly cancel. Seen on one batch: loss within ~0.5 %, gradients within ~2 % in norm, cosine > 0.999. The bounds
    (2 %, 8 %, 0.99) leave room for other CPUs yet fail for a real bug (a wrong cast or layout changes the loss by far more)."""
    from auvplan.agents.trainer import Trainer
    from tests.agents.conftest import tiny_config, tiny_env

    trainer = Trainer(tiny_env(), tiny_config(), seed=0)
    for _ in range(2):
        trainer.replay.add(**trainer.play_round()[2])
    batch = trainer.batch_tensors(trainer.replay.sample(16))
    results = []
    for bf16 in (False, True):
        trainer.online.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss = dqn.td_loss(trainer.online, trainer.target, batch, trainer.global_frames, dqn.Objective(0.9))
        loss.backward()
        results.append((loss.item(), torch.cat([p.grad.flatten() for p in trainer.online.parameters()])))
    (loss32, grad32), (loss16, grad16) = results
    assert loss16 == pytest.approx(loss32, rel=0.02)
    assert (grad16 - grad32).norm() < 0.08 * grad32.norm()
    assert torch.nn.functional.cosine_similarity(grad16, grad32, dim=0) > 0.99


def test_terminal_last_observation_left_out_changes_nothing():
    """batch_tensors leaves out the terminal last observation: the loss is the one of the whole sequences, and the
    target network's Q-values passed in (as the trainer caches them over a reused batch) give it too."""
    from auvplan.agents.trainer import Trainer
    from tests.agents.conftest import tiny_config, tiny_env

    trainer = Trainer(tiny_env(), tiny_config(action_mask=True, n_step=3), seed=0)
    trainer.replay.add(**trainer.play_round()[2])
    sample = trainer.replay.sample(8)
    short = trainer.batch_tensors(sample)
    open_ended = sample._replace(dones=sample.dones.copy())
    open_ended.dones[:, -1] = False  # not every sequence ends done: all 21 observations are rebuilt
    full = {**trainer.batch_tensors(open_ended), "dones": short["dones"]}
    assert short["local"].shape[1] == 20 and full["local"].shape[1] == 21
    args = (trainer.online, trainer.target)
    objective = dqn.Objective(0.9, n_step=3, reward_scale=0.1)
    losses = [dqn.td_loss(*args, b, trainer.global_frames, objective) for b in (short, full)]
    torch.testing.assert_close(losses[0], losses[1])
    q_target = dqn.target_q(trainer.target, short, trainer.global_frames)
    torch.testing.assert_close(dqn.td_loss(*args, short, trainer.global_frames, objective, q_target=q_target), losses[0])
