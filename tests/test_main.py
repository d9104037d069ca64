"""``python -m auvplan`` runs the same command line as the ``auvplan`` script."""

import subprocess
import sys

from auvplan import __version__


def test_python_m_auvplan_is_the_command_line():
    done = subprocess.run([sys.executable, "-m", "auvplan", "--version"], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and done.stdout.strip() == f"auvplan {__version__}"
    usage = subprocess.run([sys.executable, "-m", "auvplan", "plan", "--help"], capture_output=True, text=True, check=False)
    assert usage.returncode == 0 and "Usage: auvplan plan" in usage.stdout
