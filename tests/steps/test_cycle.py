"""auvplan cycle with K = 2 on a tiny two-window ocean."""

import csv

import pytest
import yaml
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.errors import InputError
from auvplan.ocean.synth import SynthConfig
from auvplan.steps import cycle
from auvplan.steps import synth as synth_step

STARTS = [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]


@pytest.fixture(scope="module")
def two_windows(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cycle")
    synth_step.run(folder / "ocean", SynthConfig(seed=1, resolution=0.5, layers=8, members=6, hours=240.0))
    scenario = folder / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"name": "tiny", "currents": True, "fleet": {"heading_deg": 180.0, "starts": STARTS}}))
    return folder, scenario


def test_two_cycles_from_the_cli(two_windows):
    folder, scenario = two_windows
    result = CliRunner().invoke(app, ["cycle", "--ocean", str(folder / "ocean"), "--scenario", str(scenario), "--planner", "greedy",
                                      "--method", "letkf", "--cycles", "2", "-o", str(folder / "out")])
    assert result.exit_code == 0, result.output
    with open(folder / "out" / "cycles.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["cycle"], r["strategy"]) for r in rows] == [("0", "greedy"), ("1", "greedy"), ("0", "random"), ("1", "random"),
                                                            ("0", "no observations"), ("1", "no observations")]
    by = {(r["strategy"], r["cycle"]): (float(r["rmse_forecast"]), float(r["rmse_analysis"])) for r in rows}
    for strategy in ("greedy", "random"):
        assert by[(strategy, "0")][1] < by[(strategy, "0")][0]  # assimilating helps in the window
        assert by[(strategy, "0")][0] == pytest.approx(by[("no observations", "0")][0])  # the first forecast is the prior
        assert by[(strategy, "1")][0] != pytest.approx(by[("no observations", "1")][0])  # the analysis shaped the next forecast
    assert (folder / "out" / "cycles.png").stat().st_size > 0


def test_the_ocean_must_cover_the_cycles(two_windows):
    folder, scenario = two_windows
    with pytest.raises(InputError, match="--cycles 3 needs 61"):
        cycle.run(folder / "ocean", scenario, folder / "out3", cycles=3, planner="random")


def test_info_greedy_cycles_on_each_window_s_ensemble(two_windows):
    folder, scenario = two_windows
    rows = cycle.run(folder / "ocean", scenario, folder / "out-info", cycles=2, planner="info-greedy")
    assert [(r.cycle, r.strategy) for r in rows][:2] == [(0, "info-greedy"), (1, "info-greedy")]
    assert rows[0].rmse_analysis < rows[0].rmse_forecast  # the tables came from the window's members and the fleet sampled
