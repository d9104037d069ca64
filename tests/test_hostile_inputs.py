"""The promise of docs/guide.md, "How every command behaves", under hostile input: exit 2, one line naming what is wrong,
nothing written, nothing the user had is lost — for every command.

Each test reproduces one case of the hostile-input campaign through the command line.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr
import yaml
from typer.testing import CliRunner

from auvplan import files
from auvplan.cli import app
from auvplan.schema import plain
from auvplan.steps import plan as plan_step
from auvplan.steps import prep as prep_step
from auvplan.steps import train as train_step
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config
from tests.conftest import cmems_like, message_lines
from tests.env.conftest import make_field

ROOT = Path(__file__).resolve().parents[1]
STARTS = [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]
runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def snapshot(folder: Path) -> dict:
    """Every file (with its SHA-256) and folder under ``folder``."""
    return {p.relative_to(folder): (hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None) for p in folder.rglob("*")}


def refused(result, folder: Path, before: dict, *words: str) -> str:
    """Exit 2, one line starting with 'error:' that holds ``words``, the folder exactly as before."""
    assert result.exit_code == 2, result.output
    lines = message_lines(result.output)
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in lines[0], lines[0]
    assert "Traceback" not in result.output
    assert snapshot(folder) == before
    return lines[0]


# ---------------------------------------------------------------- inputs of every command


@pytest.fixture(scope="module")
def base(tiny_ocean_dir, tmp_path_factory) -> Path:
    """field.nc, scenario.yaml, paths.nc, truth.nc, ensemble.nc, forecast.nc of the tiny ocean."""
    folder = tmp_path_factory.mktemp("hostile")
    for name in ("forecast.nc", "currents.nc", "truth.nc", "ensemble.nc"):
        shutil.copy(tiny_ocean_dir / name, folder / name)
    prep_step.run(folder / "forecast.nc", folder / "field.nc", currents=folder / "currents.nc")
    (folder / "scenario.yaml").write_text(yaml.safe_dump({"name": "tiny", "currents": True, "fleet": {"heading_deg": 180.0, "starts": STARTS}}))
    plan_step.run(folder / "field.nc", folder / "scenario.yaml", folder / "paths.nc", planner="random", truth=folder / "truth.nc")
    return folder


def fresh_copy(source: Path, folder: Path) -> Path:
    """A copy of ``source`` at ``folder`` for one test (so the test can check that none of it changes)."""
    shutil.copytree(source, folder)
    return folder


@pytest.fixture
def work(base, tmp_path) -> Path:
    return fresh_copy(base, tmp_path / "in")


@pytest.fixture(scope="module")
def learned(tmp_path_factory) -> Path:
    """A tiny learnable task and a 4-episode run of seed 0: field.nc, scenario.yaml, train.yaml, run/."""
    folder = tmp_path_factory.mktemp("learned")
    east_is_better_field().to_netcdf(folder / "field.nc")
    (folder / "scenario.yaml").write_text(yaml.safe_dump({"fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    (folder / "train.yaml").write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=4)))))
    train_step.run(folder / "field.nc", folder / "scenario.yaml", folder / "run", config_path=folder / "train.yaml", device="cpu")
    return folder


@pytest.fixture
def learned_work(learned, tmp_path) -> Path:
    return fresh_copy(learned, tmp_path / "learned")


def plan_args(folder: Path, out: Path, *extra):
    return ("plan", "--field", folder / "field.nc", "--scenario", folder / "scenario.yaml", "--planner", "random", "-o", out, *extra)


def assimilate_args(folder: Path, out: Path, *extra):
    return ("assimilate", "--prior", folder / "ensemble.nc", "--obs", folder / "paths.nc", "--truth", folder / "truth.nc", "-o", out, *extra)


# ---------------------------------------------------------------- 1. an output may not be an input


@pytest.mark.parametrize("target", ["field.nc", "truth.nc", "link.nc", "sub/../field.nc", "hardlink.nc"])
def test_plan_never_writes_over_an_input(work, target):
    (work / "link.nc").symlink_to(work / "field.nc")
    os.link(work / "truth.nc", work / "hardlink.nc")
    (work / "sub").mkdir()
    before = snapshot(work)
    result = invoke(*plan_args(work, work / target, "--truth", work / "truth.nc", "--overwrite"))
    refused(result, work, before, "is also the", "input")


@pytest.mark.parametrize("target", ["ensemble.nc", "paths.nc", "truth.nc", "compare.nc"])
def test_assimilate_never_writes_over_an_input(work, target):
    shutil.copy(work / "paths.nc", work / "compare.nc")
    before = snapshot(work)
    result = invoke(*assimilate_args(work, work / target, "--compare", work / "compare.nc", "--overwrite"))
    refused(result, work, before, "is also the", "input")


def test_plan_waypoints_never_write_over_the_scenario(work):
    """The CSV written beside PATHS.nc is an output too."""
    shutil.copy(work / "scenario.yaml", work / "mission.csv")
    before = snapshot(work)
    result = invoke("plan", "--field", work / "field.nc", "--scenario", work / "mission.csv", "--planner", "random",
                    "-o", work / "mission.nc", "--format", "csv", "--overwrite")
    refused(result, work, before, "is also the scenario input")


def test_prep_never_writes_over_its_input_through_a_symlink(work):
    (work / "link.nc").symlink_to(work / "forecast.nc")
    before = snapshot(work)
    refused(invoke("prep", work / "forecast.nc", "-o", work / "link.nc", "--overwrite"), work, before, "is also the forecast input")


def test_train_never_writes_over_its_config(learned_work):
    run = learned_work / "fresh"
    run.mkdir()
    shutil.copy(learned_work / "train.yaml", run / "config.yaml")
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml",
                    "--config", run / "config.yaml", "-o", run, "--device", "cpu")
    refused(result, learned_work, before, "is also the config input")


def test_cycle_never_writes_over_its_scenario(work, tmp_path):
    ocean = work
    shutil.copy(work / "scenario.yaml", work / "cycles.csv")
    before = snapshot(work)
    result = invoke("cycle", "--ocean", ocean, "--scenario", work / "cycles.csv", "--planner", "random", "--cycles", "1",
                    "-o", work, "--overwrite")
    refused(result, work, before, "is also the scenario input")


# ---------------------------------------------------------------- 2. two runs in one folder or file


def test_a_second_train_in_a_busy_run_folder_is_refused(learned_work):
    config = learned_work / "long.yaml"
    config.write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=100_000, checkpoint_every=100_000)))))
    run = learned_work / "busy"
    args = ["train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "--device", "cpu", "-o", run]
    first = subprocess.Popen([sys.executable, "-c", "from auvplan.cli import main; main()", *map(str, args), "--config", str(config)],
                             cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (run / train_step.RUN).exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        assert first.poll() is None, first.communicate()
        before = snapshot(run)
        result = invoke(*args, "--config", learned_work / "train.yaml")
        lines = [line for line in result.output.splitlines() if line.strip()]
        assert result.exit_code == 2 and len(lines) == 1 and "in use by another auvplan" in lines[0], result.output
        after = snapshot(run)
        assert after[Path(train_step.RUN)] == before[Path(train_step.RUN)]  # run.json is still the first run's
    finally:
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=120)
    assert first.returncode == 128 + signal.SIGTERM, err  # stopped by the signal, checkpoint saved
    assert (run / train_step.CHECKPOINT).exists()


def test_a_second_writer_of_one_output_file_is_refused(work):
    out = work / "paths2.nc"
    with files.locked(out):
        before = snapshot(work)
        refused(invoke(*plan_args(work, out)), work, before, "in use by another auvplan")
    assert invoke(*plan_args(work, out)).exit_code == 0  # released on exit
    assert not list(work.glob(".*lock*"))


def test_a_lock_of_a_killed_run_is_not_stale(work):
    """A lock held by a process that died (kill -9) is free again: flock locks die with their process."""
    out = work / "paths2.nc"
    code = f"import time; from auvplan import files\nwith files.locked({str(out)!r}):\n    print('held', flush=True); time.sleep(60)"
    holder = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)}, stdout=subprocess.PIPE)
    assert holder.stdout.readline().strip() == b"held"
    holder.kill()
    holder.wait()
    result = invoke(*plan_args(work, out))
    assert result.exit_code == 0, result.output


def test_a_second_sweep_in_a_busy_folder_is_refused(learned_work, tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"field": str(learned_work / "field.nc"), "scenarios": [str(learned_work / "scenario.yaml")],
                                     "agents": ["gru"], "seeds": [0], "config": str(learned_work / "train.yaml")}))
    out = tmp_path / "out"
    out.mkdir()
    with files.locked(out):
        before = snapshot(tmp_path)
        refused(invoke("sweep", sweep, "-o", out, "--local"), tmp_path, before, "in use by another auvplan")


# ---------------------------------------------------------------- 3. YAML alias bombs


def alias_bomb(levels: int) -> str:
    anchors = ["&l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"] + [f"&l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, levels)]
    return f"fleet:\n  starts: [[116.5, 16.0, 3]]\n  heading_deg: [{', '.join(anchors)}]\n"


def test_a_yaml_alias_bomb_is_refused_quickly_with_a_short_message(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(alias_bomb(7))  # 10⁶ leaves once expanded
    before = snapshot(tmp_path)
    line = refused(invoke("scenario", bomb), tmp_path, before, "bomb.yaml", "alias")
    assert len(line) < 300


def test_small_aliases_still_work(tmp_path):
    ok = tmp_path / "ok.yaml"
    ok.write_text("fleet:\n  starts: [&s [116.5, 16.0, 3], [116.5, 17.0, 3]]\n  heading_deg: &h 90\n  pitch_deg: 0\nname: *h\n")
    assert "expected str" in invoke("scenario", ok).output  # a plain type error, not an alias error
    ok.write_text("fleet:\n  starts: [&s [116.5, 16.0, 3], *s]\n")
    assert invoke("scenario", ok).exit_code == 0


def test_messages_never_embed_a_huge_value(tmp_path):
    huge = tmp_path / "huge.yaml"
    huge.write_text("fleet:\n  starts: [[116.5, 16.0, 3]]\n  heading_deg: [" + ", ".join(["123456789"] * 20_000) + "]\n")
    before = snapshot(tmp_path)
    line = refused(invoke("scenario", huge), tmp_path, before, "fleet.heading_deg", "expected float")
    assert len(line) < 300


# ---------------------------------------------------------------- 4. longitudes across 180°


def dateline_forecast(path: Path) -> Path:
    """A 0–360 file over 178…183° E (crossing 180°), 11 frames 12-hourly; temperature 20 + 2·(lon − 178)."""
    lon, lat, depth = np.arange(178.0, 183.01, 0.25), np.arange(10.0, 13.01, 0.25), np.array([0.5, 10.0, 50.0, 100.0])
    hours = np.arange(11) * 12.0
    t, z, y, x = np.meshgrid(hours, depth, lat, lon, indexing="ij")
    temp = 20.0 + 2.0 * (x - 178.0) - 0.01 * z + 0.0 * y + 0.01 * t
    ds = xr.Dataset(
        {"thetao": (("time", "depth", "lat", "lon"), temp, {"standard_name": "sea_water_potential_temperature", "units": "degC"})},
        coords={"time": pd.Timestamp("2020-07-01") + pd.to_timedelta(hours, unit="h"),
                "depth": ("depth", depth, {"units": "m", "positive": "down"}),
                "lat": ("lat", lat, {"units": "degrees_north"}), "lon": ("lon", lon, {"units": "degrees_east"})},
    )
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("start_lon", [180.5, -179.5])
def test_a_region_across_180_stays_contiguous_through_prep_plan_and_assimilate(tmp_path, start_lon):
    forecast = dateline_forecast(tmp_path / "forecast.nc")
    assert invoke("prep", forecast, "-o", tmp_path / "field.nc").exit_code == 0
    field = xr.open_dataset(tmp_path / "field.nc")
    np.testing.assert_allclose(field.lon.values, np.arange(178.0, 183.01, 0.25))
    np.testing.assert_allclose(field.temp.isel(time=0, depth=0, lat=0).values, 20.0 + 2.0 * (field.lon.values - 178.0) - 0.005, atol=1e-4)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(yaml.safe_dump({"fleet": {"starts": [[start_lon, 11.5, 2], [start_lon + 0.5, 12.0, 2]], "heading_deg": 0.0}}))
    result = invoke("plan", "--field", tmp_path / "field.nc", "--scenario", scenario, "--planner", "greedy", "--truth", forecast,
                    "--sensor-noise", "0", "--position-error-m", "0", "--depth-error-m", "0", "-o", tmp_path / "paths.nc")
    assert result.exit_code == 0, result.output
    paths = xr.open_dataset(tmp_path / "paths.nc")
    assert paths.lon.values[:, 0] == pytest.approx([180.5, 181.0])
    assert np.all((paths.lon >= 178.0) & (paths.lon <= 183.0))
    np.testing.assert_allclose(paths.temp_obs.values, 20 + 2 * (paths.lon.values - 178) - 0.01 * paths.depth.values
                               + 0.01 * (paths.time.values - paths.time.values[0, 0]) / np.timedelta64(1, "h"), atol=0.02)
    result = invoke("assimilate", "--prior", forecast, "--obs", tmp_path / "paths.nc", "--truth", forecast, "--members", "8",
                    "-o", tmp_path / "analysis.nc")
    assert result.exit_code == 0, result.output
    analysis = xr.open_dataset(tmp_path / "analysis.nc")
    assert analysis.attrs["n_obs"] == paths.lon.size
    # the background at each observation is the prior there (25…30 °C), not the value at the grid's west edge (20 °C)
    assert np.abs(analysis.obs_prior_mean.values - analysis.obs_value.values).mean() < 1.0
    # a paths file written in −180…180 by another tool meets the same grid points
    paths.load().assign(lon=paths.lon.where(paths.lon <= 180, paths.lon - 360)).to_netcdf(tmp_path / "paths-180.nc")
    assert invoke("assimilate", "--prior", forecast, "--obs", tmp_path / "paths-180.nc", "--truth", forecast, "--members", "8",
                  "-o", tmp_path / "analysis-180.nc").exit_code == 0
    other = xr.open_dataset(tmp_path / "analysis-180.nc")
    np.testing.assert_allclose(other.obs_prior_mean.values, analysis.obs_prior_mean.values)


# ---------------------------------------------------------------- 5. SIGTERM like SIGINT

SIGNAL_DURING_WRITE = """
import os, signal, sys
import xarray as xr
from auvplan.cli import main
original = xr.Dataset.to_netcdf
def write_then_signal(self, path, *args, **kwargs):
    original(self, path, *args, **kwargs)   # the temporary file is written ...
    os.kill(os.getpid(), signal.SIGTERM)    # ... and SIGTERM arrives before the rename
