"""The ``auvplan`` command line: thin typer commands over :mod:`auvplan.steps`.

Each command parses its options, calls one plain function and prints a rich summary. Known
errors (:class:`~auvplan.errors.AuvplanError`) and usage errors become a one-line message and
exit code 2; ``AUVPLAN_DEBUG=1`` shows the traceback instead. SIGTERM is handled like Ctrl-C
(temporary files removed, exit 128 + signal number). Warnings of the libraries underneath
(numpy, torch, …) are shown only with ``-v``, one line each.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import logging
import os
import signal
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import typer
from rich.console import Console
from rich.logging import RichHandler
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from typer.core import TyperGroup

from auvplan import __version__, choices, files
from auvplan.errors import AuvplanError
from auvplan.summaries import assimilation_table, field_summary, field_table, metrics_table

try:  # typer ≥ 0.20 parses with its own copy of click
    from typer._click import exceptions as click_errors
except ImportError:  # pragma: no cover - older typer on click itself
    from click import exceptions as click_errors


class _OneLineErrors(TyperGroup):
    """Usage errors (missing or bad option, unknown command) as one line on stderr, exit code 2."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        try:
            with files.command_line(sys.argv[1:] if args is None else args):  # for the history attribute of the outputs
                code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except click_errors.NoArgsIsHelpError as err:  # `auvplan` alone: the help, as before
            if not standalone_mode:
                raise
            err.show()
            sys.exit(err.exit_code)
        except click_errors.ClickException as err:
            if not standalone_mode:
                raise
            command = err.ctx.command_path if isinstance(err, click_errors.UsageError) and err.ctx is not None else "auvplan"
            err_console.print(f"[bold red]error:[/] {escape(err.format_message())} (see {command} --help)", highlight=False, soft_wrap=True)
            sys.exit(err.exit_code)
        except typer.Abort:
            if not standalone_mode:
                raise
            err_console.print("[bold red]aborted[/]")
            sys.exit(1)
        if standalone_mode:
            sys.exit(code if isinstance(code, int) else 0)
        return code


T = TypeVar("T")

# options with a fixed set of values: listed in --help, completed by the shell, an unknown one refused in one line
Filter = Literal[choices.FILTERS]
Planner = Literal[choices.PLANNERS]
Core = Literal[choices.CORES]
Device = Literal[choices.DEVICES]
Resampler = Literal[choices.RESAMPLERS]
TimeMethod = Literal[choices.TIME_METHODS]
PathFormat = Literal[choices.PATH_FORMATS]


