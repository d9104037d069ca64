"""The typer application: one-line errors and exit codes, signals, warnings, the global options and the entry point.

Each command module of :mod:`auvplan.cli` registers its commands on :data:`app` and imports what
a command needs inside it, so that ``auvplan --help`` loads typer and rich alone.
"""

from __future__ import annotations

import contextlib
import functools
import os
import signal
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from typer.core import TyperGroup

from auvplan import invocation
from auvplan.cli.help import HelpCommand, suggestion
from auvplan.errors import AuvplanError

try:  # typer ≥ 0.20 parses with its own copy of click
    from typer._click import exceptions as click_errors
    from typer._click.globals import get_current_context
except ImportError:  # pragma: no cover - older typer on click itself
    from click import exceptions as click_errors
    from click.globals import get_current_context



class _OneLineErrors(TyperGroup):
    """Usage errors (missing or bad option, unknown command) as one line on stderr, exit code 2; the command line read
    as users write it (:meth:`normalised`)."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        given = list(sys.argv[1:] if args is None else args)
        args, lists = self.normalised(given)
        try:
            with invocation.command_line(given):  # for the history attribute of the outputs
                try:
                    code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
                except click_errors.MissingParameter as err:
                    if lists and err.param is not None and err.param.param_type_name == "argument":
                        err.message = (f"{' and '.join(lists)} took every file up to the next option; give "
                                       f"{str(err.param.name).upper()} before {lists[0]}")
                    raise
        except click_errors.NoArgsIsHelpError as err:  # `auvplan` alone: the help, as before
            if not standalone_mode:
                raise
            err.show()
            sys.exit(err.exit_code)
        except click_errors.ClickException as err:
            if isinstance(err, click_errors.BadParameter):
                err.message = suggestion(err.message, err.param)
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

    def normalised(self, args: list[str]) -> tuple[list[str], list[str]]:
        """``args`` as click parses them, and the list options that took more than one value.

        Two liberties users expect: the global flags (``-q``, ``-v``, ``--debug``) may follow the command
        (``auvplan prep f.nc -o field.nc -q``); they are moved before it. An option that may be repeated
        (``--currents``, ``--compare``, …) takes every value up to the next option: ``--currents a.nc b.nc``
        is ``--currents a.nc --currents b.nc``, not a second FORECAST. Everything after ``--`` is left as it is.
        """
        flags = {name for param in self.params if getattr(param, "is_flag", False) and not getattr(param, "is_eager", False)
                 for name in (*param.opts, *param.secondary_opts)}
        at = next((i for i, token in enumerate(args) if not token.startswith("-")), None)
        if at is None or args[at] not in self.commands:
            return args, []
        command = self.commands[args[at]]
        valued = {name: param for param in command.params if not getattr(param, "is_flag", True) for name in param.opts}
        own = {name for param in command.params for name in (*param.opts, *getattr(param, "secondary_opts", ()))}
        moved, rest, lists, i = [], [], [], at + 1
        while i < len(args):
            token = args[i]
            i += 1
            if token == "--":
                rest += args[i - 1:]
                break
            name = token.split("=", 1)[0] if token.startswith("--") else token
            if token in flags and token not in own:  # (a command's own -v, were there one, stays its own)
                moved.append(token)
                continue
            rest.append(token)
            if name not in valued:
                continue
            if name == token and i < len(args):  # its value is the next token
                rest.append(args[i])
                i += 1
            if valued[name].multiple:
                taken = 0
                while i < len(args) and not args[i].startswith("-"):
                    rest += [name, args[i]]
                    i, taken = i + 1, taken + 1
                if taken and name not in lists:
                    lists.append(name)
        return [*args[:at], *moved, args[at], *rest], lists


T = TypeVar("T")


class _App(typer.Typer):
    """A typer app whose commands write their help as :class:`~auvplan.cli.help.HelpCommand` does."""

    def command(self, *args, cls=None, **kwargs):
        return super().command(*args, cls=cls or HelpCommand, **kwargs)


app = _App(
    cls=_OneLineErrors,
    name="auvplan",
    help="Adaptive observation planning for AUV fleets in the ocean observe–assimilate cycle.",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # click's plain help: rich's help panels import markdown-it, a third of a help screen's time
    context_settings={"max_content_width": 120},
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
    import logging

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
                _check_numbers(kwargs)
                return command(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except AuvplanError as err:
            if _debug():
                raise
            err_console.print(f"[bold red]error:[/] {escape(str(err))}", highlight=False, soft_wrap=True)
            raise typer.Exit(2) from None
        except MemoryError:  # the machine's (or ulimit's) memory is a resource like a disk: one line, exit 2
            if _debug():
                raise
            err_console.print("[bold red]error:[/] out of memory: the command needs more memory than this machine (or its limit) "
                              "allows; ask for less (fewer --frames or --members, a smaller region) or read in blocks (--chunks)",
                              highlight=False, soft_wrap=True)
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


def _check_numbers(options: dict) -> None:
    """Every numeric option of the command finite and within :data:`auvplan.schema.MAGNITUDE` (a seed within
    0 … 2**32-1): the one bound of :func:`auvplan.schema.number_problems`, naming the option's flag."""
    numbers = {name: value for name, value in options.items() if isinstance(value, int | float) and not isinstance(value, bool)}
    if not numbers:
        return
    from auvplan.schema import check_number

    context = get_current_context(silent=True)
    flags = {param.name: param.opts[0] for param in context.command.params} if context is not None else {}
    for name, value in numbers.items():
        check_number(value, flags.get(name, "--" + name.replace("_", "-")))


