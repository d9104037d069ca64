"""``auvplan train``: one training run folder, on a field.nc opened and checked here (:mod:`auvplan.agents.runs`,
which ``auvplan sweep`` runs too, writes the folder as the run goes: see :func:`auvplan.agents.runs.run` for its
files, checkpointing, signals and resuming)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from auvplan.agents import runs
from auvplan.agents.runs import BEST, CHECKPOINT, CONFIG, LOG, RUN, TrainResult
from auvplan.loaders import load_field

__all__ = ["BEST", "CHECKPOINT", "CONFIG", "LOG", "RUN", "TrainResult", "run"]


def run(field_path: Path, scenario_path: Path, run_dir: Path, *, config_path: Path | None = None, agent: str | None = None,
        episodes: int | None = None, seed: int | None = None, device: str = "auto", resume: bool = False,
        on_round: Callable | None = None, max_minutes: float | None = None, restart: bool = False, tensorboard: Path | None = None,
        threads: int | None = None) -> TrainResult:
    """Train (or continue training) one agent on ``field_path`` into ``run_dir``, the options as ``auvplan train``'s.

    ``seed`` defaults to 0 for a new run and to the run's own seed on ``resume``; ``on_round(trainer, rows)`` is
    called after each round of episodes; ``restart`` lets a new run replace the files of one stopped before its first
    checkpoint. The field is opened and checked before the run folder is touched.
    """
    inputs = runs.Inputs(load_field(field_path), Path(field_path), Path(scenario_path), config_path)
    options = runs.Options(agent, episodes, seed, device, max_minutes, tensorboard, threads)
    return runs.run(inputs, run_dir, options, resume=resume, restart=restart, on_round=on_round)
