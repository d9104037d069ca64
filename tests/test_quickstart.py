"""The README's quick start as a user runs it: examples/quickstart.sh (what `make quickstart` runs) on a tiny synthetic
ocean through the command line in subprocesses, what it leaves, and the README showing the script's commands."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import xarray as xr

from tests.test_tutorial import ran

ROOT = Path(__file__).parents[1]
SCRIPT = ROOT / "examples" / "quickstart.sh"
README = ROOT / "README.md"
PLANNERS = ("random", "greedy", "info-greedy")


def script_commands() -> list[str]:
    """The script's command lines between its markers, as the README writes them (auvplan, quickstart/)."""
    text = SCRIPT.read_text()
    block = text.split("# ------ the commands", 1)[1].split("# ------ end of the commands", 1)[0].splitlines()[1:]
    return [line.replace('"', "").replace("${auvplan[@]}", "auvplan").replace("$out", "quickstart") for line in block]


def readme_commands() -> list[str]:
    """The lines of the README's quick-start command block (the second bash block of its "Quick start")."""
    section = README.read_text().split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", section, flags=re.S)
    return blocks[1].splitlines()


def test_the_readme_shows_the_commands_that_the_quickstart_runs():
    assert readme_commands() == script_commands()
    assert "quickstart: $(STAMP)\n\tAUVPLAN=$(AUVPLAN) examples/quickstart.sh quickstart\n" in (ROOT / "Makefile").read_text()


@pytest.fixture(scope="module")
def quickstart(tmp_path_factory) -> Path:
    """The folder examples/quickstart.sh wrote (about a minute on 2 cores)."""
    return ran(SCRIPT, tmp_path_factory.mktemp("quickstart") / "quickstart", timeout=600)


def test_the_quickstart_scores_three_planners_and_writes_the_report(quickstart):
    analysis = xr.open_dataset(quickstart / "analysis.nc")
    scored = json.loads(analysis.attrs["compare"])
    assert [s["planner"] for s in scored] == list(PLANNERS) and all(s["score"] < s["score_prior"] for s in scored)
    report = (quickstart / "report" / "report.md").read_text()
    assert all(f"| {planner} |" in report for planner in PLANNERS)
    assert (quickstart / "report" / "paths_mission.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_info_greedy_lowers_the_quickstarts_analysis_error_most(quickstart):
    """What the README says of the quick start's table: info-greedy's analysis is the closest to the truth."""
    rmse = {s["planner"]: s["score"] for s in json.loads(xr.open_dataset(quickstart / "analysis.nc").attrs["compare"])}
    assert min(rmse, key=rmse.get) == "info-greedy", rmse
