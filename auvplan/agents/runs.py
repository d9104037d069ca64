"""A training run folder: field + scenario (+ config) → RUN_DIR/checkpoint.pt, train_log.csv, config.yaml,
run.json (and best.pt, the best policy of the ε = 0 evaluations, when the config asks for evaluations).

The one implementation behind ``auvplan train`` (:mod:`auvplan.steps.train`) and each run of
``auvplan sweep``.

Checkpoints are written atomically every ``checkpoint_every`` episodes, at the end, and when
SIGINT or SIGTERM arrives (the round in progress finishes first). ``resume`` continues from
the last checkpoint: the log is cut back to it and the run goes on exactly as if it had never
stopped (replay, counters, ε, generator states and optimiser are all in the checkpoint).
"""

from __future__ import annotations

import contextlib
import csv
import itertools
import math
import signal
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import xarray as xr
import yaml

from auvplan import files
from auvplan.agents import board, checkpoint
from auvplan.agents.config import TrainConfig, load_train_config
from auvplan.agents.cores import paper_name
from auvplan.agents.trainer import EpisodeLog, Trainer, auto_threads, free_cores, resolve_device, torch_threads
from auvplan.env import FleetEnv, Scenario
from auvplan.env.kinematics import N_ACTIONS
from auvplan.env.observation import SELF_FEATURES
from auvplan.errors import ConfigError, InputError, OutputError, brief, first_line
from auvplan.schema import plain

CHECKPOINT, BEST, LOG, CONFIG, RUN = "checkpoint.pt", "best.pt", "train_log.csv", "config.yaml", "run.json"
LOG_COLUMNS = [f.name for f in fields(EpisodeLog)]


@dataclass
class TrainResult:
    """What a training call did."""

    run_dir: Path
    episodes: int
    checkpoint: Path
    stopped_by: int | None  # the signal that stopped the run early, or None
    gradient_steps: int = 0
    best: Path | None = None  # best.pt, when evaluations ran
    best_eval: float = -math.inf  # its evaluation's mean fleet reward (−inf without evaluations)


@dataclass(frozen=True)
class Inputs:
    """What a run trains on: the opened ``field`` (:func:`auvplan.loaders.load_field`) and the file it came from
    (hashed into the run record), the scenario YAML and the training config (None: the defaults)."""

    field: xr.Dataset
    field_path: Path
    scenario_path: Path
    config_path: Path | None = None


@dataclass(frozen=True)
class Options:
    """How a run trains: overrides of the config (``agent``, ``episodes``, ``max_minutes``, ``threads``), the ``seed``
    (None: 0 for a new run, the run's own on a resume), the torch ``device`` and a ``tensorboard`` folder for each
    round's scalars. The intra-op torch ``threads`` are the config's when neither gives them, and a resumed run's own;
    with none anywhere they are chosen from the free cores (:func:`auvplan.agents.trainer.auto_threads`), and
    config.yaml and run.json record them."""

    agent: str | None = None
    episodes: int | None = None
    seed: int | None = None
    device: str = "auto"
    max_minutes: float | None = None
    tensorboard: Path | None = None
    threads: int | None = None


def run(inputs: Inputs, run_dir: Path, options: Options = Options(), *, resume: bool = False, restart: bool = False,
        on_round: Callable[[Trainer, list[EpisodeLog]], None] | None = None) -> TrainResult:
    """Train (or continue training) one agent into ``run_dir``; see the module docstring.

    A seed other than the run's own is refused on ``resume``. The run folder is locked while the run goes on: a
    second run in it is refused. A new run refuses a folder that already holds any of the run's files, unless
    ``restart`` (what ``auvplan sweep`` passes for a run stopped before its first checkpoint) lets it replace them.
    A new run that fails before its first checkpoint removes the files it wrote. With ``options.tensorboard``, each
    round's scalars also go to that folder (:mod:`auvplan.agents.board`; refused before anything is written when the
    tensorboard package is missing). ``on_round(trainer, rows)`` after each round of episodes.
    """
    if options.tensorboard is not None:
        board.writer_class()
    run_dir = Path(run_dir)
    outputs = [run_dir / name for name in (CHECKPOINT, BEST, LOG, CONFIG, RUN)]
    config_path = inputs.config_path and Path(inputs.config_path)
    files.refuse_inputs(outputs, {"field": Path(inputs.field_path), "scenario": Path(inputs.scenario_path), "config": config_path})
    with files.output_folder(run_dir, "run folder"):  # locked: one run at a time in a folder
        if not resume:
            _refuse_existing(run_dir, restart)
        return _run(inputs, run_dir, options, resume, on_round)


