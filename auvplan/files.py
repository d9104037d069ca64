"""Atomic writes, locks, the output guards, content hashes and provenance attributes shared by every step.

NetCDF outputs carry a CF ``history`` line (:func:`provenance`) and are stored in CF-1.8's
types (:func:`cf_encoding`).

A step claims its outputs before any work (:func:`claim`): each must be writable, must not be
one of the step's inputs (through symlinks, ``..`` or hard links) and must not be in use by
another auvplan process (an ``flock`` lock, or filelock's where there is no ``fcntl``, released when the
process ends however it ends).
Folders of outputs are made by :func:`make_folder`; files are written atomically.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import hashlib
import json
import math
import os
import platform
import shlex
import signal
import stat
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvplan import invocation
from auvplan.errors import ConfigError, InputError, OutputError, brief, first_line
from auvplan.version import package_version

if TYPE_CHECKING:  # the CLI imports this module at start: no numpy or xarray until a file is written
    import xarray as xr

try:  # POSIX: flock, on the folder itself or a lock file beside a file
    import fcntl
except ImportError:  # pragma: no cover - Windows: the portable locks of filelock (see locked)
    fcntl = None

_VERSIONED = ("numpy", "scipy", "xarray", "netCDF4", "pandas", "torch")


def sha256(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes, read in chunks; of a folder (a Zarr store), of each file's path within it
    (``/``-separated, NUL-terminated) and bytes, in the order of the sorted paths."""
    digest = hashlib.sha256()
    path = Path(path)
    members = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for member in members:
        if member != path:
            digest.update(member.relative_to(path).as_posix().encode("utf-8", "surrogateescape") + b"\0")
        with open(member, "rb") as handle:
            while block := handle.read(chunk):
                digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of Python and the scientific stack, for provenance."""
    from importlib.metadata import PackageNotFoundError, version  # not at the top: the CLI imports this module at start

    versions = {"python": platform.python_version(), "auvplan": package_version()}
    for name in _VERSIONED:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            continue
    return versions


def history(command: str) -> str:
    """A CF ``history`` line: the UTC time and the command that wrote the file (its command line when run
    from the ``auvplan`` CLI, e.g. ``2026-01-02T03:04:05Z: auvplan plan --field field.nc …``)."""
    stamp = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    args = invocation.current()
    return f"{stamp}: {shlex.join(('auvplan', *args)) if args is not None else f'auvplan {command} (called from Python)'}"


def provenance(command: str, options: Mapping[str, Any], inputs: Mapping[str, Path]) -> dict[str, str]:
    """Attributes recording how an output was made: a CF ``history`` line, command, options, versions, input hashes.

    Parameters
    ----------
    command
        The step that wrote the file, e.g. ``"prep"``.
    options
        Resolved options (JSON-serialisable after ``str`` fallback).
    inputs
        Role → path of every input file; each is hashed with SHA-256.
    """
    attrs = {
        "history": history(command),
        "auvplan_version": package_version(),
        "auvplan_command": command,
        "auvplan_options": json.dumps(dict(options), default=str, sort_keys=True),
        "auvplan_versions": json.dumps(package_versions(), sort_keys=True),
    }
    for role, path in inputs.items():
        attrs[f"input_{role}"] = Path(path).name
        attrs[f"input_{role}_sha256"] = sha256(path)
        check_unchanged(path)  # (after hashing: the hash is of the bytes the run read, or the run is refused)
    return attrs


_CLAIMED_INPUTS: contextvars.ContextVar[dict[str, tuple[int, ...]] | None] = contextvars.ContextVar("auvplan_claimed_inputs", default=None)


def _signature(path: str | os.PathLike) -> tuple[int, ...] | None:
    """What changes when a file is written in place or replaced: inode, size, modification and change times."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def check_unchanged(path: str | os.PathLike) -> None:
    """Refuse an input of the running step (:func:`claim`) that was written or replaced since the step started:
    its outputs would be made from the old bytes and record the new ones' hash."""
    key = str(Path(path).resolve())
    started = (_CLAIMED_INPUTS.get() or {}).get(key)
    if started is not None and _signature(path) != started:
        raise InputError(f"{path}: changed while this run read it; nothing was written; run again once nothing else writes it")


