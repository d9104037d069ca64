"""auvplan plan end to end: every planner from the CLI, paths.nc as CF trajectories, bad inputs."""

import json
from dataclasses import asdict

import numpy as np
import pytest
import xarray as xr
import yaml
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.contracts import paths_problems, validate_paths
from auvplan.da.observe import sample
from auvplan.errors import InputError
from auvplan.schema import plain
from auvplan.steps import plan, train
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config
from tests.env.conftest import make_field

runner = CliRunner()


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plan")
    field = folder / "field.nc"
    east_is_better_field().to_netcdf(field)
    truth = folder / "truth.nc"
    east_is_better_field()[["temp"]].assign(temp=lambda d: d.temp + 1.0).to_netcdf(truth)
    scenario = folder / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    config = folder / "train.yaml"
    config.write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=4)))))
    train.run(field, scenario, folder / "run", config_path=config, device="cpu")
    return {"field": field, "truth": truth, "scenario": scenario, "checkpoint": folder / "run" / train.CHECKPOINT, "folder": folder}


def invoke(inputs, out, *extra):
    args = ["plan", "--field", inputs["field"], "--scenario", inputs["scenario"], "-o", out, *extra]
    return runner.invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("how", [("--planner", "random"), ("--planner", "lawnmower"), ("--planner", "greedy"), ("--checkpoint", None)])
def test_every_planner_from_the_cli(tmp_path, inputs, how):
    option, value = how
    out = tmp_path / "paths.nc"
    result = invoke(inputs, out, option, value or inputs["checkpoint"], "--truth", inputs["truth"])
    assert result.exit_code == 0, result.output
    assert "fleet" in result.output and "reward / h" in result.output
    paths = xr.open_dataset(out)
    assert not paths_problems(paths)
    assert paths.sizes == {"trajectory": 2, "obs": 21}
    assert f"auvplan plan --field {inputs['field']} --scenario" in paths.attrs["history"]  # the command line that wrote it
    metrics = json.loads(out.with_suffix(".metrics.json").read_text())
    assert set(metrics["metrics"]) == {"auv_0", "auv_1", "fleet"}
    assert paths.attrs["planner"] == ("GE-D3QN" if option == "--checkpoint" else value)


def test_paths_round_trip_and_follow_cf(tmp_path, inputs):
    result = plan.run(inputs["field"], inputs["scenario"], tmp_path / "p.nc", planner="greedy", truth=inputs["truth"],
                      sensor={"noise": 0.0, "position_error_m": 0.0, "depth_error_m": 0.0})
    back = xr.open_dataset(tmp_path / "p.nc")
    xr.testing.assert_allclose(back.drop_vars("auv"), result.paths.drop_vars("auv"))
    assert list(back.trajectory.values) == [0, 1] and list(back.auv.values) == ["auv_0", "auv_1"]
    assert back.attrs["featureType"] == "trajectory" and back.trajectory.attrs["cf_role"] == "trajectory_id"
    assert back.attrs["Conventions"] == "CF-1.8" and back.attrs["history"].endswith("auvplan plan (called from Python)")
    assert back.valid.attrs["flag_values"].dtype == np.int8 and list(back.valid.attrs["flag_values"]) == [0, 1]
    np.testing.assert_allclose(back.bearing, plan.compass_bearing(back.heading))
    assert back.bearing.attrs["standard_name"] == "platform_orientation" and back.bearing.attrs["units"] == "degree"
    assert back.depth.attrs["positive"] == "down" and back.lon.attrs["units"] == "degrees_east"
    assert back.attrs["input_field_sha256"] and back.attrs["input_truth_sha256"] and back.attrs["obs_source"] == "truth"
    assert back.temp_obs.attrs["sensor_noise_degC"] == 0.0 and back.temp_obs.attrs["sensor_position_error_m"] == 0.0
    # without noise, temp_obs is the truth at the samples: the synthetic truth is the field's temp + 1
    truth = xr.open_dataset(inputs["truth"]).temp
    expected = sample(truth, back.time.values, back.depth.values, back.lat.values, back.lon.values)
    np.testing.assert_allclose(back.temp_obs.values, expected)
    np.testing.assert_allclose(back.temp_obs.values, 26.0)
    broken = back.assign_attrs(featureType="point")
    assert paths_problems(broken) == ["attribute featureType is 'point', expected 'trajectory'"]
    with pytest.raises(InputError, match="featureType"):
        validate_paths(broken, "p.nc")


