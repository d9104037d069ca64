"""``python -m auvplan`` runs the same command line as the ``auvplan`` script."""

import subprocess
import sys

from auvplan import __version__


def test_python_m_auvplan_is_the_command_line():
    done = subprocess.run([sys.executable, "-m", "auvplan", "--version"], capture_output=True, text=True, check=False)
    assert done.returncode == 0 and done.stdout.strip() == f"auvplan {__version__}"
    usage = subprocess.run([sys.executable, "-m", "auvplan", "plan", "--help"], capture_output=True, text=True, check=False)
    assert usage.returncode == 0 and "Usage: auvplan plan" in usage.stdout


def test_quiet_prints_nothing_on_success_and_debug_shows_the_traceback(tmp_path):
    from typer.testing import CliRunner

    from auvplan.cli import app

    quiet = CliRunner().invoke(app, ["-q", "synth", str(tmp_path / "o"), "--resolution", "0.5", "--layers", "4", "--members", "2",
                                     "--hours", "24"])
    assert quiet.exit_code == 0 and quiet.output == "" and (tmp_path / "o" / "truth.nc").is_file()
    debug = CliRunner().invoke(app, ["--debug", "synth", str(tmp_path / "p"), "--hours", "-3"])
    assert debug.exit_code == 1 and type(debug.exception).__name__ == "ConfigError"  # raised, not turned into one line
    both = CliRunner().invoke(app, ["-q", "-v", "synth", str(tmp_path / "q")])
    assert both.exit_code == 2 and "at most one of --verbose and --quiet" in both.output


def test_help_shows_extras_literally_and_offers_completion():
    from typer.testing import CliRunner

    from auvplan.cli import app

    prep = CliRunner().invoke(app, ["prep", "--help"], env={"COLUMNS": "300"})
    assert "needs auvplan[dask]" in prep.output
    assert "--install-completion" in CliRunner().invoke(app, ["--help"], env={"COLUMNS": "300"}).output