def special_kind(path: str | os.PathLike) -> str | None:
    """What ``path`` is when it is neither a regular file nor a folder (after symlinks): ``"a FIFO"``, ``"a device"``,
    ``"a socket"``; None for a regular file, a folder, or nothing there. Reading a FIFO blocks for ever, and replacing
    a device by a file (``-o /dev/null --overwrite`` as root) breaks the system: inputs and outputs must be regular files."""
    try:
        mode = os.stat(path).st_mode
    except (OSError, ValueError):
        return None
    if stat.S_ISREG(mode) or stat.S_ISDIR(mode):
        return None
    return "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"


def exists(path: str | os.PathLike) -> bool:
    """Whether anything is at ``path``, a dangling symlink included (an output there would replace the link)."""
    return os.path.lexists(path)


def check_writable(path: Path, overwrite: bool) -> None:
    """Fail early, before any work, if ``path`` cannot or must not be written.

    Raises
    ------
    OutputError
        If something is at ``path`` (a dangling symlink too) and ``overwrite`` is false, it is a
        FIFO, device or socket (:func:`special_kind`), the parent folder is missing, or it is
        not writable.
    """
    check_name(path)
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, expected a file name")
    if (kind := special_kind(path)) is not None:
        raise OutputError(f"{path}: is {kind}, not a regular file; auvplan writes regular files only (choose a file name)")
    if exists(path) and not overwrite:
        raise OutputError.naming(f"{path}: already exists; pass {{overwrite}} to replace it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{path}: folder {parent} is not writable")


# bytes auvplan adds to an output's name for its temporary, lock and set-aside files (".NAME.XXXXXXXX.tmp")
NAME_OVERHEAD = 16


def check_name(path: Path) -> None:
    """Refuse an output name that is not UTF-8 (NetCDF, JSON and the messages need it) or that is too long for
    the file system once auvplan's temporary-file affixes (:data:`NAME_OVERHEAD`) are added."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise OutputError(f"{path}: the file name is not valid UTF-8; choose a name in UTF-8") from None
    parent = path.parent if str(path.parent) else Path(".")
    try:
        limit = os.pathconf(parent, "PC_NAME_MAX") if parent.is_dir() and hasattr(os, "pathconf") else 255  # (no pathconf on Windows)
    except (OSError, ValueError):
        limit = 255
    if len(os.fsencode(path.name)) + NAME_OVERHEAD > limit:
        raise OutputError(f"{str(path)[:80]}…: the file name is too long ({len(os.fsencode(path.name))} bytes; the file system allows "
                          f"{limit}, and auvplan needs {NAME_OVERHEAD} more for its temporary files)")


def refuse_existing(paths: Iterable[Path]) -> None:
    """Raise an :class:`OutputError` for the first of ``paths`` that exists (an output that would replace it needs --overwrite)."""
    for path in paths:
        if exists(path):
            raise OutputError.naming(f"{path}: already exists; pass {{overwrite}} to replace it")


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two paths name one file: the same inode (hard links, symlinks) or, for a file not yet
    there, the same resolved path (``..`` and symlinked folders resolved)."""
    a, b = Path(a), Path(b)
    with contextlib.suppress(OSError):
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    return a.resolve() == b.resolve()


def refuse_inputs(outputs: Iterable[Path], inputs: Mapping[str, Path | None]) -> None:
    """Raise an :class:`OutputError` if any output is one of the inputs (role → path; None skipped).

    Every step calls this for every output and every input before any work, so no output ever
    replaces a file the step reads, even with ``--overwrite``.
    """
    for output in outputs:
        for role, source in inputs.items():
            if source is not None and same_file(output, source):
                spelled = "" if Path(source) == Path(output) else f" ({source})"
                raise OutputError(f"{output}: is also the {role} input{spelled}; write to another file")


_HELD: set[str] = set()  # the locks this process holds, by resolved path (a second claim in-process is refused too)


