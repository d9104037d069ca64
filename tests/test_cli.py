"""The command line as users meet it: help, version, and every bad input → one line, exit 2."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer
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


def test_help_names_values_as_click_does_rounds_defaults_groups_options_and_gives_examples():
    synth = invoke("synth", "--help", env={"COLUMNS": "120"}).output
    assert "Usage: auvplan synth [OPTIONS] OUT_DIR\n" in synth and "\n  OUT_DIR  Folder for" in synth
    assert "--resolution FLOAT" in synth and "[default: 0.1667]" in synth and "0.16666" not in synth
    assert "Examples:\n    auvplan synth ocean/ --seed 0\n" in synth
    prep = invoke("prep", "--help", env={"COLUMNS": "120"}).output
    assert "[OPTIONS] FORECAST...\n" in prep and "--currents PATH " in prep and "<" not in prep and "{" not in prep
    assimilate = invoke("assimilate", "--help", env={"COLUMNS": "120"}).output
    sections = [line for line in assimilate.splitlines() if line and not line.startswith(" ") and line.endswith(":")]
    assert sections == ["Options:", "Filter:", "Simulated samples:", "Comparison:", "Parallel (dask):"]
    filter_part = assimilate.split("\nFilter:\n")[1].split("\nComparison:\n")[0]
    assert "--method [lpf|pf|letkf]" in filter_part and "--jitter FLOAT" in filter_part and "--compare" not in filter_part
    for command in ("synth", "prep", "train", "sweep", "plan", "assimilate", "report", "cycle", "scenario", "info"):
        assert f"Examples:\n    auvplan {command} " in invoke(command, "--help", env={"COLUMNS": "200"}).output, command


def test_a_mistyped_choice_gets_a_suggestion():
    result = invoke("plan", "--field", "f.nc", "--scenario", "s.yaml", "-o", "p.nc", "--planner", "grredy")
    assert result.exit_code == 2 and message_lines(result.output) == [
        "error: Invalid value for '--planner': 'grredy' is not one of 'random', 'lawnmower', 'greedy', 'info-greedy', 'info-rollout'; "
        "did you mean 'greedy'? (see auvplan plan --help)"]
    far = invoke("assimilate", "--prior", "a.nc", "--obs", "b.nc", "-o", "c.nc", "--method", "zzz")
    assert far.exit_code == 2 and "did you mean" not in far.output and "Value error" not in far.output
    cycled = invoke("cycle", "--ocean", "o", "--scenario", "s.yaml", "-o", "c", "--plan-on", "forcast")
    assert cycled.exit_code == 2 and "did you mean 'forecast'?" in cycled.output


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
           ("prep", "--time-method", choices.TIME_METHODS), ("scenario", "--edge", choices.EDGES), ("plan", "--score", choices.INFO_SCORES),
           ("cycle", "--plan-on", choices.PLAN_ON)]


@pytest.mark.parametrize("command, option, names", CHOICES)
def test_choices_are_listed_completed_and_refused_in_one_line(tmp_path, command, option, names):
    helped = invoke(command, "--help", env={"COLUMNS": "300"})
    assert f"{option} [{'|'.join(names)}]" in helped.output  # click's metavar, a repeatable option's too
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


def test_info_prints_whole_values_outside_a_terminal(tmp_path):
    """Piped or in a log, rich assumes 80 columns: `info` prints the table as wide as its values instead of cutting them."""
    name, units = "sea_water_potential_temperature_anomaly_of_the_ensemble_mean", "degrees Celsius relative to the climatology"
    xr.Dataset({name: (("x",), np.arange(3.0), {"units": units})}).to_netcdf(tmp_path / "wide.nc")
    result = invoke("info", tmp_path / "wide.nc")
    assert result.exit_code == 0, result.output
    row = next(line for line in result.output.splitlines() if name in line)
    assert units in row and "…" not in result.output and row.rstrip().endswith("100% │")


def test_global_flags_may_follow_the_command_and_list_options_take_every_value():
    group = typer.main.get_command(app)
    normalised = group.normalised
    assert normalised(["prep", "f.nc", "-o", "x.nc", "-q"]) == (["-q", "prep", "f.nc", "-o", "x.nc"], [])
    assert normalised(["--debug", "info", "f.nc", "-v"]) == (["--debug", "-v", "info", "f.nc"], [])
    assert normalised(["prep", "f.nc", "--currents", "a.nc", "b.nc", "-o", "x.nc"]) == (
        ["prep", "f.nc", "--currents", "a.nc", "--currents", "b.nc", "-o", "x.nc"], ["--currents"])
    assert normalised(["prep", "f.nc", "--currents=a.nc", "b.nc"]) == (["prep", "f.nc", "--currents=a.nc", "--currents", "b.nc"], ["--currents"])
    assert normalised(["cycle", "--planner", "greedy", "random", "-q"]) == (["-q", "cycle", "--planner", "greedy", "--planner", "random"],
                                                                            ["--planner"])
    # an option's value is never taken for a flag, and nothing after -- is touched
    assert normalised(["plan", "--scenario", "-q", "--", "-v"]) == (["plan", "--scenario", "-q", "--", "-v"], [])
    assert normalised(["nosuch", "-q"]) == (["nosuch", "-q"], [])


def test_quiet_and_verbose_work_after_the_command(tmp_path):
    path = tmp_path / "f.nc"
    xr.Dataset({"temp": (("x",), np.arange(3.0))}).to_netcdf(path)
    assert "temp" in invoke("info", path).output
    after = invoke("info", path, "-q")
    assert after.exit_code == 0 and after.output == ""
    both = invoke("info", path, "--quiet", "--verbose")
    assert both.exit_code == 2 and "at most one of --verbose and --quiet" in both.output


def test_currents_take_a_list_of_files(tiny_ocean_dir, tmp_path):
    """`--currents a.nc b.nc` reads both (not b.nc as a second forecast), as `--currents a.nc --currents b.nc` does;
    a FORECAST given after the list is missing, and the message says why."""
    currents = xr.open_dataset(tiny_ocean_dir / "currents.nc", decode_times=False)
    halves = [tmp_path / "c0.nc", tmp_path / "c1.nc"]
    currents.isel(time=slice(0, 3)).to_netcdf(halves[0])
    currents.isel(time=slice(3, None)).to_netcdf(halves[1])
    listed = invoke("prep", tiny_ocean_dir / "forecast.nc", "--currents", *halves, "-o", tmp_path / "listed.nc", "-q")
    assert listed.exit_code == 0, listed.output
    repeated = invoke("prep", tiny_ocean_dir / "forecast.nc", "--currents", halves[0], "--currents", halves[1], "-o", tmp_path / "repeated.nc")
    assert repeated.exit_code == 0, repeated.output
    written = xr.open_dataset(tmp_path / "listed.nc")
    assert {"input_currents_0", "input_currents_1"} <= set(written.attrs) and "input_forecast" in written.attrs
    np.testing.assert_array_equal(written.u.values, xr.open_dataset(tmp_path / "repeated.nc").u.values)
    after = invoke("prep", "--currents", *halves, tiny_ocean_dir / "forecast.nc", "-o", tmp_path / "after.nc")
    assert after.exit_code == 2 and "--currents took every file up to the next option; give FORECAST before --currents" in after.output
    assert len(after.output.strip().splitlines()) == 1 and not (tmp_path / "after.nc").exists()


@pytest.mark.parametrize("command", [[], *([name] for name in ("synth", "prep", "train", "sweep", "plan", "assimilate", "report", "cycle",
                                                                "scenario", "info"))])
def test_flags_show_no_metavar_in_help(command):
    """A flag takes no value, so its help line shows none (typer's rich help printed `--overwrite <bool>`)."""
    result = invoke(*command, "--help", env={"COLUMNS": "200"})
    assert result.exit_code == 0 and "<bool>" not in result.output
    flags = ("--overwrite ", "--local ", "-q, --quiet ", "--help ", "--propagation ", "--resume ")
    names = [line.split("  ")[1] for line in result.output.splitlines() if line.lstrip().startswith(flags)]
    assert "--help" in names and all(f"{name.split(' / ')[0]} " in flags for name in names)