def _run(inputs: Inputs, run_dir: Path, options: Options, resume: bool, on_round) -> TrainResult:
    scenario = Scenario.from_yaml(inputs.scenario_path)
    field_hash = files.sha256(inputs.field_path)
    agent, seed, config_path = options.agent, options.seed, inputs.config_path
    loaded = _resumable(run_dir, resume, field_hash, scenario, agent, seed)
    if loaded is not None:
        config = loaded.record.config.with_overrides(episodes=options.episodes, max_minutes=options.max_minutes, threads=options.threads)
        seed = loaded.record.seed
    else:
        config, seed = load_train_config(config_path).with_overrides(agent, options.episodes, options.max_minutes, options.threads), seed or 0
    if config.threads is None:
        config = replace(config, threads=auto_threads(*free_cores()))
    env = FleetEnv(inputs.field, scenario, n_envs=config.n_envs)
    shape = checkpoint.ModelShape(env.global_frames.shape[1:], len(SELF_FEATURES), N_ACTIONS, config.network)
    checkpoint.check_trainable(shape, str(config_path or "the training config"))
    log = _TrainLog(run_dir / LOG, keep=(loaded.record.episodes or 0) if loaded is not None else 0)
    trainer = Trainer(env, config, seed, resolve_device(options.device))
    if loaded is not None:
        loaded.check_compatible(trainer.env.global_frames.shape[1:], scenario.n_auv)
        loaded.restore(trainer)
        log.start()
    else:
        _start(run_dir, config, {"seed": seed, "scenario": scenario.name, "field_sha256": field_hash, "threads": config.threads,
                                 "precision": trainer.precision}, log)
    meta = {"config": plain(asdict(config)), "scenario": plain(asdict(scenario)), "seed": seed, "field_sha256": field_hash,
            "field_shape": list(trainer.env.global_frames.shape[1:]), "n_auv": scenario.n_auv,
            "agent": paper_name(config.network.core), "versions": files.package_versions()}
    scalars = board.Board(options.tensorboard, trainer.episodes) if options.tensorboard is not None else None

    def report(trainer: Trainer, rows: list[EpisodeLog]) -> None:
        if scalars is not None:
            scalars.write(trainer, rows)
        if on_round is not None:
            on_round(trainer, rows)

    with (_removed_on_failure(run_dir, fresh=loaded is None), contextlib.closing(scalars) if scalars else contextlib.nullcontext(),
          torch_threads(config.threads)):
        stopped = _loop(trainer, config, log, lambda: _save(run_dir / CHECKPOINT, trainer, meta),
                        lambda: _save(run_dir / BEST, trainer, meta, weights_only=True), report)
    best = run_dir / BEST if (run_dir / BEST).exists() else None
    return TrainResult(run_dir, trainer.episodes, run_dir / CHECKPOINT, stopped, trainer.updates, best, trainer.best_eval)


def _refuse_existing(run_dir: Path, restart: bool) -> None:
    """A new run in ``run_dir``: refuse a checkpoint there, and (unless ``restart``) any other file of a run."""
    if (run_dir / CHECKPOINT).exists():
        raise OutputError(f"{run_dir}: already holds a training run; pass --resume to continue it or choose another folder")
    present = [name for name in (CONFIG, RUN, LOG, BEST) if (run_dir / name).exists()]
    if present and not restart:
        raise OutputError(f"{run_dir}: already holds {', '.join(present)} but no {CHECKPOINT}; a new run would replace them: "
                          "move them away or choose another folder")


def _start(run_dir: Path, config: TrainConfig, about: dict, log: _TrainLog) -> None:
    """The first files of a new run, config.yaml, run.json and the log's header, written together (or none)."""
    with files.transaction():
        _write_config(run_dir / CONFIG, config)
        files.write_json(run_dir / RUN, {"agent": paper_name(config.network.core), "core": config.network.core, **about}, indent=None)
        log.start()


@contextlib.contextmanager
def _removed_on_failure(run_dir: Path, fresh: bool) -> Iterator[None]:
    """A new run that fails (a full disk, an error) before its first checkpoint takes its files with it."""
    try:
        yield
    except BaseException:
        if fresh and not (run_dir / CHECKPOINT).exists():
            for name in (CONFIG, RUN, LOG, BEST):
                (run_dir / name).unlink(missing_ok=True)
        raise