@contextlib.contextmanager
def locked(path: str | os.PathLike) -> Iterator[None]:
    """Hold an exclusive lock on ``path`` while the block runs.

    On POSIX an ``flock``: a folder is locked itself (nothing is written into it); a file ``X``
    through ``.X.lock`` beside it, removed again on release. The kernel drops the lock when the
    process ends, even by ``kill -9``, so a crash never strands a stale lock (at most an unlocked
    ``.X.lock`` file, which the next run takes over). Where there is no ``fcntl`` (Windows), the
    lock is :mod:`filelock`'s on ``.X.lock`` beside the file or the folder, which the system also
    drops with the process.

    Raises
    ------
    OutputError
        If another process (or this one) holds the lock.
    """
    path = Path(path)
    folder = path.is_dir()
    portable = fcntl is None
    target = path if folder and not portable else path.parent / f".{path.name}.lock"
    key = str(target.resolve())
    busy = OutputError(f"{path}: is in use by another auvplan run; wait for it to finish or choose another {'folder' if folder else 'file'}")
    if key in _HELD:
        raise busy
    release = _portable_lock(path, target, busy) if portable else _flock(path, target, folder, busy)
    _HELD.add(key)
    try:
        yield
    finally:
        _HELD.discard(key)
        release()


def _flock(path: Path, target: Path, folder: bool, busy: OutputError) -> Callable[[], None]:
    """Take the ``flock`` of :func:`locked` on ``target`` (the folder, or the lock file beside ``path``); return its release."""
    while True:
        try:
            fd = os.open(target, os.O_RDONLY | os.O_DIRECTORY) if folder else os.open(target, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise OutputError(f"{path}: cannot lock ({err.strerror or err})") from err
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno in (errno.EWOULDBLOCK, errno.EACCES):
                raise busy from None
            raise OutputError(f"{path}: cannot lock ({err.strerror or err})") from err
        # the lock file may have been removed by its previous holder between our open and our lock
        if folder or _same_inode(fd, target):
            break
        os.close(fd)

    def release() -> None:
        if not folder:
            with contextlib.suppress(OSError):
                os.unlink(target)
        os.close(fd)

    return release


def _portable_lock(path: Path, target: Path, busy: OutputError) -> Callable[[], None]:
    """Take :mod:`filelock`'s lock on the lock file ``target`` beside ``path`` (where there is no ``fcntl``); return its release.
    filelock decides what becomes of the lock file on release (on Windows it is removed)."""
    import filelock

    lock = filelock.FileLock(target, timeout=0, thread_local=False)
    try:
        lock.acquire()
    except filelock.Timeout:
        raise busy from None
    except OSError as err:
        raise OutputError(f"{path}: cannot lock ({err.strerror or err})") from err
    return lock.release


def _same_inode(fd: int, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(fd), os.stat(path))
    except OSError:
        return False


@contextlib.contextmanager
def claim(outputs: Iterable[Path], inputs: Mapping[str, Path | None] | None = None, overwrite: bool = False) -> Iterator[None]:
    """Check and lock the files a step will write, for the duration of the step.

    Each output must be writable (:func:`check_writable`), must not be an input
    (:func:`refuse_inputs`) and must not be written by another run at the same time
    (:func:`locked`); an input written or replaced while the step runs is refused when its hash is
    recorded (:func:`check_unchanged`). ``overwrite`` must be a bool (the Python API's ``overwrite="no"`` is refused, not read as true).
    """
    if not isinstance(overwrite, bool):
        raise ConfigError(f"overwrite: expected True or False, got {brief(overwrite)}")
    outputs = [Path(p) for p in outputs]
    for output in outputs:
        check_writable(output, overwrite)
    refuse_inputs(outputs, inputs or {})
    started = {str(Path(p).resolve()): sig for p in (inputs or {}).values() if p is not None and (sig := _signature(p)) is not None}
    token = _CLAIMED_INPUTS.set((_CLAIMED_INPUTS.get() or {}) | started)  # for check_unchanged
    with contextlib.ExitStack() as stack:
        stack.callback(_CLAIMED_INPUTS.reset, token)
        for output in outputs:
            stack.enter_context(locked(output))
        for output in outputs:  # again under the lock: a run that finished meanwhile may have written it
            check_writable(output, overwrite)
        yield


def make_folder(path: str | os.PathLike, what: str = "output folder") -> Path:
    """Create folder ``path`` (and its parents) or raise one :class:`OutputError` saying why not."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: exists and is not a folder; the {what} must be a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"{path}: cannot create the {what} ({err.strerror or err})") from err
    return path


@contextlib.contextmanager
def output_folder(path: str | os.PathLike, what: str = "output folder", lock: bool = True) -> Iterator[Path]:
    """:func:`make_folder` and, with ``lock``, hold its lock (:func:`locked`) while the block runs.

    A folder made here is removed again when the block fails while the folder is still empty,
    so a refused or failed run leaves no empty folder behind.
    """
    path = Path(path)
    created = not path.exists()
    make_folder(path, what)
    try:
        with locked(path) if lock else contextlib.nullcontext():
            yield path
    except BaseException:
        if created:
            with contextlib.suppress(OSError):
                path.rmdir()  # only while empty
        raise


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    Nothing is left behind on failure, so a crash never leaves a half-written output; an OSError
    while writing (a full disk) is an :class:`OutputError` naming ``path``. Inside a :func:`transaction`
    the rename waits for the transaction's commit, with every other output of it.
    """
    path = Path(path)
    try:
        handle, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({reason(err)})") from err
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        yield tmp
        active = _TRANSACTION.get()
        if active is not None:
            active.stage(tmp, path)
        else:
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the user's usual mode
            os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({reason(err)})") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


class Transaction:
    """Outputs that belong together (paths.nc and its metrics, a report and its figures, a run folder's first
    files): each is written to a temporary file, and all are renamed onto their names together at the end.

    Use :func:`transaction`; writers that go through :func:`atomic_path` join the active one by themselves.
    """

    def __init__(self) -> None:
        self.staged: list[tuple[Path, Path]] = []  # (temporary file, target)

    def stage(self, tmp: Path, target: Path) -> None:
        """Rename ``tmp`` onto ``target`` at the commit (``tmp`` is removed if the transaction fails)."""
        self.staged.append((Path(tmp), Path(target)))

    def discard(self) -> None:
        """Remove every staged temporary file; no target is touched."""
        for tmp, _ in self.staged:
            tmp.unlink(missing_ok=True)
        self.staged.clear()

    def commit(self) -> None:
        """Rename every staged file onto its target, all or none: SIGINT and SIGTERM wait until the renames are
        done, and a failed rename puts back what the earlier ones replaced."""
        done: list[tuple[Path, Path | None]] = []  # (target, the file it replaced, moved aside)
        target = self.staged[0][1] if self.staged else None
        with _signals_held():
            try:
                for tmp, target in self.staged:  # (the target in hand names a failure)
                    os.chmod(tmp, 0o666 & ~_umask())
                    aside = None
                    if exists(target):
                        aside = target.with_name(f".{target.name}.{os.getpid()}.old")
                        os.replace(target, aside)
                    done.append((target, aside))
                    os.replace(tmp, target)
            except BaseException as err:
                _roll_back(done)
                self.discard()
                if isinstance(err, OSError):
                    raise OutputError(f"{target}: cannot write ({reason(err)}); no output of this run was replaced") from err
                raise
            for _, aside in done:
                if aside is not None:
                    aside.unlink(missing_ok=True)
        self.staged.clear()


def _roll_back(done: list[tuple[Path, Path | None]]) -> None:
    """Undo the renames of a failed commit, last first: each target gets back the file it replaced (or goes)."""
    for target, aside in reversed(done):
        with contextlib.suppress(OSError):
            if aside is not None:
                os.replace(aside, target)
            else:
                target.unlink(missing_ok=True)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Hold SIGINT and SIGTERM back while the block runs: they are recorded and raised again, to the handlers the
    command had, once it ends (main thread only; signals cannot be handled elsewhere)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = {sig: signal.signal(sig, lambda signum, _frame: caught.append(signum)) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for sig in caught[:1]:
            signal.raise_signal(sig)


_TRANSACTION: contextvars.ContextVar[Transaction | None] = contextvars.ContextVar("auvplan_transaction", default=None)


@contextlib.contextmanager
def transaction() -> Iterator[Transaction]:
    """Commit every output written in the block (through :func:`atomic_path`) together when it ends, or none
    of them when it fails: an error or a signal in the block leaves every target as it was."""
    active = Transaction()
    token = _TRANSACTION.set(active)
    try:
        yield active
    except BaseException:
        active.discard()
        raise
    finally:
        _TRANSACTION.reset(token)
    active.commit()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# what a variable's own ``encoding`` may bring to a write (CF packing, storage type, time units, compression); the rest
# (source, original_shape, contiguous, …) describes the file it was read from
WRITE_ENCODING = ("dtype", "_FillValue", "missing_value", "units", "calendar", "scale_factor", "add_offset", "zlib", "complevel",
                  "shuffle", "chunksizes", "least_significant_digit", "compression", "fletcher32")


def cf_encoding(ds: xr.Dataset, encoding: Mapping[str, Mapping] | None = None) -> dict[str, dict]:
    """The NetCDF encoding of ``ds`` in CF-1.8's storage types: each variable's own ``encoding`` (its
    :data:`WRITE_ENCODING` keys), then CF-1.8's types over it — times as float64 (CF-1.8 has no 64-bit
    integers), int64 variables as int32 where their values fit, coordinate variables (a dimension's own)
    without ``_FillValue`` — and ``encoding`` (per variable) over all."""
    import numpy as np  # not at the top: the CLI imports this module at start

    out = {}
    for name, var in ds.variables.items():
        own = {key: value for key, value in var.encoding.items() if key in WRITE_ENCODING}
        chosen = {}
        if np.issubdtype(var.dtype, np.datetime64):
            chosen["dtype"] = "float64"
        elif var.dtype == np.int64 and (var.size == 0 or np.iinfo(np.int32).min <= int(var.min()) and int(var.max()) <= np.iinfo(np.int32).max):
            chosen["dtype"] = "int32"
        if name in ds.dims:
            chosen["_FillValue"] = None
        out[name] = own | chosen | dict((encoding or {}).get(name, {}))
    return {name: value for name, value in out.items() if value}


def with_encoding(ds: xr.Dataset, encoding: Mapping[str, Mapping] | None = None) -> xr.Dataset:
    """``ds`` (a shallow copy) with every variable's ``encoding`` set to what :func:`write_netcdf` writes
    (:func:`cf_encoding` under ``encoding``): a plain ``ds.to_netcdf(path)`` then stores what the command
    line stores — CF-1.8's types, float32 where the command stores float32, its time units, chunks and
    compression."""
    chosen = cf_encoding(ds, encoding)
    out = ds.copy(deep=False)
    for name, var in out.variables.items():
        var.encoding = dict(chosen.get(name, {}))
    return out


def write_netcdf(ds: xr.Dataset, path: Path, encoding: Mapping[str, Mapping] | None = None) -> Path:
    """Write ``ds`` to ``path`` atomically (NetCDF-4, CF storage types and the variables' own encoding:
    :func:`cf_encoding`) and return the path."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=cf_encoding(ds, encoding))
    except RuntimeError as err:  # netCDF4 reports a full disk or an HDF failure as RuntimeError (an OSError: atomic_path's OutputError)
        raise OutputError(f"{path}: cannot write ({reason(err)})") from err
    return path


def reason(err: BaseException) -> str:
    """Why a write failed, in a few words: the OS error text (e.g. "No space left on device") or the first line of the message."""
    return (err.strerror if isinstance(err, OSError) and err.strerror else None) or first_line(err)


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (a failure: :func:`atomic_path`'s :class:`OutputError`)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def strict_json(value: Any, indent: int | None = 2) -> str:
    """Standard JSON text of ``value``: NaN and ±inf (not JSON) become ``null``; numpy scalars become numbers."""
    return json.dumps(_finite(value), indent=indent, allow_nan=False, default=_plain_scalar)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    if hasattr(value, "item") and getattr(value, "ndim", None) == 0:  # numpy scalar
        return _finite(value.item())
    return value


def _plain_scalar(value: Any) -> Any:
    return str(value)


def write_json(path: Path, value: Any, indent: int | None = 2) -> Path:
    """Write ``value`` as strict JSON (:func:`strict_json`) to ``path`` atomically."""
    return write_text(path, strict_json(value, indent) + "\n")
