"""What a training sweep is made of: its configuration (the sweep YAML), the jobs of its grid and each run's status.

The records of ``auvplan sweep`` (:mod:`auvplan.steps.sweep` runs them): :class:`SweepConfig` as read
from the YAML and checked (``problems()``), :class:`Job` (one run's arguments), :class:`Outcome` and
:class:`RunStatus` (how a run ended, as sweep.json records it) and :class:`SweepResult`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

from auvplan.agents.cores import CORES
from auvplan.choices import DEVICES


@dataclass(frozen=True)
class SweepConfig:
    """The grid and how to run it, as read from the sweep YAML.

    Attributes
    ----------
    field
        field.nc from ``auvplan prep``.
    scenarios
        Scenario YAMLs; each run folder is under the scenario file's stem.
    agents
        Cores to train: ``gru``, ``lstm``, ``rnn``, ``none``.
    seeds
        Seeds (non-negative ints) of the runs.
    episodes
        Episode total of every run; default: the training config's.
    config
        Training YAML; default: the paper's Table 1.
    device
        ``auto``, ``cpu`` or ``cuda``. On Ray, ``auto`` means CUDA only with ``gpus_per_run``
        above 0 (Ray hides no GPU from a task that asked for none).
    cpus_per_run, gpus_per_run
        Ray resources of each run; the run's torch uses ``floor(cpus_per_run)`` threads (at
        least 1), also with ``local``.

    Paths are relative to the YAML file's folder; :func:`load_sweep_config` makes them absolute.
    """

    field: str
    scenarios: tuple[str, ...]
    agents: tuple[str, ...]
    seeds: tuple[int, ...]
    episodes: int | None = None
    config: str | None = None
    device: str = "auto"
    cpus_per_run: float = 1.0
    gpus_per_run: float = 0.0

    @property
    def threads(self) -> int:
        """Torch threads of one run."""
        return max(1, math.floor(self.cpus_per_run))

    def problems(self) -> list[str]:
        """Empty, unknown or repeated grid entries and scalars out of range, each starting with its key."""
        return list(self._grid_problems()) + list(self._value_problems())

    def _grid_problems(self):
        for key in ("scenarios", "agents", "seeds"):
            values = getattr(self, key)
            if not values:
                yield f"{key}: the grid needs at least one entry"
            labels = [Path(v).stem for v in values] if key == "scenarios" else list(values)
            if key == "scenarios":
                yield from (f"scenarios[{i}]: the file's stem '{label}' cannot name a folder inside the sweep folder; rename the file"
                            for i, label in enumerate(labels) if label.strip(".") == "" or label != Path(label).name)
            repeated = next((i for i, label in enumerate(labels) if label in labels[:i]), None)
            if repeated is not None:
                yield f"{key}[{repeated}]: '{labels[repeated]}' appears twice (run folders would clash)"
        for i, agent in enumerate(self.agents):
            if agent not in CORES:
                yield f"agents[{i}]: '{agent}' is not an agent (known: {', '.join(CORES)})"
        for i, seed in enumerate(self.seeds):
            if seed < 0:
                yield f"seeds[{i}]: must not be negative, got {seed}"

    def _value_problems(self):
        if self.episodes is not None and self.episodes < 1:
            yield f"episodes: must be at least 1, got {self.episodes}"
        if self.device not in DEVICES:
            yield f"device: must be one of {', '.join(DEVICES)}, got '{self.device}'"
        if not self.cpus_per_run > 0:
            yield f"cpus_per_run: must be positive, got {self.cpus_per_run:g}"
        if not self.gpus_per_run >= 0:
            yield f"gpus_per_run: must not be negative, got {self.gpus_per_run:g}"


@dataclass(frozen=True)
class Job:
    """Everything one training run needs: the arguments of :func:`train.run`."""

    field: Path
    scenario: Path
    config: Path | None
    agent: str
    seed: int
    run_dir: Path
    episodes: int
    device: str
    threads: int
    resume: bool = False


@dataclass
class Outcome:
    """How a run ended.

    ``status`` is ``pending``, ``done`` (trained here from scratch), ``resumed`` (continued to
    the total), ``skipped`` (finished before this sweep), ``stopped`` (a signal stopped it; the
    checkpoint is saved; ``signal`` says which) or ``failed`` (``error`` says why).
    """

    status: str = "pending"
    episodes: int | None = None
    wall_s: float | None = None
    error: str | None = None
    signal: int | None = None


@dataclass(kw_only=True)
class RunStatus(Outcome):
    """One run's entry in sweep.json: which run, where (relative to OUT_DIR), and its outcome."""

    scenario: str
    agent: str
    seed: int
    run_dir: str

    @property
    def name(self) -> str:
        """``<scenario>/<agent>-s<seed>``."""
        return f"{self.scenario}/{self.agent}-s{self.seed}"

    def record(self, outcome: Outcome) -> RunStatus:
        """Take over ``outcome``'s fields; return self."""
        for key, value in asdict(outcome).items():
            setattr(self, key, value)
        return self


@dataclass
class SweepResult:
    """What a sweep did: a status per run, in grid order."""

    out_dir: Path
    runs: list[RunStatus]

    @property
    def failed(self) -> list[RunStatus]:
        """The runs that failed."""
        return [r for r in self.runs if r.status == "failed"]

    @property
    def stopped_by(self) -> int | None:
        """The signal that stopped the sweep early, or None."""
        return next((r.signal for r in self.runs if r.signal is not None), None)
