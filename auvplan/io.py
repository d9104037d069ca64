"""Atomic writes, content hashes and provenance attributes shared by every step."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import tempfile
from collections.abc import Iterator, Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import xarray as xr

from auvplan import __version__
from auvplan.errors import OutputError

_VERSIONED = ("numpy", "scipy", "xarray", "netCDF4", "pandas", "torch")


def sha256(path: str | os.PathLike, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes, read in chunks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(chunk):
            digest.update(block)
    return digest.hexdigest()


def package_versions() -> dict[str, str]:
    """Versions of Python and the scientific stack, for provenance."""
    versions = {"python": platform.python_version(), "auvplan": __version__}
    for name in _VERSIONED:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            continue
    return versions


def provenance(command: str, options: Mapping[str, Any], inputs: Mapping[str, Path]) -> dict[str, str]:
    """Attributes recording how an output was made: command, options, versions, input hashes.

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
        "auvplan_version": __version__,
        "auvplan_command": command,
        "auvplan_options": json.dumps(dict(options), default=str, sort_keys=True),
        "auvplan_versions": json.dumps(package_versions(), sort_keys=True),
    }
    for role, path in inputs.items():
        attrs[f"input_{role}"] = Path(path).name
        attrs[f"input_{role}_sha256"] = sha256(path)
    return attrs


def check_writable(path: Path, overwrite: bool) -> None:
    """Fail early, before any work, if ``path`` cannot or must not be written.

    Raises
    ------
    OutputError
        If the file exists and ``overwrite`` is false, the parent folder is missing, or it is
        not writable.
    """
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, expected a file name")
    if path.exists() and not overwrite:
        raise OutputError(f"{path}: already exists; pass --overwrite to replace it")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"{path}: folder {parent} is not writable")


@contextlib.contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    Nothing is left behind on failure, so a crash never leaves a half-written output.
    """
    path = Path(path)
    handle, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    os.close(handle)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the user's usual mode
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_netcdf(ds: xr.Dataset, path: Path, encoding: Mapping[str, Mapping] | None = None) -> Path:
    """Write ``ds`` to ``path`` atomically (NetCDF-4) and return the path."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=dict(encoding or {}))
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from err
    return path


def write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            tmp.write_text(text)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from err
    return path
