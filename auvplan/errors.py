"""Errors the library raises on purpose; the CLI turns each into a one-line message, exit 2."""

from __future__ import annotations


class AuvplanError(Exception):
    """Base class: a problem the user can fix (bad input, bad option, unwritable output).

    The message is kept printable and on one line: bytes of a file name that are not UTF-8 (which
    Python carries as lone surrogates) are shown as ``\\udcXX`` escapes, so printing it never fails,
    and line breaks inside it (a YAML key or a file name may hold one) as ``\\n``-style escapes.

    An error that names options carries two spellings (:meth:`naming`): ``str(err)`` names the command line's flags
    (``--overwrite``), ``err.python`` the Python API's arguments (``overwrite=True``); :mod:`auvplan.api` raises the latter.
    """

    def __init__(self, message: object = "", *args: object, python: str | None = None) -> None:
        super().__init__(_printable(message), *args)
        self.python = None if python is None else _printable(python)

    @classmethod
    def naming(cls, template: str, **options: tuple[str, str]) -> AuvplanError:
        """An error whose message names options: each ``{name}`` of ``template`` is ``options[name]``'s (or
        :data:`SPELLINGS`' ``name``'s) first spelling (the command line's, e.g. ``"--overwrite"``) in the message and its
        second (the Python API's, ``"overwrite=True"``) in :attr:`python`. Other text of ``template`` (a file name with
        braces) is kept as it is."""
        import re

        options = SPELLINGS | options

        def spelled(which: int) -> str:
            return re.sub(r"\{(\w+)\}", lambda m: options[m[1]][which] if m[1] in options else m[0], template)

        return cls(spelled(0), python=spelled(1))

    def in_python(self) -> AuvplanError:
        """This error as the Python API raises it: the same type, naming the API's arguments (itself when it names no option)."""
        return self if self.python is None else type(self)(self.python)


# how the command line and the Python API (auvplan.api) spell the options messages name most
SPELLINGS = {
    "overwrite": ("--overwrite", "overwrite=True"),
    "ensemble": ("--ensemble ENSEMBLE.nc", "prepare(..., ensemble=...)"),
    "planner": ("--planner", "planner="),
    "checkpoint": ("--checkpoint", "checkpoint="),
}


def planner_spelled(name: str) -> tuple[str, str]:
    """How the command line and the Python API choose the planner ``name``, for :meth:`AuvplanError.naming`."""
    return f"--planner {name}", f"planner={name!r}"


def _printable(message: object) -> str:
    return str(message).encode("utf-8", "backslashreplace").decode("utf-8").translate(_LINE_BREAKS)


# every character str.splitlines() breaks at, written as its escape
_LINE_BREAKS = {ord(c): repr(c)[1:-1] for c in "\n\r\v\f\x1c\x1d\x1e\x85\u2028\u2029"}


class InputError(AuvplanError):
    """An input file is missing, unreadable or does not hold what is needed."""


class OutputError(AuvplanError):
    """An output cannot be written, or would overwrite something without ``--overwrite``."""


class ConfigError(AuvplanError):
    """An option or configuration value is invalid."""


class ResourceError(AuvplanError):
    """The machine or cluster ran out of what a step needs (memory, workers)."""


def brief(value: object, limit: int = 60) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, for messages (a value may be huge).

    Containers are summarised by :mod:`reprlib` before anything is formatted, so even a value of
    millions of elements (a YAML alias bomb) costs only the first few.
    """
    import reprlib

    shortener = reprlib.Repr()
    shortener.maxlevel, shortener.maxlist, shortener.maxtuple, shortener.maxdict = 2, 4, 4, 4
    shortener.maxstring = shortener.maxother = shortener.maxlong = limit
    text = shortener.repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def first_line(err: BaseException, limit: int = 120) -> str:
    """The first line of an exception's message, at most ``limit`` characters; its type name when it has none."""
    lines = str(err).strip().splitlines()
    text = lines[0] if lines else type(err).__name__
    return text if len(text) <= limit else text[: limit - 1] + "…"