def _loop(trainer: Trainer, config: TrainConfig, log: _TrainLog, save: Callable[[], None], save_best: Callable[[], None],
          on_round) -> int | None:
    """Rounds until the episode total or ``max_minutes`` is reached or a signal arrives; checkpoints on the way,
    best.pt whenever an evaluation beats the best so far."""
    limit_s = math.inf if config.max_minutes is None else config.max_minutes * 60.0
    with _stop_signals() as stop:
        while trainer.episodes < config.episodes and trainer.wall_time < limit_s and stop.signum is None:
            before = trainer.episodes
            n = min(config.n_envs, config.episodes - trainer.episodes)
            last = trainer.episodes + n >= config.episodes
            evaluate = config.eval_every is not None and (last or (trainer.episodes + n) // config.eval_every > before // config.eval_every)
            rows = trainer.train_round(n, evaluate=evaluate)
            with trainer.phase("io"):
                log.append(rows)
                if evaluate and rows[-1].eval_reward > trainer.best_eval:
                    trainer.best_eval = rows[-1].eval_reward
                    save_best()
                if trainer.episodes // config.checkpoint_every > before // config.checkpoint_every:
                    save()
            if on_round is not None:
                on_round(trainer, rows)
        with trainer.phase("io"):
            save()
        return stop.signum


def check_trained_on(record, path: Path, field_hash: str, scenario: Scenario) -> None:
    """Refuse a checkpoint ``record`` (at ``path``) trained on another field (by SHA-256) or another scenario (by content:
    every key but the file name) than the ones given: a resumed run, or a sweep's finished one, must be of these inputs."""
    if record.field_sha256 != field_hash:
        raise InputError(f"{path}: was trained on another field (SHA-256 {record.field_sha256[:12]}…); resume needs the same field.nc")
    if record.scenario != scenario:
        raise InputError(f"{path}: was trained on another scenario ({record.scenario.source}); resume needs the same one")


def _resumable(run_dir: Path, resume: bool, field_hash: str, scenario: Scenario, agent: str | None,
               seed: int | None) -> checkpoint.Checkpoint | None:
    """The checkpoint to continue from (with ``resume``), after checking it fits the inputs."""
    if not resume:
        return None
    path = run_dir / CHECKPOINT
    loaded = checkpoint.load(path)
    record = loaded.record.required(path, "a resumed run", "config", "scenario", "seed", "field_sha256", "episodes")
    check_trained_on(record, path, field_hash, scenario)
    if agent is not None and agent != record.core:
        raise ConfigError(f"--agent {agent}: the run in {run_dir} trains '{record.core}'")
    if seed is not None and seed != record.seed:
        raise ConfigError(f"--seed {seed}: the run in {run_dir} has seed {record.seed}; a resumed run keeps its seed (leave --seed out)")
    return loaded


def _save(path: Path, trainer: Trainer, meta: dict, weights_only: bool = False) -> None:
    """checkpoint.pt (everything to resume) or, ``weights_only``, a policy: the online weights, episode and score."""
    if weights_only:
        state = {"online": trainer.online.state_dict(), "episode": trainer.episodes, "eval_reward": trainer.best_eval}
    else:
        state = trainer.state_dict()
    checkpoint.save(path, {**meta, "model_kwargs": trainer.online.kwargs, "trainer": state})


def _write_config(path: Path, config: TrainConfig) -> None:
    with files.atomic_path(path) as tmp:  # (a failure: its OutputError)
        tmp.write_text(yaml.safe_dump(plain(asdict(config)), sort_keys=False))


class _TrainLog:
    """train_log.csv, cut back to the first ``keep`` episodes when a run resumes (a damaged log is refused)."""

    def __init__(self, path: Path, keep: int):
        self.path = path
        self.rows = _read_log(path, keep) if keep else []

    def start(self) -> None:
        """Write the header and the rows kept (atomically; inside a transaction, at its commit)."""
        with files.atomic_path(self.path) as tmp, tmp.open("w", newline="") as handle:  # (a failure: its OutputError)
            writer = csv.DictWriter(handle, LOG_COLUMNS)
            writer.writeheader()
            writer.writerows(self.rows)

    def append(self, rows: list[EpisodeLog]) -> None:
        try:
            with self.path.open("a", newline="") as handle:
                csv.DictWriter(handle, LOG_COLUMNS).writerows(asdict(row) for row in rows)
        except OSError as err:
            raise OutputError(f"{self.path}: cannot write ({files.reason(err)})") from err


def _read_log(path: Path, keep: int) -> list[dict]:
    """The first ``keep`` rows of a run's train_log.csv; one that is not text, has a foreign header or ragged rows
    is an :class:`InputError` (a resume would otherwise write a log no report can read)."""
    if not path.exists():
        return []
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            reader = csv.DictReader(handle)
            rows = list(itertools.islice(reader, keep))
            header = reader.fieldnames or []
    except (UnicodeDecodeError, csv.Error) as err:
        raise InputError(f"{path}: not a training log ({first_line(err, 80)}); move it away to resume") from None
    foreign = [name for name in header if name not in LOG_COLUMNS] or ([] if "fleet_reward" in header else ["(no fleet_reward)"])
    if foreign:
        raise InputError(f"{path}: not a training log of auvplan: column {brief(foreign[0])} is not one of {', '.join(LOG_COLUMNS)}")
    ragged = next((i for i, row in enumerate(rows) if None in row or None in row.values()), None)
    if ragged is not None:
        raise InputError(f"{path}: row {ragged + 2} does not have one value per column; the log is damaged")
    return rows


class _StopFlag:
    signum: int | None = None


@contextlib.contextmanager
def _stop_signals() -> Iterator[_StopFlag]:
    """SIGINT and SIGTERM set a flag instead of killing the run (main thread only)."""
    flag = _StopFlag()

    def handler(signum, _frame):
        flag.signum = signum

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread: signals stay as they are
            pass
    try:
        yield flag
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
