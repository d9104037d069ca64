"""The command line as users meet it: help, version, and every bad input → one line, exit 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from typer.testing import CliRunner

from auvplan import __version__, choices
from auvplan.cli import app
from tests.conftest import DATA, cmems_like, message_lines

runner = CliRunner()


def invoke(*args, env=None):
    return runner.invoke(app, [str(a) for a in args], env=env)


def test_help_lists_the_commands_that_exist():
    result = invoke("--help")
    assert result.exit_code == 0
    for command in ("synth", "prep", "train", "plan", "assimilate", "report", "cycle", "scenario", "info"):
        assert f"\n  {command} " in result.output


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0 and __version__ in result.output


def test_synth_then_prep_then_info(tmp_path):
    ocean = tmp_path / "ocean"
    result = invoke("synth", ocean, "--resolution", "0.5", "--layers", "6", "--members", "2", "--seed", "1")
    assert result.exit_code == 0, result.output
    assert "ensemble.nc" in result.output
    field = tmp_path / "field.nc"
    result = invoke("prep", ocean / "forecast.nc", "--currents", ocean / "currents.nc", "-o", field)
    assert result.exit_code == 0, result.output
    assert "21 frames × 6 layers" in result.output and "with currents" in result.output and field.exists()
    result = invoke("info", field)
    assert result.exit_code == 0 and "dtemp_rg" in result.output and "RankGauss tables" in result.output


def write_ok(path):
    return cmems_like(path)


def one_frame(path):
    return cmems_like(path, n_time=1)


def all_nan(path):
    cmems_like(path)
    ds = xr.open_dataset(path).load()
    ds["thetao"][:] = np.nan
    ds.to_netcdf(path.with_suffix(".nan.nc"))
    return path.with_suffix(".nan.nc")


def no_time(path):
    xr.Dataset(
        {"thetao": (("depth", "lat", "lon"), np.ones((2, 3, 4)))},
        coords={"depth": [0.0, 10.0], "lat": [1.0, 2.0, 3.0], "lon": [1.0, 2.0, 3.0, 4.0]},
    ).to_netcdf(path)
    return path


def no_temperature(path):
    xr.Dataset({"so": (("time", "lat", "lon"), np.ones((2, 2, 2)))}).to_netcdf(path)
    return path


def not_monotonic(path):
    cmems_like(path)
    ds = xr.open_dataset(path).load()
    ds.assign_coords(longitude=ds.longitude.values[[0, 2, 1, 3, 4, 5, 6]]).to_netcdf(path.with_suffix(".nm.nc"))
    return path.with_suffix(".nm.nc")


def text_file(path):
    path.write_text("temperature: 29 degrees\n")
    return path


BAD_FORECASTS = [
    (lambda p: p / "missing.nc", "no such file"),
    (lambda p: text_file(p / "forecast.txt"), "not a readable NetCDF file"),
    (lambda p: no_temperature(p / "f.nc"), "no temperature variable"),
    (lambda p: no_time(p / "f.nc"), "no time dimension"),
    (lambda p: one_frame(p / "f.nc"), "single time frame"),
    (lambda p: all_nan(p / "f.nc"), "missing everywhere"),
    (lambda p: not_monotonic(p / "f.nc"), "not strictly monotonic"),
    (lambda p: DATA / "glorys_coarse_one_frame.nc", "single time frame"),
    (lambda p: DATA / "arctic20_subset.nc", "curvilinear grid"),
]


def assert_clean_failure(result, message, folder: Path, before: set):
    assert result.exit_code == 2, result.output
    lines = message_lines(result.output)
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert message in result.output
    assert "Traceback" not in result.output
    assert set(folder.iterdir()) == before  # no output, no temporary file left behind


@pytest.mark.parametrize("make, message", BAD_FORECASTS)
def test_bad_forecast(tmp_path, make, message):
    forecast = make(tmp_path)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    result = invoke("prep", forecast, "-o", out_dir / "field.nc", "--frames", "3", "--interval", "12h")
    assert_clean_failure(result, message, out_dir, set())
    assert str(forecast.name) in result.output


def test_frames_beyond_the_forecast_window(tmp_path):
    forecast = cmems_like(tmp_path / "forecast.nc")  # 3 frames, 24 h
    before = set(tmp_path.iterdir())
    result = invoke("prep", forecast, "-o", tmp_path / "field.nc")  # 21 × 6 h = 120 h
    assert_clean_failure(result, "reach beyond the file's time span", tmp_path, before)


def shifted_currents(path, shift_lon=0.0, shift_days=0):
    cmems_like(path)
    ds = xr.open_dataset(path).load()
    ds = ds.assign_coords(longitude=ds.longitude + shift_lon, time=ds.time + pd.Timedelta(days=shift_days))
    out = path.with_suffix(".shifted.nc")
    ds.to_netcdf(out)
    return out


@pytest.mark.parametrize(
    "shift, message",
    [({"shift_lon": 30.0}, "do not overlap the temperature longitude"), ({"shift_days": 30}, "do not overlap the temperature frames")],
)
def test_currents_that_do_not_overlap(tmp_path, shift, message):
    forecast = cmems_like(tmp_path / "forecast.nc")
    currents = shifted_currents(tmp_path / "currents.nc", **shift)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    result = invoke("prep", forecast, "--currents", currents, "-o", out_dir / "field.nc", "--frames", "3", "--interval", "12h")
    assert_clean_failure(result, message, out_dir, set())


def test_unwritable_output_path(tmp_path):
    forecast = cmems_like(tmp_path / "forecast.nc")
    before = set(tmp_path.iterdir())
    result = invoke("prep", forecast, "-o", tmp_path / "no" / "such" / "field.nc", "--frames", "3", "--interval", "12h")
    assert_clean_failure(result, "does not exist", tmp_path, before)
    result = invoke("prep", forecast, "-o", forecast / "field.nc", "--frames", "3", "--interval", "12h")
    assert_clean_failure(result, "does not exist", tmp_path, before)


def test_existing_output_is_never_overwritten_silently(tmp_path):
    forecast = cmems_like(tmp_path / "forecast.nc")
    out = tmp_path / "field.nc"
    out.write_text("my earlier field")
    before = set(tmp_path.iterdir())
    result = invoke("prep", forecast, "-o", out, "--frames", "3", "--interval", "12h")
    assert_clean_failure(result, "already exists; pass --overwrite", tmp_path, before)
    assert out.read_text() == "my earlier field"
    result = invoke("prep", forecast, "-o", out, "--frames", "3", "--interval", "12h", "--overwrite")
    assert result.exit_code == 0, result.output
    assert xr.open_dataset(out).sizes["time"] == 3


@pytest.mark.parametrize(
    "option, message",
    [(("--interval", "soon"), "--interval"), (("--time-method", "spline"), "--time-method"), (("--land-value", "land"), "--land-value")],
)
def test_bad_options(tmp_path, option, message):
    forecast = cmems_like(tmp_path / "forecast.nc")
    before = set(tmp_path.iterdir())
    result = invoke("prep", forecast, "-o", tmp_path / "field.nc", *option)
    assert_clean_failure(result, message, tmp_path, before)


CHOICES = [("assimilate", "--method", choices.FILTERS), ("assimilate", "--resampling", choices.RESAMPLERS), ("plan", "--planner", choices.PLANNERS),
           ("plan", "--format", choices.PATH_FORMATS), ("plan", "--device", choices.DEVICES), ("train", "--agent", choices.CORES),
           ("train", "--device", choices.DEVICES), ("cycle", "--planner", choices.PLANNERS), ("cycle", "--method", choices.FILTERS),
           ("prep", "--time-method", choices.TIME_METHODS)]


@pytest.mark.parametrize("command, option, names", CHOICES)
def test_choices_are_listed_completed_and_refused_in_one_line(tmp_path, command, option, names):
    helped = invoke(command, "--help", env={"COLUMNS": "300"})
    assert f"<{'|'.join(names)}>" in helped.output or f"<list[{'|'.join(names)}]>" in helped.output  # a repeatable option: a list
    completed = runner.invoke(app, [], prog_name="auvplan", env={"_AUVPLAN_COMPLETE": "complete_bash", "COMP_WORDS": f"auvplan {command} {option} ",
                                                                   "COMP_CWORD": "3"})
    assert completed.output.split() == list(names)
    before = set(tmp_path.iterdir())
    refused = invoke(command, option, "surely-not-a-choice")
    assert_clean_failure(refused, f"'surely-not-a-choice' is not one of {', '.join(map(repr, names))}", tmp_path, before)
    assert option in refused.output


def test_the_command_line_starts_without_the_heavy_tables():
    heavy = "{'numba', 'numpy', 'torch', 'xarray', 'importlib.metadata', 'markdown_it', 'rich.progress', 'rich.traceback'}"
    code = f"import sys, auvplan.cli\ntry:\n    auvplan.cli.main()\nexcept SystemExit:\n    print(sorted({heavy} & set(sys.modules)))"
    loaded = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip().endswith("\n[]") and "Usage: auvplan" in loaded.stdout  # a help screen imports none of them


def test_debug_variable_shows_the_traceback(tmp_path):
    result = runner.invoke(app, ["prep", str(tmp_path / "missing.nc"), "-o", str(tmp_path / "f.nc")], env={"AUVPLAN_DEBUG": "1"})
    assert result.exit_code != 0 and result.exception is not None and "no such file" in str(result.exception)


def test_synth_refuses_to_overwrite(tmp_path):
    (tmp_path / "forecast.nc").write_text("keep me")
    result = invoke("synth", tmp_path, "--resolution", "0.5", "--layers", "4", "--members", "1")
    assert_clean_failure(result, "already exists", tmp_path, {tmp_path / "forecast.nc"})
    result = invoke("synth", tmp_path, "--layers", "1")
    assert_clean_failure(result, "--layers", tmp_path, {tmp_path / "forecast.nc"})


def test_exit_codes_pass_through_and_brackets_survive(tmp_path):
    import typer

    from auvplan.cli import handle_errors

    @handle_errors
    def stopped():
        raise typer.Exit(130)

    with pytest.raises(typer.Exit) as caught:
        stopped()
    assert caught.value.exit_code == 130
    bad = tmp_path / "s.yaml"
    bad.write_text("fleet: {starts: [[117.0, 16.0, 0.0]]}\n")
    result = invoke("scenario", bad)
    assert result.exit_code == 2 and "is not [lon, lat, 1-based layer]" in result.output