app = typer.Typer(
    cls=_OneLineErrors,
    name="auvplan",
    help="Adaptive observation planning for AUV fleets in the ocean observe–assimilate cycle.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)


_DEBUG_FLAG = {"on": False}  # --debug of the command being run (set by the callback for each invocation)


def _debug() -> bool:
    """Tracebacks instead of one-line errors: ``--debug`` or ``AUVPLAN_DEBUG=1``."""
    return _DEBUG_FLAG["on"] or os.environ.get("AUVPLAN_DEBUG", "") not in ("", "0")


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C's KeyboardInterrupt so that every cleanup (temporary files) runs."""

    signum = signal.SIGTERM


def _terminate(signum, _frame):
    raise Terminated


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises :class:`Terminated` while a command runs (main thread only)."""
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _log_warning(message, category, filename, lineno, file=None, line=None) -> None:
    logging.getLogger("auvplan.warnings").info("%s: %s (%s:%s)", category.__name__, str(message).strip().splitlines()[0], Path(filename).name, lineno)


@contextlib.contextmanager
def _quiet_library_warnings():
    """Warnings from the libraries underneath become informational log lines (shown with ``-v``)."""
    with warnings.catch_warnings():
        warnings.showwarning = _log_warning
        yield


def handle_errors(command: Callable) -> Callable:
    """Turn library errors into one line on stderr and exit code 2 (traceback with AUVPLAN_DEBUG=1);
    SIGINT and SIGTERM into exit 128 + the signal number, after every temporary file is removed."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            with _sigterm_as_interrupt(), _quiet_library_warnings():
                return command(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except AuvplanError as err:
            if _debug():
                raise
            err_console.print(f"[bold red]error:[/] {escape(str(err))}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt as err:
            signum = getattr(err, "signum", signal.SIGINT)
            err_console.print(f"[bold red]interrupted[/] ({signal.Signals(signum).name})")
            raise typer.Exit(128 + signum) from None
        except Exception as err:  # a bug, not a user error: still one line unless debugging
            if _debug():
                raise
            err_console.print(
                f"[bold red]internal error:[/] {type(err).__name__}: {escape(str(err))} (set AUVPLAN_DEBUG=1 for the traceback)",
                highlight=False, soft_wrap=True,
            )
            raise typer.Exit(1) from None

    return wrapper


def options_checked(config: T) -> T:
    """``config`` built from command-line options, validated; a problem names the option's flag."""
    from auvplan.schema import validated

    flags = {f.name: "--" + f.name.replace("_", "-") for f in dataclasses.fields(config)}
    return validated(config, "command line", flags=flags)


def filter_settings(method: str, propagation: bool = True, **options):
    """The window settings of filter ``method`` (a name in :data:`auvplan.da.methods.FILTERS`) with its options."""
    from auvplan.da.methods import make_filter
    from auvplan.da.window import Settings

    return Settings(options_checked(make_filter(method, **options)), propagation)


def _no_progress() -> bool:
    """No progress bar with ``-q`` or when stderr is no terminal (a bar there would leave an empty line before a refusal)."""
    return console.quiet or not err_console.is_terminal


@contextlib.contextmanager
def stage_progress(total: int | None, what: str):
    """A rich progress bar over ``total`` named stages; yields the callback that advances it."""
    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err_console, transient=True, disable=_no_progress()) as progress:
        task = progress.add_task(what, total=total)
        yield lambda stage: progress.update(task, advance=1, description=f"{what}: {stage}")


def _version(value: bool) -> None:
    if value:
        console.print(f"auvplan {__version__}")
        raise typer.Exit()


@app.callback()
def main_callback(
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version and exit.")] = False,
    verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Also print informational messages.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print errors only: no summaries, tables or warnings.")] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show the traceback of an error (as AUVPLAN_DEBUG=1 does).")] = False,
) -> None:
    """auvplan: decide where a fleet of AUVs should sample so that a forecast improves most."""
    if verbose and quiet:
        raise typer.BadParameter("give at most one of --verbose and --quiet")
    _DEBUG_FLAG["on"] = debug
    console.quiet = quiet
    logging.basicConfig(
        level=logging.ERROR if quiet else logging.INFO if verbose else logging.WARNING,
        format="%(message)s",
        handlers=[RichHandler(console=err_console, show_time=False, show_path=False, markup=False)],
        force=True,
    )


@app.command()
@handle_errors
def synth(
    out_dir: Annotated[Path, typer.Argument(help="Folder for forecast.nc, currents.nc, truth.nc, ensemble.nc.")],
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random draw; same seed, same files.")] = 0,
    resolution: Annotated[float, typer.Option(help="Grid spacing of forecast and truth, degrees.")] = 1 / 6,
    hours: Annotated[float, typer.Option(help="Length of the window, h (120 per cycle of auvplan cycle).")] = 120.0,
    layers: Annotated[int, typer.Option(help="Number of depth layers.")] = 32,
    members: Annotated[int, typer.Option(help="Ensemble members in ensemble.nc.")] = 32,
    overwrite: Annotated[bool, typer.Option(help="Replace existing files in OUT_DIR.")] = False,
) -> None:
    """Write a realistic synthetic South China Sea ocean (truth, forecast, ensemble, currents)."""
    from auvplan.contracts import SYNTH_FILES
    from auvplan.ocean.synth import STAGES, SynthConfig
    from auvplan.steps import synth as step

    config = options_checked(SynthConfig(seed=seed, resolution=resolution, layers=layers, members=members, hours=hours))
    with stage_progress(len(STAGES) + len(SYNTH_FILES), "synthetic ocean") as on_stage:
        written, rmse = step.run(out_dir, config, overwrite=overwrite, on_stage=on_stage)
    table = Table(
        title=f"synthetic ocean in {out_dir}",
        title_justify="left",
        caption=f"forecast RMSE against the truth (layer mean): {rmse:.3f} °C",
        caption_justify="left",
    )
    for column in ("file", "variables", "shape", "size"):
        table.add_column(column)
    for path, (variables, shape) in written.items():
        table.add_row(path.name, ", ".join(variables), shape, f"{path.stat().st_size / 2**20:.1f} MiB")
    console.print(table)