def options_checked(config: T) -> T:
    """``config`` built from command-line options, validated; a problem names the option's flag."""
    import dataclasses

    from auvplan.schema import validated

    flags = {f.name: "--" + f.name.replace("_", "-") for f in dataclasses.fields(config)}
    return validated(config, "command line", flags=flags)


def filter_settings(method: str, propagation: bool = True, sensor: dict | None = None, **options):
    """The window settings of filter ``method`` (a name in :data:`auvplan.da.methods.FILTERS`) with the ``options`` given
    (None: not given, the filter's default) and the simulated ``sensor``'s values (checked by the caller); a given option the
    filter does not have is refused, naming its flag."""
    from auvplan.da.methods import make_filter
    from auvplan.da.observe import Sensor
    from auvplan.da.window import Settings

    given = {key: value for key, value in options.items() if value is not None}
    return Settings(options_checked(make_filter(method, f"--method {method}", **given)), propagation, Sensor(**(sensor or {})))


PROGRESS_SECONDS = 10.0  # outside a terminal: a progress line at least this often (AUVPLAN_PROGRESS_SECONDS), and at each tenth done


class Progress:
    """What a long command reports its progress to: a rich bar in a terminal, plain lines in a log, nothing with ``-q``.

    Outside a terminal (a batch job's log, a pipe) a line goes to stderr at every tenth of the total done and, between
    them, every :data:`PROGRESS_SECONDS` (``AUVPLAN_PROGRESS_SECONDS``), whether or not the command advanced::

        training: 120/1000 episodes (12 %), 0:01:23 elapsed, ETA 0:10:09 · episode 120 · fleet reward 312.4 …

    and one more when it ends (``done``). Nothing is printed before the first tenth or the first interval, so a refused
    command still prints its one line.
    """

    def __init__(self, what: str, total: float | None, unit: str):
        self.what, self.total, self.unit = what, total, unit
        self.completed, self.detail = 0.0, ""

    def update(self, *, completed: float | None = None, advance: float = 0.0, total: float | None = None, detail: str | None = None) -> None:
        """Set or advance the count, the total (when it becomes known) and the detail shown after it."""
        self.completed = (self.completed if completed is None else completed) + advance
        self.total = total if total is not None else self.total
        self.detail = self.detail if detail is None else detail
        self._changed()

    def print(self, message: str) -> None:
        """A line of its own (above the bar in a terminal)."""
        err_console.print(message, highlight=False, soft_wrap=True, markup=False)

    def _changed(self) -> None:
        pass

    def _close(self, finished: bool) -> None:
        pass


class _Bar(Progress):
    def __init__(self, what, total, unit):
        super().__init__(what, total, unit)
        from rich.progress import BarColumn, MofNCompleteColumn, SpinnerColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
        from rich.progress import Progress as RichProgress

        columns = (SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                   TimeRemainingColumn())
        self.bar = RichProgress(*columns, console=err_console, transient=True)  # transient: a refused run prints one line
        self.bar.start()
        self.task = self.bar.add_task(what, total=total)

    def print(self, message: str) -> None:
        self.bar.console.print(message, highlight=False, soft_wrap=True, markup=False)

    def _changed(self) -> None:
        description = f"{self.what}: {self.detail}" if self.detail else self.what
        self.bar.update(self.task, completed=self.completed, total=self.total, description=description)

    def _close(self, finished: bool) -> None:
        self.bar.stop()


