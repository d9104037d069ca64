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
import json
import math
import signal
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import yaml

from auvplan import files
from auvplan.agents import checkpoint
from auvplan.agents.config import TrainConfig, load_train_config, train_config_from_dict
from auvplan.agents.cores import paper_name
from auvplan.agents.trainer import EpisodeLog, Trainer, resolve_device
from auvplan.env import FleetEnv, Scenario
from auvplan.errors import ConfigError, InputError, OutputError
from auvplan.loaders import load_field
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


def run(
    field_path: Path,
    scenario_path: Path,
    run_dir: Path,
    *,
    config_path: Path | None = None,
    agent: str | None = None,
    episodes: int | None = None,
    seed: int | None = None,
    device: str = "auto",
    resume: bool = False,
    on_round: Callable[[Trainer, list[EpisodeLog]], None] | None = None,
    max_minutes: float | None = None,
) -> TrainResult:
    """Train (or continue training) one agent; see the module docstring.

    ``seed`` defaults to 0 for a new run and to the run's own seed on ``resume`` (another one is
    refused). The run folder is locked while the run goes on: a second run in it is refused.
    """
    run_dir = Path(run_dir)
    outputs = [run_dir / name for name in (CHECKPOINT, BEST, LOG, CONFIG, RUN)]
    files.refuse_inputs(outputs, {"field": Path(field_path), "scenario": Path(scenario_path), "config": config_path and Path(config_path)})
    with files.output_folder(run_dir, "run folder"):  # locked: one run at a time in a folder
        return _run(field_path, scenario_path, run_dir, config_path, agent, episodes, seed, device, resume, on_round, max_minutes)


def _run(field_path, scenario_path, run_dir: Path, config_path, agent, episodes, seed, device, resume, on_round, max_minutes) -> TrainResult:
    field = load_field(field_path)
    scenario = Scenario.from_yaml(scenario_path)
    field_hash = files.sha256(field_path)
    payload = _resumable(run_dir, resume, field_hash, scenario, agent, seed)
    if payload is not None:
        config, seed = train_config_from_dict(payload["config"]).with_overrides(episodes=episodes, max_minutes=max_minutes), int(payload["seed"])
    else:
        config, seed = load_train_config(config_path).with_overrides(agent, episodes, max_minutes), seed or 0
    trainer = Trainer(FleetEnv(field, scenario, n_envs=config.n_envs), config, seed, resolve_device(device))
    if payload is not None:
        checkpoint.check_compatible(payload, run_dir / CHECKPOINT, trainer.env.global_frames.shape[1:], scenario.n_auv)
        trainer.load_state_dict(payload["trainer"])
    else:
        _write_config(run_dir / CONFIG, config)
        files.write_text(run_dir / RUN, json.dumps({"agent": paper_name(config.network.core), "core": config.network.core,
                                                  "seed": seed, "scenario": scenario.name, "field_sha256": field_hash}))
    meta = {"config": plain(asdict(config)), "scenario": plain(asdict(scenario)), "seed": seed, "field_sha256": field_hash,
            "field_shape": list(trainer.env.global_frames.shape[1:]), "n_auv": scenario.n_auv,
            "agent": paper_name(config.network.core), "versions": files.package_versions()}
    log = _TrainLog(run_dir / LOG, keep=trainer.episodes)
    stopped = _loop(trainer, config, log, lambda: _save(run_dir / CHECKPOINT, trainer, meta),
                    lambda: _save(run_dir / BEST, trainer, meta, weights_only=True), on_round)
    best = run_dir / BEST if (run_dir / BEST).exists() else None
    return TrainResult(run_dir, trainer.episodes, run_dir / CHECKPOINT, stopped, trainer.updates, best, trainer.best_eval)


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


def _resumable(run_dir: Path, resume: bool, field_hash: str, scenario: Scenario, agent: str | None, seed: int | None) -> dict | None:
    """The checkpoint to continue from (with ``resume``), after checking it fits the inputs."""
    path = run_dir / CHECKPOINT
    if not resume:
        if path.exists():
            raise OutputError(f"{run_dir}: already holds a training run; pass --resume to continue it or choose another folder")
        return None
    payload = checkpoint.load(path)
    if payload["field_sha256"] != field_hash:
        raise InputError(f"{path}: was trained on another field (SHA-256 {payload['field_sha256'][:12]}…); resume needs the same field.nc")
    stored = {k: v for k, v in plain(payload["scenario"]).items() if k != "source"}
    if stored != {k: v for k, v in plain(asdict(scenario)).items() if k != "source"}:
        raise InputError(f"{path}: was trained on another scenario ({payload['scenario'].get('source')}); resume needs the same one")
    core = payload["config"]["network"]["core"]
    if agent is not None and agent != core:
        raise ConfigError(f"--agent {agent}: the run in {run_dir} trains '{core}'")
    if seed is not None and seed != int(payload["seed"]):
        raise ConfigError(f"--seed {seed}: the run in {run_dir} has seed {payload['seed']}; a resumed run keeps its seed (leave --seed out)")
    return payload


def _save(path: Path, trainer: Trainer, meta: dict, weights_only: bool = False) -> None:
    """checkpoint.pt (everything to resume) or, ``weights_only``, a policy: the online weights, episode and score."""
    if weights_only:
        state = {"online": trainer.online.state_dict(), "episode": trainer.episodes, "eval_reward": trainer.best_eval}
    else:
        state = trainer.state_dict()
    checkpoint.save(path, {**meta, "model_kwargs": trainer.online.kwargs, "trainer": state})


def _write_config(path: Path, config: TrainConfig) -> None:
    try:
        with files.atomic_path(path) as tmp:
            tmp.write_text(yaml.safe_dump(plain(asdict(config)), sort_keys=False))
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror})") from err


class _TrainLog:
    """train_log.csv, cut back to the first ``keep`` episodes when a run resumes."""

    def __init__(self, path: Path, keep: int):
        self.path = path
        rows = []
        if keep and path.exists():
            with path.open(newline="") as handle:
                rows = list(csv.DictReader(handle))[:keep]
        with files.atomic_path(path) as tmp, tmp.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, LOG_COLUMNS)
            writer.writeheader()
            writer.writerows(rows)

    def append(self, rows: list[EpisodeLog]) -> None:
        with self.path.open("a", newline="") as handle:
            csv.DictWriter(handle, LOG_COLUMNS).writerows(asdict(row) for row in rows)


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
