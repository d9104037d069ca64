"""``auvplan sweep CONFIG.yaml -o OUT_DIR``: a grid of (scenario, agent, seed) training runs.

Every run is one :func:`auvplan.agents.runs.run` call (what ``auvplan train`` does) writing its own RUN_DIR,
``OUT_DIR/<scenario stem>/runs/<agent>-s<seed>/`` (the Makefile's naming), so
``auvplan report OUT_DIR`` reads the result. Runs go in parallel as Ray tasks (a local Ray, or a
cluster's with ``address``), or one after another in this process (``local``).
``OUT_DIR/sweep.json`` records the configuration, the library versions, the inputs' SHA-256 and
each run's status; it is rewritten atomically whenever a run finishes.

Rerunning the same sweep completes it: a run whose checkpoint has reached the episode total is
skipped, one with an unfinished checkpoint is resumed, an absent or empty run folder starts
fresh. A finished run is never retrained, overwritten or deleted. A run that fails is recorded
with its one-line error and does not stop the others.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, replace
from pathlib import Path

from auvplan import files
from auvplan.agents import checkpoint
from auvplan.agents import runs as train
from auvplan.agents.config import load_train_config
from auvplan.agents.sweeps import Job, Outcome, RunStatus, SweepConfig, SweepResult
from auvplan.env import FleetEnv, Scenario
from auvplan.errors import AuvplanError, ConfigError, InputError, OutputError
from auvplan.loaders import load_field
from auvplan.schema import from_dict, load_yaml, plain

SWEEP_FILE = "sweep.json"
FORMAT = "auvplan-sweep/1"
# what a run folder holds before its first checkpoint: a run stopped that early starts afresh
EARLY_FILES = {train.CONFIG, train.RUN, train.LOG}
FINAL = ("done", "resumed", "skipped")


def load_sweep_config(path: str | Path) -> SweepConfig:
    """Read and check a sweep YAML; relative paths are resolved against its folder.

    Raises
    ------
    ConfigError
        Naming the file and the key, for an unknown key, a bad value, an unknown agent, a
        missing input file, a duplicate or an empty grid.
    """
    path = Path(path)
    source = str(path)
    raw = from_dict(SweepConfig, load_yaml(path), source)
    folder = path.resolve().parent

    def resolve(value: str, key: str) -> str:
        full = (folder / Path(value).expanduser()).resolve()
        if not full.is_file():
            raise ConfigError(f"{source}: {key}: {value}: no such file")
        return str(full)

    config = replace(
        raw,
        field=resolve(raw.field, "field"),
        scenarios=tuple(resolve(s, f"scenarios[{i}]") for i, s in enumerate(raw.scenarios)),
        config=None if raw.config is None else resolve(raw.config, "config"),
    )
    _check_inputs(config)
    return config


def _check_inputs(config: SweepConfig) -> None:
    """The training config, the scenarios and the field, as train would check them."""
    load_train_config(config.config).with_overrides(episodes=config.episodes)
    field = load_field(config.field)
    for path in config.scenarios:
        FleetEnv(field, Scenario.from_yaml(path))  # starts on water, currents present if needed, …


def run(
    config_path: str | Path,
    out_dir: str | Path,
    *,
    address: str | None = None,
    workers: int | None = None,
    local: bool = False,
    on_run: Callable[[RunStatus, int, int], None] | None = None,
) -> SweepResult:
    """Run (or complete) the sweep of ``config_path`` into ``out_dir``.

    Parameters
    ----------
    config_path
        Sweep YAML (see :class:`SweepConfig`).
    out_dir
        Output folder: ``<scenario stem>/runs/<agent>-s<seed>/`` per run and ``sweep.json``.
    address
        Ray cluster to connect to (``ray.init(address=...)``); default: start a local Ray.
    workers
        CPUs of the local Ray (default: ``os.cpu_count()``).
    local
        Run in this process, one run after another, without Ray.
    on_run
        Called as ``on_run(status, finished, total)`` whenever a run reaches its final status.

    Returns
    -------
    SweepResult
        The status of every run. Failed runs do not raise; a bad configuration does.
    """
    _check_options(address, workers, local)
    config = load_sweep_config(config_path)
    if not local and config.device == "cuda" and config.gpus_per_run <= 0:
        raise ConfigError(f"{config_path}: device: cuda on Ray needs gpus_per_run above 0")
    ray = None if local else import_ray()
    out_dir = Path(out_dir)
    inputs = {"sweep config": Path(config_path), "field": Path(config.field), "training config": config.config and Path(config.config)}
    files.refuse_inputs([out_dir / SWEEP_FILE], inputs | {f"scenario {Path(s).stem}": Path(s) for s in config.scenarios})
    files.make_folder(out_dir, "sweep folder")
    with files.locked(out_dir):  # one sweep at a time in a folder
        grid = _grid(config, out_dir, local)
        executor = {"mode": "local" if local else "ray", "address": address}
        ledger = _Ledger(out_dir / SWEEP_FILE, config, Path(config_path), [status for status, _ in grid], executor, on_run)
        jobs = _triage(grid, ledger.inputs["field"]["sha256"], ledger)
        ledger.write()
        if local:
            _run_serial(jobs, ledger)
        elif jobs:
            _run_ray(ray, jobs, config, Path(config_path), address, workers, ledger)
    return SweepResult(out_dir, ledger.runs)


def _check_options(address: str | None, workers: int | None, local: bool) -> None:
    if local and address:
        raise ConfigError("--local and --address: choose one (--local runs without Ray)")
    if workers is not None and (local or address):
        raise ConfigError("--workers sizes a local Ray; it does not apply with --local or --address")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")


def import_ray():
    """The ray module, or a :class:`ConfigError` saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError("sweeps run on Ray, which is not installed: pip install 'auvplan[ray]' (or pass --local)") from None
    return ray