def test_compass_bearings_turn_clockwise_from_north():
    heading = np.array([0.0, 90.0, 180.0, 270.0, -45.0, 450.0])  # east, north, west, south, south-east, north (unwrapped)
    np.testing.assert_allclose(plan.compass_bearing(heading), [90.0, 0.0, 270.0, 180.0, 135.0, 0.0])


def test_observation_noise_and_the_forecast_fallback(tmp_path, inputs):
    noisy = plan.run(inputs["field"], inputs["scenario"], tmp_path / "a.nc", planner="greedy", sensor={"noise": 0.5}, seed=1).paths
    assert noisy.attrs["obs_source"] == "forecast field"
    residual = noisy.temp_obs.values - 25.0  # the hand-made field's temperature is 25 everywhere
    assert 0.3 < residual.std() < 0.7


def test_same_seed_same_file(tmp_path, inputs):
    for name in ("a.nc", "b.nc"):
        plan.run(inputs["field"], inputs["scenario"], tmp_path / name, planner="random", truth=inputs["truth"], seed=7)
    a, b = (xr.open_dataset(tmp_path / name).assign_attrs(history=None) for name in ("a.nc", "b.nc"))  # history: the time of writing
    xr.testing.assert_identical(a, b)


def test_waypoint_files(tmp_path, inputs):
    for fmt in ("csv", "geojson"):
        result = invoke(inputs, tmp_path / f"w{fmt}.nc", "--planner", "lawnmower", "--format", fmt)
        assert result.exit_code == 0, result.output
    rows = (tmp_path / "wcsv.csv").read_text().splitlines()
    assert rows[0] == "auv,step,time,lon,lat,depth_m,layer,temp_obs" and len(rows) == 1 + 2 * 21
    geo = json.loads((tmp_path / "wgeojson.geojson").read_text())
    assert geo["type"] == "FeatureCollection" and len(geo["features"]) == 2
    assert len(geo["features"][0]["geometry"]["coordinates"]) == 21


def assert_refused(result, message, folder):
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not list(folder.glob("out*"))


def test_bad_inputs_write_nothing(tmp_path, inputs):
    five = tmp_path / "five.yaml"
    five.write_text(yaml.safe_dump({"fleet": {"starts": [[113.0, 17.5 + 0.2 * i, 5] for i in range(5)]}}))
    assert_refused(runner.invoke(app, ["plan", "--field", str(inputs["field"]), "--scenario", str(five), "-o", str(tmp_path / "out.nc"),
                                       "--checkpoint", str(inputs["checkpoint"])]), "trained for 2 AUVs", tmp_path)
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(inputs["checkpoint"].read_bytes()[:1000])
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--checkpoint", corrupt), "not a readable checkpoint", tmp_path)
    other_grid = tmp_path / "small.nc"
    make_field().isel(lon=slice(0, 20)).to_netcdf(other_grid)
    assert_refused(runner.invoke(app, ["plan", "--field", str(other_grid), "--scenario", str(inputs["scenario"]), "-o", str(tmp_path / "out.nc"),
                                       "--checkpoint", str(inputs["checkpoint"])]), "trained on a field of shape", tmp_path)
    currents = tmp_path / "currents.yaml"
    currents.write_text(yaml.safe_dump({"currents": True, "fleet": {"starts": TINY_SCENARIO["starts"]}}))
    no_currents = tmp_path / "nocurrents.nc"
    make_field(u=None).to_netcdf(no_currents)
    assert_refused(runner.invoke(app, ["plan", "--field", str(no_currents), "--scenario", str(currents), "-o", str(tmp_path / "out.nc"),
                                       "--planner", "random"]), "needs currents", tmp_path)
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--planner", "clever"), "Invalid value for '--planner'", tmp_path)
    assert_refused(invoke(inputs, tmp_path / "out.nc"), "give --planner or --checkpoint", tmp_path)
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--planner", "greedy", "--checkpoint", inputs["checkpoint"]),
                   "--planner greedy does not take a policy", tmp_path)


def test_outputs_and_truth_are_checked(tmp_path, inputs):
    assert_refused(invoke(inputs, tmp_path / "out.csv", "--planner", "random", "--format", "csv"), "must end in .nc", tmp_path)
    shifted = tmp_path / "late.nc"
    xr.open_dataset(inputs["truth"]).assign_coords(time=lambda d: d.time + np.timedelta64(365, "D")).to_netcdf(shifted)
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--planner", "random", "--truth", shifted), "does not cover the field's frames", tmp_path)
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--planner", "random", "--sensor-noise", "nan"), "--sensor-noise", tmp_path)
    assert_refused(invoke(inputs, tmp_path / "out.nc", "--checkpoint", inputs["checkpoint"], "--device", "tpu"), "--device", tmp_path)
