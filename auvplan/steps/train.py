"""``auvplan train``: one training run folder (:mod:`auvplan.agents.runs`, which ``auvplan sweep`` runs too).

``run(field_path, scenario_path, run_dir, *, config_path, agent, episodes, seed, device, resume,
on_round, max_minutes, tensorboard)`` trains (or continues) one agent into ``run_dir``; see
:func:`auvplan.agents.runs.run` for the files it writes, checkpointing, signals and resuming.
"""

from auvplan.agents.runs import BEST, CHECKPOINT, CONFIG, LOG, RUN, TrainResult, run

__all__ = ["BEST", "CHECKPOINT", "CONFIG", "LOG", "RUN", "TrainResult", "run"]
