"""The ``auvplan`` command line being run, for the ``history`` attribute of the files it writes.

Light on purpose: the CLI records its arguments here before it parses them, ``auvplan --help``
included, so this module imports nothing heavy.
"""

from __future__ import annotations

import contextlib
import contextvars
from collections.abc import Iterator, Sequence

# the arguments of the running `auvplan` command line (None: called from Python)
_COMMAND_LINE: contextvars.ContextVar[tuple[str, ...] | None] = contextvars.ContextVar("auvplan_command_line", default=None)


@contextlib.contextmanager
def command_line(args: Sequence[str]) -> Iterator[None]:
    """Record ``args`` (``sys.argv[1:]`` of ``auvplan``) as the command line of the outputs written in the block."""
    token = _COMMAND_LINE.set(tuple(args))
    try:
        yield
    finally:
        _COMMAND_LINE.reset(token)


def current() -> tuple[str, ...] | None:
    """The arguments of the running ``auvplan`` command, or None when auvplan is called from Python."""
    return _COMMAND_LINE.get()
