"""The installed package's version, read from its metadata on first use (``importlib.metadata`` is not cheap
to import, and ``auvplan --help`` does not need it)."""

from __future__ import annotations

import functools


@functools.cache
def package_version() -> str:
    """auvplan's version as installed (``0.0.0+unknown`` when run from a source tree that is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("auvplan")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
        return "0.0.0+unknown"
