"""The ``auvplan`` command line: thin typer commands over :mod:`auvplan.steps`.

Each command parses its options, calls one plain function and prints a rich summary. Known
errors (:class:`~auvplan.errors.AuvplanError`) and usage errors become a one-line message and
exit code 2; ``AUVPLAN_DEBUG=1`` shows the traceback instead. SIGTERM is handled like Ctrl-C
(temporary files removed, exit 128 + signal number). Warnings of the libraries underneath
(numpy, torch, …) are shown only with ``-v``, one line each.
"""

# isort: off
# each module registers its commands on the app, in the order of auvplan --help
from auvplan.cli import data, learning, experiment, checks  # noqa: F401
# isort: on
from auvplan.cli.app import app, handle_errors, main

__all__ = ["app", "handle_errors", "main"]
