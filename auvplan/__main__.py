"""``python -m auvplan``: the same command line as the ``auvplan`` script."""

from auvplan.cli import main

main()
