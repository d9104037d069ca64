"""Errors the library raises on purpose; the CLI turns each into a one-line message, exit 2."""


class AuvplanError(Exception):
    """Base class: a problem the user can fix (bad input, bad option, unwritable output).

    The message is kept printable and on one line: bytes of a file name that are not UTF-8 (which
    Python carries as lone surrogates) are shown as ``\\udcXX`` escapes, so printing it never fails,
    and line breaks inside it (a YAML key or a file name may hold one) as ``\\n``-style escapes.
    """

    def __init__(self, message: object = "", *args: object) -> None:
        text = str(message).encode("utf-8", "backslashreplace").decode("utf-8").translate(_LINE_BREAKS)
        super().__init__(text, *args)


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
