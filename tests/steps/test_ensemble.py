"""``auvplan ensemble`` end to end: each method's ensemble.nc (CF-1.8, provenance) is what prep --ensemble and
assimilate --prior take; the Python API gives the same members; bad input is one line, exit 2, nothing written."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from typer.testing import CliRunner

import auvplan
from auvplan.cli import app
from auvplan.loaders import load_field
from tests.conftest import DATA, message_lines

runner = CliRunner()


def write_forecast(path, start="2024-03-01", hours=120, step_h=6.0, offset=0.0, n=12):
    """A small POM-like forecast (``t``, land −10, 0.25° cells) with a moving front."""
    times = pd.Timestamp(start) + pd.to_timedelta(np.arange(0, hours + 1e-9, step_h), unit="h")
    lat, lon, depth = 10 + 0.25 * np.arange(n), 110 + 0.25 * np.arange(n), np.array([0.0, 20.0, 60.0, 150.0])
    t = ((times - pd.Timestamp("2024-03-01")) / pd.Timedelta("1h")).to_numpy()  # one ocean: the front moves with the valid time
    x = lon[None, None, None, :] - lon.mean() - 0.01 * t[:, None, None, None]
    temp = 26 + offset + np.tanh(x) - 0.02 * depth[None, :, None, None] + 0 * lat[None, None, :, None]
    temp[:, :, :2, :2] = -10.0
    ds = xr.Dataset({"t": (("time", "depth", "lat", "lon"), temp.astype(np.float32), {"units": "degC"})},
                    coords={"time": times, "depth": ("depth", depth, {"units": "m", "positive": "down"}),
                            "lat": ("lat", lat, {"units": "degrees_north"}), "lon": ("lon", lon, {"units": "degrees_east"})})
    ds.to_netcdf(path)
    return path


@pytest.fixture
def forecast_file(tmp_path):
    return write_forecast(tmp_path / "forecast.nc")


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_perturb_writes_an_ensemble_that_prep_and_assimilate_take(tmp_path, forecast_file):
    out = tmp_path / "ensemble.nc"
    done = invoke("ensemble", forecast_file, "-o", out, "--members", 6, "--seed", 3, "--frames", 9, "--length-km", 60)
    assert done.exit_code == 0, done.output
    assert "6 members (perturb)" in done.output and "spread (°C)" in done.output
    ens = xr.open_dataset(out)
    assert ens["temp"].dims == ("member", "time", "depth", "lat", "lon") and ens.sizes["member"] == 6 and ens.sizes["time"] == 9
    assert ens.attrs["Conventions"] == "CF-1.8" and ens.attrs["auvplan_format"] == "ensemble/1" and "auvplan ensemble" in ens.attrs["history"]
    assert ens["member"].attrs["standard_name"] == "realization" and "input_forecast_sha256" in ens.attrs
    assert np.isnan(ens["temp"].values[:, :, :, :2, :2]).all()
    field = tmp_path / "field.nc"
    prepped = invoke("prep", forecast_file, "-o", field, "--frames", 9, "--ensemble", out)
    assert prepped.exit_code == 0, prepped.output
    assert "info_gain" in load_field(field)
    paths = auvplan.plan(load_field(field), {"name": "t", "fleet": {"starts": [[111.0, 11.0, 1]], "heading_deg": 0.0}, "step_hours": 6.0},
                         planner="info-greedy", seed=0)
    analysis = auvplan.assimilate(xr.open_dataset(out), paths, method="letkf")
    assert analysis.sizes["obs"] == paths.sizes["obs"] and analysis.attrs["members"] == 6


def test_the_api_gives_the_members_the_command_writes(tmp_path, forecast_file):
    out = tmp_path / "ensemble.nc"
    assert invoke("ensemble", forecast_file, "-o", out, "--members", 4, "--frames", 5, "--amplitude", "0.3,0.2,0.1,0.05").exit_code == 0
    made = auvplan.ensemble(xr.open_dataset(forecast_file), members=4, frames=5, amplitude=[0.3, 0.2, 0.1, 0.05])
    np.testing.assert_allclose(made["temp"].values, xr.open_dataset(out)["temp"].values, atol=1e-3)  # (stored to 0.001)
    spread = made["temp"].std("member").mean(("time", "lat", "lon")).values
    assert spread[0] > spread[1] > spread[2] > spread[3]


def test_lagged_takes_one_file_per_issue_newest_first(tmp_path):
    issues = [write_forecast(tmp_path / f"issue{k}.nc", start=f"2024-03-0{1 + k}", hours=96, offset=0.1 * k) for k in range(3)]
    out = tmp_path / "lagged.nc"
    done = invoke("ensemble", *issues, "-o", out, "--method", "lagged", "--frames", 5)
    assert done.exit_code == 0, done.output
    ens = xr.open_dataset(out)
    assert ens.sizes["member"] == 3 and str(ens.time.values[0])[:10] == "2024-03-03"  # the newest issue's start
    two = invoke("ensemble", *issues, "-o", tmp_path / "two.nc", "--method", "lagged", "--frames", 5, "--members", 2)
    assert two.exit_code == 0 and xr.open_dataset(tmp_path / "two.nc").sizes["member"] == 2
    means = xr.open_dataset(tmp_path / "two.nc")["temp"].mean(("time", "depth", "lat", "lon")).values
    assert means[1] - means[0] == pytest.approx(0.1, abs=0.02)  # issues 1 and 2, in order


def test_series_takes_a_longer_series_of_the_product(tmp_path, forecast_file):
    series = write_forecast(tmp_path / "series.nc", start="2024-01-01", hours=24 * 60, step_h=24.0)
    out = tmp_path / "enoi.nc"
    done = invoke("ensemble", forecast_file, "-o", out, "--method", "series", "--series", series, "--members", 8, "--frames", 9,
                  "--running-days", 10)
    assert done.exit_code == 0, done.output
    ens = xr.open_dataset(out)
    forecast = xr.open_dataset(forecast_file)["t"].where(lambda t: t > -9)
    np.testing.assert_allclose(ens["temp"].mean("member").isel(time=0).values, forecast.isel(time=0).values, atol=2e-3)
    assert float(ens["temp"].std("member").max()) > 0.01


@pytest.mark.parametrize("args, message", [
    (["--length-km", "0"], "--length-km: must be positive"),
    (["--length-km", "9000"], "--length-km: 9000 km is beyond the domain"),
    (["--depth-m", "-5"], "--depth-m: must be positive"),
    (["--members", "1"], "--members: must be at least 2"),
    (["--amplitude", "warm"], "--amplitude must be 'auto' or °C values"),
    (["--amplitude", "0.1,0.2"], "--amplitude: give 1 value or one per layer"),
    (["--method", "series"], "--series FILE"),
    (["--method", "lagged"], "needs at least 2 forecast issues"),
    (["--frames", "40"], "reach beyond the file's time span"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(tmp_path, forecast_file, args, message):
    out = tmp_path / "ensemble.nc"
    done = invoke("ensemble", forecast_file, "-o", out, *args)
    lines = message_lines(done.output)
    assert done.exit_code == 2 and len(lines) == 1 and message in lines[0], done.output
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["forecast.nc"]


def test_a_series_too_short_is_refused(tmp_path, forecast_file):
    series = write_forecast(tmp_path / "short.nc", start="2024-01-01", hours=24 * 5, step_h=24.0)
    done = invoke("ensemble", forecast_file, "-o", tmp_path / "e.nc", "--method", "series", "--series", series, "--members", 8)
    lines = message_lines(done.output)
    assert done.exit_code == 2 and len(lines) == 1 and "too short for 8 members" in lines[0], done.output
    assert not (tmp_path / "e.nc").exists()


def test_the_real_glorys_subset_gets_a_perturbed_ensemble(tmp_path):
    made = auvplan.ensemble(xr.open_dataset(DATA / "glorys_na_2012.nc"), members=4, frames=3)
    assert made["temp"].attrs["standard_name"] == "sea_water_potential_temperature"
    assert made.sizes == {"member": 4, "time": 3, "depth": 5, "lat": 12, "lon": 18}


def test_the_ensemble_file_has_no_cf_errors(tmp_path, forecast_file):
    from tests.test_cf import ERROR, cf_findings

    out = tmp_path / "ensemble.nc"
    assert invoke("ensemble", forecast_file, "-o", out, "--members", 3, "--frames", 5).exit_code == 0
    assert cf_findings(out, ERROR) == []