def _grid(config: SweepConfig, out_dir: Path, local: bool) -> list[tuple[RunStatus, Job]]:
    """Every (scenario, agent, seed) run, in that order: its status entry and its job."""
    target = config.episodes or load_train_config(config.config).episodes
    device = "cpu" if config.device == "auto" and not local and config.gpus_per_run <= 0 else config.device
    train_config = None if config.config is None else Path(config.config)
    root = out_dir.resolve()  # Ray workers need not share this process's working directory
    grid = []
    for scenario in map(Path, config.scenarios):
        for agent in config.agents:
            for seed in config.seeds:
                run_dir = f"{scenario.stem}/runs/{agent}-s{seed}"
                job = Job(Path(config.field), scenario, train_config, agent, seed, root / run_dir, target, device, config.threads)
                grid.append((RunStatus(scenario=scenario.stem, agent=agent, seed=seed, run_dir=run_dir), job))
    return grid


def _triage(grid: list[tuple[RunStatus, Job]], field_hash: str, ledger: _Ledger) -> list[tuple[RunStatus, Job]]:
    """The runs left to train (fresh or resumed); finished runs are skipped, refused ones failed."""
    todo = []
    for status, job in grid:
        try:
            done = _progress(job, field_hash)
        except AuvplanError as err:
            ledger.finish(status.record(Outcome("failed", error=str(err))))
            continue
        if done is not None and done >= job.episodes:
            ledger.finish(status.record(Outcome("skipped", episodes=done)))
        else:
            todo.append((status, replace(job, resume=done is not None)))
    return todo


def _progress(job: Job, field_hash: str) -> int | None:
    """Episodes in the run folder's checkpoint (None: start fresh), after checking it is this run's."""
    path = job.run_dir / train.CHECKPOINT
    if not path.exists():
        extra = _foreign(job.run_dir) if job.run_dir.is_dir() else []
        if extra or (job.run_dir.exists() and not job.run_dir.is_dir()):
            raise OutputError(f"{job.run_dir}: holds {', '.join(extra) or 'a file'}, not a training run; move it away to train here")
        return None
    record = checkpoint.load(path).record.required(path, "a sweep's resume", "seed", "field_sha256", "scenario", "episodes")
    if (record.core, record.seed) != (job.agent, job.seed):
        raise InputError(f"{path}: holds a run of {record.core} with seed {record.seed}, not {job.agent} with seed {job.seed}; "
                         "it is left as it is")
    train.check_trained_on(record, path, field_hash, Scenario.from_yaml(job.scenario))  # (a scenario changed under its name too)
    return record.episodes


def _foreign(run_dir: Path) -> list[str]:
    """Names in a run folder without a checkpoint that a run stopped early would not leave there."""
    ours = EARLY_FILES | {train.CHECKPOINT}
    leftover = tuple(f".{name}." for name in ours)  # files.atomic_path's temporary files of a killed run
    return sorted(p.name for p in run_dir.iterdir()
                  if p.name not in EARLY_FILES and not (p.name.startswith(leftover) and p.name.endswith(".tmp")))


