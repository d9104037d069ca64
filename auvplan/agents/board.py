"""TensorBoard scalars of a training run (``auvplan train --tensorboard DIR``), through ``torch.utils.tensorboard``.

``torch.utils.tensorboard`` writes its event files with the ``tensorboard`` package, which torch does
not install: without it, asking for TensorBoard is refused in one line before the run starts
(``pip install tensorboard``, or the ``tensorboard`` extra). One point per episode (the x-axis is the
episode number, as in train_log.csv):

============================ ===============================================================
tag                          value
============================ ===============================================================
``episode/fleet_reward``     the episode's fleet reward (ε-greedy play)
``episode/reward_per_auv``   the same over the AUVs
``eval/fleet_reward``        the mean fleet reward of the ε = 0 evaluation after a round
``train/loss``               the round's mean TD loss (once learning has started)
``train/epsilon``            ε of the round
``train/gradient_steps``     gradient steps so far
``throughput/env_steps_per_s`` environment steps (one fleet's move) per second of training
============================ ===============================================================
"""

from __future__ import annotations

import math
from pathlib import Path

from auvplan.errors import ConfigError

HINT = "pip install tensorboard (or the auvplan[tensorboard] extra)"


def writer_class():
    """``torch.utils.tensorboard.SummaryWriter``; a one-line :class:`ConfigError` when the tensorboard package is missing."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError as err:  # torch's message: "TensorBoard logging requires TensorBoard version 1.15 or above"
        raise ConfigError(f"--tensorboard: writing TensorBoard scalars needs the tensorboard package: {HINT}") from err
    return SummaryWriter


class Board:
    """The scalars of one run in ``folder``; a resumed run (``first_episode`` > 0) drops the events after its checkpoint.

    Parameters
    ----------
    folder
        The event files' folder (made if missing).
    first_episode
        Episodes already trained (a resumed run's checkpoint): events from later episodes are purged.
    """

    def __init__(self, folder: Path, first_episode: int = 0):
        try:
            self.writer = writer_class()(log_dir=str(folder), purge_step=first_episode or None)
        except OSError as err:
            raise ConfigError(f"--tensorboard {folder}: cannot write there ({err.strerror})") from err

    def write(self, trainer, rows) -> None:
        """The points of one round: ``rows`` (:class:`~auvplan.agents.trainer.EpisodeLog`) and the trainer's counters."""
        for row in rows:
            self.writer.add_scalar("episode/fleet_reward", row.fleet_reward, row.episode)
            self.writer.add_scalar("episode/reward_per_auv", row.mean_reward_per_auv, row.episode)
        last = rows[-1]
        if not math.isnan(last.eval_reward):
            self.writer.add_scalar("eval/fleet_reward", last.eval_reward, last.episode)
        if not math.isnan(last.loss):
            self.writer.add_scalar("train/loss", last.loss, last.episode)
        self.writer.add_scalar("train/epsilon", last.epsilon, last.episode)
        self.writer.add_scalar("train/gradient_steps", last.gradient_steps, last.episode)
        self.writer.add_scalar("throughput/env_steps_per_s", trainer.env_steps / max(trainer.wall_time, 1e-9), last.episode)

    def close(self) -> None:
        self.writer.close()
