"""Every command in the fraternal world (``synth --nature fraternal``), through the CLI, on a tiny ocean:
prep with the ensemble, every planner and a learned one, assimilate (twins refused beside the fraternal
truth), cycle over two windows with the nature run's truth, report."""

from dataclasses import asdict

import numpy as np
import pytest
import xarray as xr
import yaml
from typer.testing import CliRunner

from auvplan.choices import PLANNERS
from auvplan.cli import app
from auvplan.schema import plain
from tests.agents.conftest import tiny_config

runner = CliRunner()


def cli(*args, code=0):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == code, result.output
    return result.output


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    root = tmp_path_factory.mktemp("fraternal")
    out = cli("synth", root / "ocean", "--resolution", "0.5", "--layers", "8", "--members", "6", "--seed", "1", "--nature", "fraternal")
    assert "fraternal nature" in out and "members' span" in out
    cli("prep", root / "ocean" / "forecast.nc", "--currents", root / "ocean" / "currents.nc", "--ensemble", root / "ocean" / "ensemble.nc",
        "-o", root / "field.nc")
    scenario = root / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"name": "tiny", "currents": True, "rewards": {"sampling": "info", "current_factor": False},
                                        "fleet": {"heading_deg": 180.0, "starts": [[116.5, 16.0, 3], [116.5, 17.0, 4]]}}))
    return root, scenario


def test_the_truth_says_it_is_fraternal_and_how_knowable(world):
    root, _ = world
    with xr.open_dataset(root / "ocean" / "truth.nc") as truth:
        assert truth.attrs["nature"] == "fraternal"
        assert 0 < truth.attrs["knowability_span_share"] < 1 and truth.attrs["knowability_rmse_over_spread"] > 0
        assert truth.attrs["knowability_span_share_by_layer"].shape == (truth.sizes["depth"],)


def test_every_planner_and_a_learned_one_plan_and_assimilate_in_it(world, tmp_path):
    root, scenario = world
    paths = []
    for planner in PLANNERS:
        extra = ("--horizon", "2", "--candidates", "2") if planner == "info-rollout" else ()
        paths.append(tmp_path / f"{planner}.nc")
        cli("plan", "--field", root / "field.nc", "--scenario", scenario, "--planner", planner, *extra, "--truth", root / "ocean" / "truth.nc",
            "-o", paths[-1])
    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=4, n_envs=2)))))
    cli("train", "--field", root / "field.nc", "--scenario", scenario, "--config", config, "--device", "cpu", "-o", tmp_path / "run")
    paths.append(tmp_path / "learned.nc")
    cli("plan", "--field", root / "field.nc", "--scenario", scenario, "--checkpoint", tmp_path / "run", "--truth", root / "ocean" / "truth.nc",
        "-o", paths[-1])
    with xr.open_dataset(paths[0]) as sampled:
        assert sampled.temp_obs.attrs["sensor_noise_degC"] == 0.01 and sampled.temp_obs.attrs["sensor_position_error_m"] == 100.0
    common = ("--prior", root / "ocean" / "ensemble.nc", "--truth", root / "ocean" / "truth.nc", "--obs", paths[0],
              *[arg for p in paths[1:] for arg in ("--compare", p)])
    refused = cli("assimilate", *common, "--twins", "2", "-o", tmp_path / "twins.nc", code=2)
    assert "fraternal nature run" in refused and not (tmp_path / "twins.nc").exists()
    cli("assimilate", *common, "--adaptive-inflation", "--rtps", "0.5", "-o", tmp_path / "analysis.nc")
    with xr.open_dataset(tmp_path / "analysis.nc") as analysis:
        assert analysis.spread_prior.dims == ("time", "depth") and np.isfinite(analysis.attrs["rmse_over_spread_analysis"])
        assert analysis.attrs["score_analysis_degC"] < analysis.attrs["score_prior_degC"]
    cli("report", tmp_path, root, "-o", tmp_path / "report")
    assert (tmp_path / "report" / "report.md").exists()


def test_the_loop_runs_with_the_nature_runs_truth_over_every_window(tmp_path, world):
    _, scenario = world
    cli("synth", tmp_path / "ocean", "--resolution", "0.5", "--layers", "8", "--members", "6", "--seed", "2", "--hours", "240",
        "--nature", "fraternal")
    cli("cycle", "--ocean", tmp_path / "ocean", "--scenario", scenario, "--cycles", "2", "--planner", "info-greedy", "--members", "6",
        "--sensor-noise", "0.02", "-o", tmp_path / "loop")
    rows = (tmp_path / "loop" / "cycles.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 3  # header, 2 windows × (none, random, info-greedy)