def train_job(job: Job) -> Outcome:
    """Run one job (in a Ray task or in-process) with ``job.threads`` torch threads; never raises for a failed run."""
    start = time.perf_counter()
    try:
        inputs = train.Inputs(load_field(job.field), job.field, job.scenario, job.config)
        options = train.Options(agent=job.agent, episodes=job.episodes, seed=job.seed, device=job.device, threads=job.threads)
        result = train.run(inputs, job.run_dir, options, resume=job.resume, restart=not job.resume)
    except Exception as err:  # a failed run must not take the sweep down: keep its one line
        outcome = Outcome("failed", error=_one_line(err))
    else:
        status = "stopped" if result.stopped_by is not None else "resumed" if job.resume else "done"
        outcome = Outcome(status, result.episodes, signal=result.stopped_by)
    outcome.wall_s = round(time.perf_counter() - start, 3)
    return outcome


def _one_line(err: BaseException) -> str:
    lines = str(err).strip().splitlines()
    message = lines[0] if lines else ""
    return message if isinstance(err, AuvplanError) else f"internal error: {type(err).__name__}: {message}"


def _run_serial(jobs: list[tuple[RunStatus, Job]], ledger: _Ledger) -> None:
    """One job after another in this process; a signal that stops a run stops the sweep."""
    for status, job in jobs:
        ledger.finish(status.record(train_job(job)))
        if status.signal is not None:
            return


def _run_ray(ray, jobs: list[tuple[RunStatus, Job]], config: SweepConfig, source: Path, address: str | None,
             workers: int | None, ledger: _Ledger) -> None:
    """Every job as a Ray task; outcomes are recorded in the order the runs finish."""
    with ray_session(address, workers):
        _check_resources(ray.cluster_resources(), config, source)
        ledger.executor["ray"] = ray.__version__
        task = ray.remote(num_cpus=config.cpus_per_run, num_gpus=config.gpus_per_run, max_retries=0)(train_job)
        pending = {task.remote(job): status for status, job in jobs}
        while pending:
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            status = pending.pop(ref)
            try:
                outcome = ray.get(ref)
            except ray.exceptions.RayError as err:  # the worker died (memory, lost node, …)
                outcome = Outcome("failed", error=f"ray: {_one_line(err)}")
            ledger.finish(status.record(outcome))


@contextlib.contextmanager
def ray_session(address: str | None = None, workers: int | None = None) -> Iterator[None]:
    """Connect to ``address`` or start a local Ray of ``workers`` CPUs; shut it down afterwards.

    A Ray already initialised in this process (by a caller, a notebook, a test) is used as it is
    and left running.
    """
    ray = import_ray()
    if ray.is_initialized():
        yield
        return
    options = {"address": address} if address else {"num_cpus": workers or os.cpu_count(), "include_dashboard": False}
    try:
        ray.init(**options, logging_level=logging.WARNING)
    except (ConnectionError, RuntimeError, ValueError) as err:
        where = f"--address {address}: cannot reach the Ray cluster" if address else "cannot start a local Ray"
        raise ConfigError(f"{where} ({_one_line(err)})") from err
    try:
        yield
    finally:
        ray.shutdown()


def _check_resources(resources: dict, config: SweepConfig, source: Path) -> None:
    """Refuse a run size Ray could never schedule (its tasks would wait forever)."""
    for key, resource, need in (("cpus_per_run", "CPU", config.cpus_per_run), ("gpus_per_run", "GPU", config.gpus_per_run)):
        have = resources.get(resource, 0)
        if need > have:
            raise ConfigError(f"{source}: {key}: {need:g} per run, but Ray has {have:g} in all")


class _Ledger:
    """sweep.json: the configuration, provenance and every run's status, rewritten atomically."""

    def __init__(self, path: Path, config: SweepConfig, source: Path, runs: list[RunStatus], executor: dict, on_run=None):
        self.path, self.runs, self.executor, self.on_run = path, runs, executor, on_run
        self.header = {"format": FORMAT, "source": str(source.resolve()), "config": plain(asdict(config)),
                       "versions": files.package_versions()}
        named = {"field": config.field, **{f"scenario_{Path(s).stem}": s for s in config.scenarios}}
        if config.config is not None:
            named["config"] = config.config
        self.inputs = {role: {"path": path, "sha256": files.sha256(path)} for role, path in named.items()}
        self.start, self.finished = time.perf_counter(), 0

    def finish(self, status: RunStatus) -> None:
        """Record that ``status`` is final: rewrite sweep.json and tell ``on_run``."""
        self.finished += 1
        self.write()
        if self.on_run is not None:
            self.on_run(status, self.finished, len(self.runs))

    def write(self) -> None:
        """Rewrite sweep.json atomically."""
        summary = {key: sum(r.status == key for r in self.runs) for key in ("pending", *FINAL, "stopped", "failed")}
        body = {**self.header, "executor": self.executor, "inputs": self.inputs, "summary": summary,
                "wall_s": round(time.perf_counter() - self.start, 3), "runs": [asdict(r) for r in self.runs]}
        files.write_json(self.path, body)
