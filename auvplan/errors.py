"""Errors the library raises on purpose; the CLI turns each into a one-line message, exit 2."""


class AuvplanError(Exception):
    """Base class: a problem the user can fix (bad input, bad option, unwritable output)."""


class InputError(AuvplanError):
    """An input file is missing, unreadable or does not hold what is needed."""


class OutputError(AuvplanError):
    """An output cannot be written, or would overwrite something without ``--overwrite``."""


class ConfigError(AuvplanError):
    """An option or configuration value is invalid."""


class ResourceError(AuvplanError):
    """The machine or cluster ran out of what a step needs (memory, workers)."""