class _Lines(Progress):
    def __init__(self, what, total, unit, interval: float, after: float = 0.0):
        import threading
        import time

        super().__init__(what, total, unit)
        self.clock, self.interval = time.monotonic, interval
        self.start = self.last = self.clock()
        self.tenths = 0  # tenths of the total already reported
        self.after, self.printed = after, False  # no line before `after` seconds (a quick run prints none)
        self.lock, self.stop = threading.Lock(), threading.Event()
        self.ticker = threading.Thread(target=self._tick, name="auvplan-progress", daemon=True)
        self.ticker.start()

    def _tick(self) -> None:
        while not self.stop.wait(self.interval / 4):
            with self.lock:
                if self.clock() - self.last >= self.interval:
                    self._line()

    def _changed(self) -> None:
        with self.lock:
            tenths = int(10 * self.completed / self.total) if self.total else 0
            if (self.tenths < tenths < 10) or self.clock() - self.last >= self.interval:  # the whole total: the closing line
                self.tenths = max(self.tenths, tenths)
                self._line()

    def _line(self, state: str = "") -> None:
        import datetime

        def clock(seconds: float) -> str:
            return str(datetime.timedelta(seconds=round(seconds)))

        elapsed = self.clock() - self.start
        if elapsed < self.after and not (state and self.printed):
            return
        self.printed = True
        unit = f" {self.unit}" if self.unit else ""
        if self.total:
            count = f"{self.completed:g}/{self.total:g}{unit} ({100 * self.completed / self.total:.0f} %)"
        else:
            count = f"{self.completed:g}{unit} done" if self.completed else ""
        parts = [part for part in (count, f"{clock(elapsed)} elapsed") if part]
        if self.total and 0 < self.completed < self.total and not state:  # none in the closing line (a run cut short by a time limit)
            parts.append(f"ETA {clock(elapsed * (self.total - self.completed) / self.completed)}")
        detail = f" · {self.detail}" if self.detail else ""
        self.print(f"{self.what}: {state}{', '.join(parts)}{detail}")
        self.last = self.clock()

    def _close(self, finished: bool) -> None:
        self.stop.set()
        self.ticker.join()
        if finished:
            with self.lock:
                self._line("done, ")


@contextlib.contextmanager
def progress(what: str, total: float | None = None, unit: str = "", after: float = 0.0):
    """The progress of a long command (every command's bar is made here): yields a :class:`Progress`.

    ``total`` may be None (a count without a total, or none at all) and given later with ``update(total=)``. Outside a
    terminal no line is printed before ``after`` seconds (nor before the interval, if shorter): a quick run prints none.
    """
    if console.quiet:
        reporter = Progress(what, total, unit)
    elif err_console.is_terminal:
        reporter = _Bar(what, total, unit)
    else:
        interval = float(os.environ.get("AUVPLAN_PROGRESS_SECONDS") or PROGRESS_SECONDS)
        reporter = _Lines(what, total, unit, interval, min(after, interval))
    finished = False
    try:
        yield reporter
        finished = True
    finally:
        reporter._close(finished)


@contextlib.contextmanager
def stage_progress(total: int | None, what: str, unit: str = ""):
    """:func:`progress` over ``total`` named stages; yields the callback ``on_stage(name)`` that advances it by one."""
    with progress(what, total, unit) as reporter:
        yield lambda stage: reporter.update(advance=1, detail=stage)


def print_table(table) -> None:
    """A result table on stdout: in a terminal at its width (a cell too wide wraps: the tables fold, never cut); outside one
    (a pipe, a log) plain, without colours, and as wide as the table needs, nothing cut at the 80 columns rich assumes there."""
    if console.is_terminal:
        console.print(table)
        return
    natural = console.measure(table, options=console.options.update(max_width=10_000)).maximum
    Console(width=max(console.width, natural), quiet=console.quiet, no_color=True, highlight=False).print(table)


def _version(value: bool) -> None:
    if value:
        from auvplan.version import package_version

        console.print(f"auvplan {package_version()}")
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
    import logging

    from rich.logging import RichHandler  # not at the top (nor logging): it pulls rich.traceback, which a help screen does not need

    handler = RichHandler(console=err_console, show_time=False, show_path=False, markup=False)
    if not verbose:  # a library's own log warnings (matplotlib's "Could not save font_manager cache", …) only with -v
        handler.addFilter(lambda record: record.name.split(".")[0] == "auvplan" or record.levelno >= logging.ERROR)
    logging.basicConfig(
        level=logging.ERROR if quiet else logging.INFO if verbose else logging.WARNING,
        format="%(message)s",
        handlers=[handler],
        force=True,
    )



def main() -> None:
    """Entry point of the ``auvplan`` script and of ``python -m auvplan``.

    A terminal or log whose encoding cannot show a character of a message or table ('·', '°', '×', 'Δ' in a latin-1 or
    ASCII locale) gets a '?' for it: printing never fails, so a command that wrote its outputs never exits 1 over its summary."""
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            stream.reconfigure(errors="replace")
    app(prog_name="auvplan")

