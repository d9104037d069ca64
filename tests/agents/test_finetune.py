"""auvplan/agents/finetune.py: a trained policy's short fine-tune on a new field (cycle --train-minutes)."""

import pytest
import torch

from auvplan.agents.checkpoint import ModelShape, RunRecord
from auvplan.agents.finetune import fine_tune
from auvplan.agents.trainer import Trainer
from auvplan.env.observation import SELF_FEATURES
from auvplan.errors import InputError
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config, tiny_env
from tests.env.conftest import scenario


def policy_and_record():
    config = tiny_config(eval_every=4)
    trainer = Trainer(tiny_env(), config, seed=0)
    for _ in range(2):
        trainer.train_round()
    shape = ModelShape(tuple(trainer.env.global_frames.shape[1:]), len(SELF_FEATURES), 81, config.network)
    return trainer.online, RunRecord(shape, n_auv=2, config=config)


def test_a_fine_tune_keeps_the_best_evaluated_policy_and_leaves_the_start_unchanged():
    network, record = policy_and_record()
    before = {name: tensor.clone() for name, tensor in network.state_dict().items()}
    tuned = fine_tune(network, record, east_is_better_field(), scenario(TINY_SCENARIO["starts"], fleet=TINY_SCENARIO["fleet"]), minutes=1e-4)
    assert tuned.episodes == record.config.n_envs  # the budget ran out after the first round: one round is always played
    assert tuned.reward_after >= tuned.reward_before  # never handed back worse than it started on the window's reward
    for name, tensor in network.state_dict().items():
        assert torch.equal(tensor, before[name]), name
    evaluated = Trainer(tiny_env(), record.config, seed=0)
    evaluated.online.load_state_dict(tuned.network.state_dict())
    assert evaluated.evaluate() == pytest.approx(tuned.reward_after)  # the network returned earns the reward reported


def test_a_fine_tune_needs_the_training_config_and_a_positive_budget():
    network, record = policy_and_record()
    field, fleet = east_is_better_field(), scenario(TINY_SCENARIO["starts"], fleet=TINY_SCENARIO["fleet"])
    with pytest.raises(InputError, match="no training config"):
        fine_tune(network, RunRecord(record.model_kwargs, n_auv=2), field, fleet, minutes=1.0)
    with pytest.raises(InputError, match="--train-minutes must be positive, got 0"):
        fine_tune(network, record, field, fleet, minutes=0)
