"""A short fine-tune of a trained policy on a new field: what ``auvplan cycle --train-minutes M`` does with a
learned policy in every window, so the policy plans on the window's own forecast and information tables.

The run's training config is kept, with exploration at its final ε from the first round (the policy is
trained already), an ε = 0 evaluation after every round, and a budget of ``minutes`` of training time.
The policy returned is the best evaluated one, the starting policy included: a fine-tune never hands
back a policy that earns less on the window's reward than the one it started from.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import torch

from auvplan.agents.checkpoint import RunRecord
from auvplan.agents.networks import QNetwork
from auvplan.agents.trainer import Trainer, auto_threads, free_cores, torch_threads
from auvplan.env import FleetEnv, Scenario
from auvplan.errors import InputError


@dataclass(frozen=True)
class FineTune:
    """A fine-tuned policy: the network, the episodes played, and the ε = 0 fleet reward before and after (reward units)."""

    network: QNetwork
    episodes: int
    reward_before: float
    reward_after: float


def fine_tune(network: QNetwork, record: RunRecord, field, scenario: Scenario, minutes: float, seed: int = 0,
              device: torch.device | str = "cpu", threads: int | None = None) -> FineTune:
    """Train ``network`` (a policy with ``record``'s config) on ``field`` and ``scenario`` for ``minutes`` of training time.

    Parameters
    ----------
    network
        The policy to start from (left unchanged).
    record
        Its run record: the training config (required) and what the policy was trained for.
    field, scenario
        The field (a prepped ``xarray.Dataset``) and scenario to fine-tune on, e.g. a window's forecast and the
        fleet's current starts.
    minutes
        Training time, minutes (> 0); at least one round is played.
    seed
        Seed of the fine-tune's generators.
    threads
        Intra-op torch threads; None: chosen from the free cores (:func:`auvplan.agents.trainer.auto_threads`).
    """
    if record.config is None:
        raise InputError("the checkpoint has no training config; a fine-tune needs it")
    if not minutes > 0:
        raise InputError(f"--train-minutes must be positive, got {minutes}")
    config = replace(record.config, epsilon_initial=record.config.epsilon_final, max_minutes=minutes)
    trainer = Trainer(FleetEnv(field, scenario, n_envs=config.n_envs, seed=seed), config, seed, device)
    trainer.start_from(network)
    with torch_threads(threads or auto_threads(*free_cores())):
        best = before = trainer.evaluate()
        kept = copy.deepcopy(trainer.online)
        while trainer.episodes == 0 or trainer.wall_time < 60.0 * minutes:
            score = trainer.train_round(evaluate=True)[-1].eval_reward
            if score > best:
                best, kept = score, copy.deepcopy(trainer.online)
    return FineTune(kept.eval(), trainer.episodes, before, best)