ChunksOption = Annotated[str | None, typer.Option(help="Work on dask blocks of this size, e.g. lat=64,lon=64 (or auto); needs auvplan\\[dask].")]
SchedulerOption = Annotated[str | None, typer.Option(help="Address of a dask.distributed scheduler to run the blocks on.")]
WorkersOption = Annotated[int | None, typer.Option(help="Run the blocks on a local dask cluster of this many worker processes.")]
TempRangeOption = Annotated[str, typer.Option(help="Plausible temperatures LO,HI (°C); values outside are refused as a decoding error.")]
WorkerMemoryOption = Annotated[str | None, typer.Option(help="Memory cap of each local worker, e.g. 2GB (default: share of the RAM).")]


@app.command()
@handle_errors
def prep(
    forecast: Annotated[
        list[Path],
        typer.Argument(help="3-D temperature forecast (NetCDF, CF or POM/CMEMS/HYCOM names); several files that split the time axis are combined."),
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="field.nc to write.")],
    currents: Annotated[
        list[Path] | None, typer.Option(help="Currents file (any regular grid; repeat for several); default: velocities in FORECAST if any.")
    ] = None,
    ensemble: Annotated[
        Path | None, typer.Option(help="Prior ensemble (member dim) on the forecast's grid and frames: adds the tables of the info reward.")
    ] = None,
    frames: Annotated[int, typer.Option(help="Number of output frames.")] = 21,
    interval: Annotated[str, typer.Option(help="Time between output frames (e.g. 6h, 90min).")] = "6h",
    time_method: Annotated[TimeMethod, typer.Option(help="Time interpolation between the forecast's frames.")] = "linear",
    land_value: Annotated[str, typer.Option(help="Land/seabed sentinel in the temperature, or 'none'.")] = "-10",
    temp_range: TempRangeOption = "-5,45",
    chunks: ChunksOption = None,
    scheduler: SchedulerOption = None,
    workers: WorkersOption = None,
    worker_memory: WorkerMemoryOption = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Turn a forecast into the planning field: frames, RankGauss, gradients, regridded currents."""
    from auvplan.parallel import cluster
    from auvplan.steps import prep as step

    options = options_checked(step.PrepOptions(frames=frames, interval=interval, time_method=time_method, land_value=_land_value(land_value),
                                               temp_range=_temp_range(temp_range)))
    blocks = _chunks(chunks, step.CHUNK_DIMS, scheduler, workers)
    with cluster(scheduler, workers, worker_memory), console.status(f"preparing {forecast[0].name}{' …' * (len(forecast) > 1)}…"):
        field = step.run(forecast, output, currents=currents, options=options, overwrite=overwrite, chunks=blocks, ensemble=ensemble)
    console.print(field_summary(field, output), highlight=False, soft_wrap=True)


def _chunks(text: str | None, dims: tuple[str, ...], scheduler: str | None, workers: int | None) -> dict | None:
    """Parsed ``--chunks``; ``auto`` when only a cluster is given (a cluster runs blocks)."""
    from auvplan.parallel import parse_chunks

    return parse_chunks(text if text is not None or (scheduler is None and workers is None) else "auto", dims)


def _temp_range(text: str) -> tuple[float, float]:
    from auvplan.errors import ConfigError

    try:
        low, high = (float(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"--temp-range must be LO,HI in °C (e.g. -5,45), got '{text}'") from None
    return low, high


def _land_value(text: str) -> float | None:
    from auvplan.errors import ConfigError

    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--land-value must be a number or 'none', got '{text}'") from None


@app.command()
@handle_errors
def train(
    field: Annotated[Path, typer.Option(help="field.nc from auvplan prep.")],
    scenario: Annotated[Path, typer.Option(help="Scenario YAML.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Run folder: checkpoint.pt, best.pt, train_log.csv, config.yaml.")],
    config: Annotated[Path | None, typer.Option(help="Training YAML (examples/train/); default: the paper's Table 1.")] = None,
    agent: Annotated[Core | None, typer.Option(help="Core: gru (GE-D3QN), lstm (LE-D3QN), rnn (RE-D3QN) or none (D3QN).")] = None,
    episodes: Annotated[int | None, typer.Option(help="Total episodes of the run (also when resuming).")] = None,
    seed: Annotated[int | None, typer.Option(min=0, help="Seed of every generator of the run (default 0; with --resume, the run's own).")] = None,
    device: Annotated[Device, typer.Option(help="Where to train: auto (CUDA when available), cpu or cuda.")] = "auto",
    resume: Annotated[bool, typer.Option(help="Continue the run in OUTPUT from its last checkpoint.")] = False,
    max_minutes: Annotated[float | None, typer.Option(help="Stop after this many minutes of training (the config's max_minutes).")] = None,
) -> None:
    """Train GE-D3QN or a baseline on a field and scenario; Ctrl-C saves a checkpoint."""
    import math

    from auvplan.steps import train as step

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True, disable=_no_progress()) as progress:  # transient: a refused run prints one line
        task = progress.add_task("training", total=None)

        def on_round(trainer, rows):
            loss = rows[-1].loss
            rate = trainer.env_steps / max(trainer.wall_time, 1e-9)
            progress.update(
                task, completed=trainer.episodes, total=trainer.config.episodes,
                description=(
                    f"episode {trainer.episodes} · fleet reward {rows[-1].fleet_reward:7.1f} · ε {rows[-1].epsilon:.3f} · "
                    f"loss {'—' if math.isnan(loss) else f'{loss:.3f}'} · {rate:,.0f} env-steps/s"
                ),
            )

        result = step.run(field, scenario, output, config_path=config, agent=agent, episodes=episodes, seed=seed, device=device,
                          resume=resume, on_round=on_round, max_minutes=max_minutes)
    best = f"; best policy {result.best} (ε = 0 fleet reward {result.best_eval:.1f})" if result.best else ""
    console.print(f"{result.episodes} episodes, {result.gradient_steps} gradient steps; checkpoint {result.checkpoint}{best}, "
                  f"log {result.run_dir / step.LOG}", highlight=False, soft_wrap=True)
    if result.stopped_by is not None:
        err_console.print(f"stopped by signal {result.stopped_by}: checkpoint saved; continue with --resume", highlight=False)
        raise typer.Exit(128 + result.stopped_by)


@app.command()
@handle_errors
def sweep(
    config: Annotated[Path, typer.Argument(help="Sweep YAML: field, scenarios, agents, seeds (examples/sweeps/).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Sweep folder: <scenario>/runs/<agent>-s<seed>/ per run, sweep.json.")],
    address: Annotated[str | None, typer.Option(help="Ray cluster to run on (e.g. auto or ray://head:10001); default: a local Ray.")] = None,
    workers: Annotated[int | None, typer.Option(help="CPUs of the local Ray (default: all cores).")] = None,
    local: Annotated[bool, typer.Option("--local", help="No Ray: run one after another in this process (debugging).")] = False,
) -> None:
    """Train a grid of (scenario, agent, seed) runs in parallel on Ray; rerun to resume."""
    from auvplan.steps import sweep as step

    columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=err_console, transient=True, disable=_no_progress()) as progress:
        task = progress.add_task("sweep", total=None)

        def on_run(status, finished, total):
            wall = "" if status.wall_s is None else f", {status.wall_s:.1f} s"
            detail = status.error or f"{status.episodes} episodes{wall}"
            progress.console.print(f"{escape(status.name)}: {status.status} ({escape(detail)})", highlight=False, soft_wrap=True)
            progress.update(task, completed=finished, total=total, description=f"sweep: {status.name}")

        result = step.run(config, output, address=address, workers=workers, local=local, on_run=on_run)
    table = Table(
        title=f"sweep in {output}", title_justify="left", caption=f"status of every run: {output / step.SWEEP_FILE}", caption_justify="left"
    )
    for column in ("scenario", "agent", "seed", "status", "episodes", "wall (s)", "error"):
        table.add_column(column, justify="right" if column in ("seed", "episodes", "wall (s)") else "left")
    for run in result.runs:
        style = {"failed": "red", "stopped": "yellow", "pending": "dim"}.get(run.status)
        wall = "—" if run.wall_s is None else f"{run.wall_s:.1f}"
        table.add_row(run.scenario, run.agent, str(run.seed), run.status, str(run.episodes or "—"), wall, escape(run.error or ""), style=style)
    console.print(table)
    if result.stopped_by is not None:
        err_console.print(f"stopped by signal {result.stopped_by}: checkpoints saved; rerun the same command to resume", highlight=False)
        raise typer.Exit(128 + result.stopped_by)
    if result.failed:
        err_console.print(f"[bold red]error:[/] {len(result.failed)} of {len(result.runs)} runs failed (see the table); "
                          "fix the cause and rerun the same command: finished runs are kept", highlight=False, soft_wrap=True)
        raise typer.Exit(2)


@app.command()
@handle_errors
def plan(
    field: Annotated[Path, typer.Option(help="field.nc from auvplan prep.")],
    scenario: Annotated[Path, typer.Option(help="Scenario YAML.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="paths.nc to write (plus PATHS.metrics.json).")],
    checkpoint: Annotated[Path | None, typer.Option(help="The learned planner: a run folder of auvplan train (its best.pt, else "
                                                         "checkpoint.pt) or a .pt file.")] = None,
    planner: Annotated[Planner | None, typer.Option(help="A baseline instead (info-greedy needs a field prepped with --ensemble).")] = None,
    truth: Annotated[Path | None, typer.Option(help="Nature run to sample temp_obs from; default: the forecast field.")] = None,
    obs_error: Annotated[float, typer.Option(help="Standard deviation of the observation noise, °C.")] = 0.1,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the planner and the observation noise.")] = 0,
    format: Annotated[PathFormat, typer.Option("--format", help="Also write waypoints: csv or geojson (nc is always written).")] = "nc",
    device: Annotated[Device, typer.Option(help="Device of a learned planner.")] = "cpu",
    overwrite: Annotated[bool, typer.Option(help="Replace existing outputs.")] = False,
) -> None:
    """Roll a learned policy or a baseline planner out into AUV paths with the paper's path metrics."""
    from auvplan.steps import plan as step

    formats = ("nc",) if format == "nc" else ("nc", format)
    result = step.run(field, scenario, output, checkpoint=checkpoint, planner=planner, truth=truth, obs_error=obs_error, seed=seed,
                      formats=formats, overwrite=overwrite, device=device)
    console.print(metrics_table(result.metrics, f"{result.paths.attrs['planner']} on {result.paths.attrs['scenario']}"))
    console.print("wrote " + ", ".join(str(p) for p in result.written), highlight=False, soft_wrap=True)