xr.Dataset.to_netcdf = write_then_signal
sys.argv = ["auvplan", *sys.argv[1:]]
main()
"""


@pytest.mark.parametrize("command", ["prep", "assimilate"])
def test_sigterm_while_writing_leaves_no_temporary_file(work, command):
    out = work / "out"
    out.mkdir()
    args = ["prep", work / "forecast.nc", "-o", out / "x.nc"] if command == "prep" else list(assimilate_args(work, out / "x.nc"))
    before = snapshot(work)
    done = subprocess.run([sys.executable, "-c", SIGNAL_DURING_WRITE, *map(str, args)], cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 128 + signal.SIGTERM, done.stderr
    assert "interrupted" in done.stderr
    assert snapshot(work) == before  # neither x.nc nor .x.nc.*.tmp


# ---------------------------------------------------------------- 6. report


def test_report_refuses_to_overwrite_and_clears_stale_figures(work, tmp_path):
    report = tmp_path / "report"
    assert invoke("report", work, "-o", report).exit_code == 0
    figures = {p.name for p in report.glob("*.png")}
    assert "field.png" in figures
    before = snapshot(tmp_path)
    refused(invoke("report", work / "paths.nc", "-o", report), tmp_path, before, "report.md", "--overwrite")
    (report / "notes.txt").write_text("mine")
    only_paths = tmp_path / "paths-only"
    only_paths.mkdir()
    shutil.copy(work / "paths.nc", only_paths)
    shutil.copy(work / "paths.metrics.json", only_paths)
    result = invoke("report", only_paths, "-o", report, "--overwrite")
    assert result.exit_code == 0, result.output
    assert "field.png" not in {p.name for p in report.glob("*.png")}  # the stale figure is gone
    assert (report / "notes.txt").read_text() == "mine"  # what is not ours stays
    assert not [p for p in tmp_path.rglob(".*") if p.name != ".gitkeep"]


def test_report_to_a_file_is_one_line(work, tmp_path):
    (tmp_path / "taken").write_text("a file")
    before = snapshot(tmp_path)
    refused(invoke("report", work, "-o", tmp_path / "taken"), tmp_path, before, "taken", "not a folder")
    refused(invoke("report", work, "-o", tmp_path / "taken" / "report"), tmp_path, before, "taken")


# ---------------------------------------------------------------- 7. NaN positions


def test_nan_positions_in_a_paths_file_are_refused(work):
    paths = xr.open_dataset(work / "paths.nc").load()
    paths["lon"].values[0, 4] = np.nan
    paths["depth"].values[1, 2] = np.nan
    paths.to_netcdf(work / "nan.nc")
    before = snapshot(work)
    refused(invoke("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "nan.nc", "-o", work / "a.nc"), work, before,
            "nan.nc", "2 valid samples", "position")


# ---------------------------------------------------------------- 8. unchecked values


@pytest.mark.parametrize("command", ["train", "plan", "assimilate", "cycle", "synth"])
def test_a_negative_seed_is_one_line(work, tmp_path, command):
    args = {
        "train": ("train", "--field", work / "field.nc", "--scenario", work / "scenario.yaml", "-o", tmp_path / "run"),
        "plan": plan_args(work, tmp_path / "p.nc"),
        "assimilate": assimilate_args(work, tmp_path / "a.nc"),
        "cycle": ("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--planner", "random", "-o", tmp_path / "c"),
        "synth": ("synth", tmp_path / "ocean"),
    }[command]
    before = snapshot(tmp_path)
    refused(invoke(*args, "--seed", "-1"), tmp_path, before, "--seed")


@pytest.mark.parametrize("hours", ["-5", "nan", "0", "inf"])
def test_synth_hours_must_make_a_window(tmp_path, hours):
    before = snapshot(tmp_path)
    refused(invoke("synth", tmp_path / "ocean", "--hours", hours, "--resolution", "0.5", "--layers", "4", "--members", "1"),
            tmp_path, before, "--hours")


@pytest.mark.parametrize("value", [".inf", ".nan", "-.inf"])
def test_infinite_speed_in_a_scenario_is_refused(work, tmp_path, value):
    text = (work / "scenario.yaml").read_text().replace("heading_deg: 180.0", f"heading_deg: 180.0\n  speed_kmh: {value}")
    (work / "scenario.yaml").write_text(text)
    before = snapshot(work)
    refused(invoke("scenario", work / "scenario.yaml"), work, before, "fleet.speed_kmh", "finite")
    refused(invoke(*plan_args(work, work / "p.nc")), work, before, "fleet.speed_kmh")


def test_an_empty_checkpoint_is_one_line(work):
    (work / "empty.pt").write_bytes(b"")
    before = snapshot(work)
    result = invoke("plan", "--field", work / "field.nc", "--scenario", work / "scenario.yaml", "--checkpoint", work / "empty.pt",
                    "-o", work / "p.nc")
    refused(result, work, before, "empty.pt", "checkpoint")


def test_info_on_a_zero_length_variable(tmp_path):
    xr.Dataset({"empty": (("x",), np.zeros(0)), "full": (("y",), np.arange(3.0))}).to_netcdf(tmp_path / "z.nc")
    result = invoke("info", tmp_path / "z.nc")
    assert result.exit_code == 0, result.output
    assert "empty" in result.output and "full" in result.output


@pytest.mark.parametrize("failure", [RuntimeError("NetCDF: HDF error"), OSError(errno.ENOSPC, "No space left on device")])
@pytest.mark.parametrize("command", ["prep", "plan", "assimilate"])
def test_a_full_disk_is_one_line_and_leaves_no_temporary_file(work, monkeypatch, failure, command):
    original = xr.Dataset.to_netcdf

    def fill_the_disk(self, path, *args, **kwargs):
        original(self, path, *args, **kwargs)  # the temporary file exists, half written ...
        raise failure  # ... when the disk fills

    monkeypatch.setattr(xr.Dataset, "to_netcdf", fill_the_disk)
    args = {"prep": ("prep", work / "forecast.nc", "-o", work / "x.nc"), "plan": plan_args(work, work / "x.nc"),
            "assimilate": assimilate_args(work, work / "x.nc")}[command]
    before = snapshot(work)
    refused(invoke(*args), work, before, "x.nc", "cannot write")


# ---------------------------------------------------------------- 9. plausibility and strict JSON


def forecast_with(path: Path, values: np.ndarray, encoding: dict | None = None) -> Path:
    cmems_like(path.with_suffix(".base.nc"))
    ds = xr.open_dataset(path.with_suffix(".base.nc")).load()
    ds["thetao"] = (ds.thetao.dims, values, {"units": "degC", "standard_name": "sea_water_potential_temperature"})
    ds.drop_vars(["uo", "vo"]).to_netcdf(path, encoding=encoding or {})
    path.with_suffix(".base.nc").unlink()
    return path


def test_prep_refuses_implausible_temperatures_and_can_be_told_otherwise(tmp_path):
    shape = (3, 4, 5, 7)
    hot = np.full(shape, 20.0)
    hot[1, 0, 2, 3] = 1e31
    forecast_with(tmp_path / "hot.nc", hot)
    raw = np.linspace(-1000, 3020, np.prod(shape)).reshape(shape).astype(np.int16)
    forecast_with(tmp_path / "raw.nc", raw, {"thetao": {"dtype": "int16"}})
    before = snapshot(tmp_path)
    args = ("--frames", "3", "--interval", "12h")
    refused(invoke("prep", tmp_path / "hot.nc", "-o", tmp_path / "f.nc", *args), tmp_path, before, "hot.nc", "1e+31", "--temp-range")
    refused(invoke("prep", tmp_path / "raw.nc", "-o", tmp_path / "f.nc", *args), tmp_path, before, "raw.nc", "-1000", "--temp-range")
    result = invoke("prep", tmp_path / "raw.nc", "-o", tmp_path / "f.nc", *args, "--temp-range", "-1000,4000")
    assert result.exit_code == 0, result.output
    refused(invoke("prep", tmp_path / "raw.nc", "-o", tmp_path / "g.nc", *args, "--temp-range", "9,1"), tmp_path,
            snapshot(tmp_path), "--temp-range")


def test_assimilate_refuses_implausible_observations(work):
    paths = xr.open_dataset(work / "paths.nc").load()
    paths["temp_obs"].values[0, 3] = 1e6
    paths.to_netcdf(work / "hot.nc")
    before = snapshot(work)
    result = invoke("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "hot.nc", "-o", work / "a.nc")
    refused(result, work, before, "hot.nc", "temp_obs", "--temp-range")
    result = invoke("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "hot.nc", "-o", work / "a.nc", "--temp-range", "-5,2e6")
    assert result.exit_code == 0, result.output


@pytest.mark.parametrize("variable, value", [("temp", np.inf), ("dtemp_rg", np.nan), ("temp_rg", -np.inf)])
def test_a_field_with_non_finite_water_cells_is_refused(work, variable, value):
    field = xr.open_dataset(work / "field.nc").load()
    water = np.argwhere(field["mask"].values.astype(bool))[0]
    field[variable].values[(0, *water)] = value
    field.to_netcdf(work / "bad.nc")
    before = snapshot(work)
    result = invoke("plan", "--field", work / "bad.nc", "--scenario", work / "scenario.yaml", "--planner", "random", "-o", work / "p.nc")
    refused(result, work, before, "bad.nc", variable, "water")


def test_metrics_json_is_strict_json_on_a_one_cell_grid(tmp_path):
    make_field().isel(lat=[5], lon=[5]).to_netcdf(tmp_path / "field.nc")
    field = xr.open_dataset(tmp_path / "field.nc")
    (tmp_path / "s.yaml").write_text(yaml.safe_dump({"fleet": {"starts": [[float(field.lon[0]), float(field.lat[0]), 2]]}}))
    result = invoke("plan", "--field", tmp_path / "field.nc", "--scenario", tmp_path / "s.yaml", "--planner", "random", "-o", tmp_path / "p.nc")
    assert result.exit_code == 0, result.output

    def refuse(constant):
        raise ValueError(f"{constant} is not JSON")

    json.loads((tmp_path / "p.metrics.json").read_text(), parse_constant=refuse)


def test_resume_with_another_seed_is_refused(learned_work):
    run = learned_work / "run"
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "-o", run,
                    "--resume", "--seed", "7", "--episodes", "8", "--device", "cpu")
    refused(result, learned_work, before, "--seed 7", "seed 0")


# ---------------------------------------------------------------- 10. cycle, usage errors, warnings


def test_cycle_on_bad_input_leaves_no_folder(work, tmp_path):
    before = snapshot(tmp_path)
    result = invoke("cycle", "--ocean", tmp_path / "nowhere", "--scenario", work / "scenario.yaml", "--planner", "random", "-o", tmp_path / "c")
    refused(result, tmp_path, before, "nowhere")
    (work / "bad.yaml").write_text("fleet: {starts: []}\n")
    before = snapshot(tmp_path)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "bad.yaml", "--planner", "random", "-o", tmp_path / "c")
    refused(result, tmp_path, before, "bad.yaml")


def test_cycle_refuses_a_policy_of_another_grid_and_leaves_nothing(work, learned_work, tmp_path):
    before = snapshot(tmp_path)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--checkpoint", learned_work / "run", "--cycles", "1",
                    "-o", tmp_path / "c")
    refused(result, tmp_path, before, "trained on a field of shape")


def test_cycle_with_an_unknown_method_is_refused(work, tmp_path):
    before = snapshot(tmp_path)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--planner", "random", "--method", "bogus", "-o", tmp_path / "c")
    refused(result, tmp_path, before, "--method", "bogus")


@pytest.mark.parametrize("args, words", [
    (("plan", "--field", "f.nc"), ("Missing option", "--scenario")),
    (("prep",), ("Missing argument",)),
    (("assimilate", "--bogus"), ("No such option", "--bogus")),
    (("train", "--episodes", "many"), ("--episodes", "integer")),
    (("bogus",), ("No such command", "bogus")),
])
def test_usage_errors_say_what_is_wrong_on_their_first_line(tmp_path, args, words):
    result = invoke(*args)
    assert result.exit_code == 2
    first = next(line for line in result.output.splitlines() if line.strip())
    for word in words:
        assert word in first, result.output
    assert len([line for line in result.output.splitlines() if line.strip()]) <= 2, result.output


def test_library_warnings_do_not_leak_on_ordinary_runs(work, monkeypatch):
    import warnings

    from auvplan.planners import random as random_planner

    original = random_planner.RandomPlanner.act

    def noisy(self, *args, **kwargs):
        np.mean(np.array([]))  # numpy: "Mean of empty slice"
        warnings.warn("torch-like advice", UserWarning, stacklevel=1)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(random_planner.RandomPlanner, "act", noisy)
    result = invoke(*plan_args(work, work / "p.nc"))
    assert result.exit_code == 0, result.output
    assert "Warning" not in result.output and "empty slice" not in result.output
    result = invoke("-v", *plan_args(work, work / "q.nc"))
    assert "empty slice" in result.output  # -v shows them, one line each


# ---------------------------------------------------------------- the promise for every command


@pytest.mark.parametrize("command", ["synth", "prep", "train", "sweep", "plan", "assimilate", "report", "cycle", "scenario", "info"])
def test_every_command_refuses_a_missing_input_in_one_line(tmp_path, command):
    missing = tmp_path / "missing.nc"
    args = {
        "synth": ("synth", tmp_path / "ocean", "--layers", "1"),
        "prep": ("prep", missing, "-o", tmp_path / "f.nc"),
        "train": ("train", "--field", missing, "--scenario", missing, "-o", tmp_path / "run"),
        "sweep": ("sweep", tmp_path / "missing.yaml", "-o", tmp_path / "out", "--local"),
        "plan": ("plan", "--field", missing, "--scenario", missing, "--planner", "random", "-o", tmp_path / "p.nc"),
        "assimilate": ("assimilate", "--prior", missing, "--obs", missing, "-o", tmp_path / "a.nc"),
        "report": ("report", missing, "-o", tmp_path / "report"),
        "cycle": ("cycle", "--ocean", tmp_path / "missing", "--scenario", missing, "--planner", "random", "-o", tmp_path / "c"),
        "scenario": ("scenario", tmp_path / "missing.yaml"),
        "info": ("info", missing),
    }[command]
    before = snapshot(tmp_path)
    refused(invoke(*args), tmp_path, before, "missing" if command != "synth" else "--layers")