@app.command()
@handle_errors
def assimilate(
    prior: Annotated[Path, typer.Option(help="Prior ensemble (member dim) or a single forecast (perturbed into members).")],
    obs: Annotated[Path, typer.Option(help="paths.nc from auvplan plan (or any file of that format).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="analysis.nc to write.")],
    truth: Annotated[Path | None, typer.Option(help="Nature run: samples without temp_obs are taken from it, and the analysis is scored.")] = None,
    method: Annotated[Filter, typer.Option(help="Filter: lpf (localised PF), pf (bootstrap SIR) or letkf (auvplan.da.methods.FILTERS).")] = "lpf",
    members: Annotated[int | None, typer.Option(help="Members to use (default: all; 32 when perturbing a forecast).")] = None,
    obs_error: Annotated[float, typer.Option(help="Observation error standard deviation, °C.")] = 0.1,
    localization_km: Annotated[float, typer.Option(help="Horizontal localisation radius (taper reaches 0), km.")] = 50.0,
    localization_m: Annotated[float, typer.Option(help="Vertical localisation radius, m.")] = 100.0,
    propagation: Annotated[bool, typer.Option(help="Carry each analysis to the next frame with the tracer model.")] = True,
    resampling: Annotated[Resampler, typer.Option(help="pf: how particles are resampled.")] = "systematic",
    jitter: Annotated[float, typer.Option(help="pf/lpf: regularisation noise, in prior spreads.")] = 0.1,
    inflation: Annotated[float, typer.Option(help="letkf: multiplicative inflation.")] = 1.0,
    seed: Annotated[int, typer.Option(min=0, help="Seed of resampling, jitter and observation noise.")] = 0,
    compare: Annotated[list[Path] | None, typer.Option(help="More path sets to score on the same prior and truth.")] = None,
    temp_range: TempRangeOption = "-5,45",
    chunks: ChunksOption = None,
    scheduler: SchedulerOption = None,
    workers: Annotated[
        int | None, typer.Option(help="Run the local analyses and the propagation on a local dask cluster of this many worker threads.")
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Assimilate AUV samples into a prior ensemble and score the analysis against the truth."""
    from auvplan.loaders import CHUNK_DIMS
    from auvplan.parallel import cluster
    from auvplan.steps import assimilate as step

    settings = filter_settings(method, propagation, obs_error=obs_error, localization_km=localization_km, localization_m=localization_m,
                               jitter=jitter, inflation=inflation, resampling=resampling)
    blocks = _chunks(chunks, CHUNK_DIMS, scheduler, workers)
    sets = 1 + len(compare or [])
    # threads: the blocks are numpy work that releases the GIL, and threads need no copies of the ensemble
    with cluster(scheduler, workers, processes=False) as client, \
            stage_progress(None, f"assimilating {sets} path set{'s' * (sets > 1)} ({method})") as on_stage:
        scored = step.run(prior, obs, output, truth_path=truth, settings=settings, members=members, seed=seed, compare=compare or [],
                          overwrite=overwrite, on_frame=lambda k: on_stage(f"frame {k}"), chunks=blocks, client=client,
                          temp_range=_temp_range(temp_range))
    console.print(assimilation_table(scored, method))
    console.print(f"wrote {output}", highlight=False)


@app.command()
@handle_errors
def report(
    folders: Annotated[list[Path], typer.Argument(help="Folders with training runs, paths files and analyses (searched recursively).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Report folder: report.md and PNG figures.")],
    overwrite: Annotated[bool, typer.Option(help="Replace an existing report (and remove its figures this one does not draw).")] = False,
) -> None:
    """Figures and the paper's Tables 3, 5 and 7 (mean ± 95% CI over seeds, and best 3 of N)."""
    from auvplan.steps import report as step

    with console.status("drawing the report…"):
        path = step.run(folders, output, overwrite=overwrite)
    console.print(f"wrote {path} and its figures", highlight=False)


@app.command()
@handle_errors
def cycle(
    ocean: Annotated[Path, typer.Option(help="Folder from auvplan synth --hours 120·K: ensemble.nc (the forecast) and truth.nc.")],
    scenario: Annotated[Path, typer.Option(help="Scenario YAML (the AUVs' first starts).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder: cycles.csv and cycles.png.")],
    cycles: Annotated[int, typer.Option(help="Number of 120 h windows.")] = 2,
    checkpoint: Annotated[Path | None, typer.Option(help="checkpoint.pt: plan with the learned policy.")] = None,
    planner: Annotated[Planner | None, typer.Option(help="Or a baseline planner.")] = None,
    method: Annotated[Filter, typer.Option(help="Filter (auvplan.da.methods.FILTERS).")] = "lpf",
    members: Annotated[int | None, typer.Option(help="Ensemble members to use.")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of planners, noise and filters.")] = 0,
    overwrite: Annotated[bool, typer.Option(help="Replace an existing cycles.csv.")] = False,
) -> None:
    """The closed loop: plan on the forecast, sample the truth, assimilate, re-forecast, re-plan — K times."""
    from auvplan.steps import cycle as step

    settings = filter_settings(method)
    with console.status(f"cycling {cycles} windows…"):
        rows = step.run(ocean, scenario, output, cycles=cycles, checkpoint=checkpoint, planner=planner, settings=settings,
                        members=members, seed=seed, overwrite=overwrite)
    table = Table(title="RMSE against the truth per cycle (°C)", title_justify="left")
    for column in ("cycle", "strategy", "forecast", "analysis"):
        table.add_column(column, justify="right" if column != "strategy" else "left")
    for row in rows:
        table.add_row(str(row.cycle + 1), row.strategy, f"{row.rmse_forecast:.4f}", f"{row.rmse_analysis:.4f}")
    console.print(table)
    console.print(f"wrote {output / 'cycles.csv'} and {output / 'cycles.png'}", highlight=False)


@app.command()
@handle_errors
def scenario(
    path: Annotated[Path, typer.Argument(help="Scenario YAML (see examples/scenarios/).")],
    field: Annotated[Path | None, typer.Option(help="field.nc to check the starts against (land, seabed, region, obstacles).")] = None,
) -> None:
    """Check a scenario file (and, with --field, its starts against a field) and summarise it."""
    from auvplan.steps import scenario as step

    mission, env = step.run(path, field)
    obstacles = mission.obstacles
    table = Table(
        title=f"{mission.name}: {mission.description}", title_justify="left",
        caption=(
            f"currents {'on' if mission.currents else 'off'} · {len(obstacles.spheres)} spheres, {len(obstacles.cuboids)} cuboids, "
            f"{len(obstacles.dynamic)} dynamic cuboids · speed {mission.fleet.speed_kmh} km/h, Δt {mission.step_hours} h"
        ),
        caption_justify="left",
    )
    for column in ("AUV", "lon", "lat", "layer") + (("depth (m)", "water") if env else ()):
        table.add_column(column, justify="right")
    for i, (lon, lat, layer) in enumerate(mission.fleet.starts):
        extra = (f"{env.grid.to_geo(env.starts[i])['depth']:.0f}", "yes") if env else ()
        table.add_row(f"auv_{i}", f"{lon:.2f}", f"{lat:.2f}", f"{layer:g}", *extra)
    console.print(table)


@app.command()
@handle_errors
def info(path: Annotated[Path, typer.Argument(help="A NetCDF file written by auvplan (or any NetCDF).")]) -> None:
    """Summarise a NetCDF file: dimensions and the range of every variable."""
    from auvplan.ocean.ingest import open_dataset

    console.print(field_table(open_dataset(path, check_size=False), path))  # read block by block, however much a file declares


def main() -> None:
    """Entry point of the ``auvplan`` script and of ``python -m auvplan``."""
    app(prog_name="auvplan")
