# ruff: noqa: F811  (the fixtures of tests/test_hostile_inputs.py are imported, and named by the tests' parameters)
"""Hostile inputs, round 3 (issue 42): outputs mixed or replaced, silent wrong results, unbounded time and
internal errors — each case of the campaign through the command line (or the API), numbered as in the issue.

The promise: every bad input → exit 2 and one line naming the file or option and what is wrong; a command's
outputs are replaced together or not at all; nothing a user had is replaced without --overwrite; no command
hangs or runs unbounded.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import zlib
from pathlib import Path

import numpy as np
import pytest
import torch
import xarray as xr
import yaml

import auvplan
from auvplan import files
from auvplan.agents import checkpoint
from auvplan.errors import ConfigError, InputError, OutputError
from auvplan.steps import cycle as cycle_step
from auvplan.steps import synth as synth_step
from auvplan.steps import train as train_step
from tests.test_hostile_inputs import (  # noqa: F401 (fixtures)
    assimilate_args,
    base,
    invoke,
    learned,
    learned_work,
    plan_args,
    refused,
    snapshot,
    work,
)


def full_disk(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, "No space left on device")


def damaged_chunk(source: Path, target: Path) -> Path:
    """A copy of ``source`` (NetCDF-4, zlib-compressed variables) with its first compressed data chunk overwritten: the
    header intact, one data chunk unreadable ("NetCDF: HDF error")."""
    data = bytearray(source.read_bytes())
    found = None
    for at in range(len(data) - 2):
        if data[at] == 0x78 and data[at + 1] in (0x01, 0x5E, 0x9C, 0xDA):
            try:
                if len(zlib.decompressobj().decompress(bytes(data[at:at + 4096]))) >= 256:
                    found = at
                    break
            except zlib.error:
                continue
    assert found is not None, f"{source}: no compressed chunk"
    data[found:found + 40] = b"\xff" * 40
    target.write_bytes(bytes(data))
    return target


# ---------------------------------------------------------------- outputs replaced, mixed or half-written (1–5)


def test_1_synth_replaces_its_four_files_together_or_not_at_all(tiny_ocean_dir, tmp_path, monkeypatch):
    folder = tmp_path / "ocean"
    folder.mkdir()
    for name in synth_step.SYNTH_FILES:
        shutil.copy(tiny_ocean_dir / name, folder / name)
    before = snapshot(folder)
    datasets = {name: xr.open_dataset(tiny_ocean_dir / name).load() for name in synth_step.SYNTH_FILES}
    monkeypatch.setattr(synth_step, "simulated", lambda config, on_stage=None: (datasets, 0.5))
    write, calls = xr.Dataset.to_netcdf, []

    def second_fails(ds, path, *args, **kwargs):  # the disk fills up while the second file is written
        calls.append(path)
        if len(calls) == 2:
            Path(path).write_bytes(b"half")
            full_disk()
        return write(ds, path, *args, **kwargs)

    monkeypatch.setattr(xr.Dataset, "to_netcdf", second_fails)
    refused(invoke("synth", folder, "--seed", "9", "--overwrite"), folder, before, "cannot write", "No space left")
    assert len(calls) == 2


def test_2_cycle_replaces_its_tables_and_figure_together_and_a_failed_figure_is_one_line(work, tmp_path, monkeypatch):
    out = tmp_path / "cycles"
    out.mkdir()
    for name in cycle_step.OUTPUTS:
        (out / name).write_text("mine")
    before = snapshot(out)
    monkeypatch.setattr(cycle_step, "cycle_rmse", full_disk)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--planner", "random", "--cycles", "1",
                    "--members", "3", "-o", out, "--overwrite")
    refused(result, out, before, "cycles.png", "cannot write", "No space left")


def test_3_an_output_that_is_a_fifo_or_a_device_is_refused_even_with_overwrite(work):
    os.mkfifo(work / "fifo.nc")
    (work / "device.nc").symlink_to("/dev/null")  # (a link: were the refusal to fail, the link would be replaced, never /dev/null)
    before = snapshot(work)
    refused(invoke(*plan_args(work, work / "fifo.nc", "--overwrite")), work, before, "fifo.nc", "is a FIFO, not a regular file")
    refused(invoke(*assimilate_args(work, work / "device.nc", "--overwrite")), work, before, "device.nc", "is a device, not a regular file")
    assert (work / "fifo.nc").is_fifo() and (work / "device.nc").is_symlink()


def test_4_a_dangling_symlink_output_counts_as_existing(work):
    (work / "gone.nc").symlink_to(work / "nowhere.nc")
    before = snapshot(work)
    refused(invoke(*plan_args(work, work / "gone.nc")), work, before, "gone.nc", "already exists")
    refused(invoke(*assimilate_args(work, work / "gone.nc")), work, before, "gone.nc", "already exists")
    assert (work / "gone.nc").is_symlink()


def test_4_a_dangling_symlink_is_replaced_with_overwrite_and_put_back_by_a_failed_commit(tmp_path, monkeypatch):
    (tmp_path / "a.txt").symlink_to(tmp_path / "nowhere")
    (tmp_path / "b.txt").write_text("old")
    rename = os.replace

    def second_fails(src, dst):
        if str(dst).endswith("b.txt") and str(src).endswith(".tmp"):
            raise OSError(errno.EIO, "Input/output error")
        return rename(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(OutputError, match="no output of this run was replaced"):
        with files.transaction():
            files.write_text(tmp_path / "a.txt", "new")
            files.write_text(tmp_path / "b.txt", "new")
    assert (tmp_path / "a.txt").is_symlink() and (tmp_path / "b.txt").read_text() == "old"


@pytest.mark.parametrize("overwrite", ["no", 1, None])
def test_5_save_refuses_an_overwrite_that_is_not_a_bool(work, overwrite):
    before = snapshot(work)
    with pytest.raises(ConfigError, match="overwrite: expected True or False"):
        auvplan.save(xr.Dataset({"x": ("t", [1.0])}), work / "field.nc", overwrite=overwrite)
    assert snapshot(work) == before


# ---------------------------------------------------------------- silent wrong results (6–12)


def _sweep(folder: Path, scenario: Path, out: Path, code: int = 0) -> dict:
    sweep = folder / "sweep.yaml"
    record = checkpoint.load(folder / "run" / train_step.CHECKPOINT).record
    sweep.write_text(yaml.safe_dump({"field": str(folder / "field.nc"), "scenarios": [str(scenario)], "agents": [record.core],
                                     "seeds": [0], "episodes": record.episodes, "config": str(folder / "train.yaml")}))
    run_dir = out / scenario.stem / "runs" / f"{record.core}-s0"
    if not run_dir.exists():
        shutil.copytree(folder / "run", run_dir)
    result = invoke("sweep", sweep, "-o", out, "--local")
    assert result.exit_code == code, result.output
    return json.loads((out / "sweep.json").read_text())["runs"][0]


def test_6_a_sweep_rerun_after_its_scenario_changed_is_not_recorded_as_finished(learned_work, tmp_path):
    scenario = learned_work / "scenario.yaml"
    assert _sweep(learned_work, scenario, tmp_path / "out")["status"] == "skipped"  # the same scenario: the run is finished
    data = yaml.safe_load(scenario.read_text())
    data["fleet"]["speed_kmh"] = 3.0
    scenario.write_text(yaml.safe_dump(data))  # the same name, another content
    run = _sweep(learned_work, scenario, tmp_path / "out", code=2)  # (a sweep with a failed run exits 2)
    assert run["status"] == "failed" and "another scenario" in run["error"], run


def test_7_an_input_changed_while_plan_runs_is_refused(work, monkeypatch):
    from auvplan.steps import plan as plan_step

    roll_out = plan_step.roll_out

    def replaced_meanwhile(*args, **kwargs):
        result = roll_out(*args, **kwargs)
        scenario = (work / "scenario.yaml").read_text()
        (work / "scenario.yaml").write_text(scenario + "# edited while the plan ran\n")
        return result

    monkeypatch.setattr(plan_step, "roll_out", replaced_meanwhile)
    result = invoke(*plan_args(work, work / "out.nc"))
    assert result.exit_code == 2 and "scenario.yaml: changed while this run read it" in result.output, result.output
    assert not (work / "out.nc").exists() and not (work / "out.metrics.json").exists()


@pytest.mark.parametrize("damage", ["member", "cell"])
def test_8_an_ensemble_with_a_failed_member_is_refused_by_prep_and_assimilate(work, damage):
    ensemble = xr.open_dataset(work / "ensemble.nc").load()
    temp = ensemble.temp.copy()
    water = np.argwhere(np.isfinite(temp.isel(member=0, time=0).values))[0]
    if damage == "member":
        temp[1] = np.nan  # member 1's run failed
    else:
        temp[1, 3, water[0], water[1], water[2]] = np.nan  # one frame of one member at one water cell
    ensemble.assign(temp=temp).to_netcdf(work / "bad.nc")
    before = snapshot(work)
    refused(invoke("prep", work / "forecast.nc", "--ensemble", work / "bad.nc", "-o", work / "f.nc"), work, before,
            "bad.nc", "NaN in some members or frames but not in others")
    refused(invoke("assimilate", "--prior", work / "bad.nc", "--obs", work / "paths.nc", "--truth", work / "truth.nc", "-o", work / "a.nc"),
            work, before, "bad.nc", "NaN in some members")


@pytest.mark.parametrize("text, words", [("rewards: {sampling: 'nan gradient'}\n", ("rewards.sampling", "finite")),
                                         ("rewards: {sampling: 'inf gradient'}\n", ("rewards.sampling", "finite")),
                                         ("rewards: {sampling: '1e308 gradient + 1 info'}\n", ("rewards.sampling", "finite")),
                                         ("rewards: {k_collab: .inf}\n", ("rewards.k_collab", "finite")),
                                         ("rewards: {k_collab: 1.0e+308}\n", ("rewards.k_collab", "1e+09")),
                                         ("rewards: {penalty: -1.0e+308}\n", ("rewards.penalty", "1e+09"))])
def test_9_non_finite_or_extreme_reward_weights_are_refused(work, text, words):
    (work / "extreme.yaml").write_text((work / "scenario.yaml").read_text() + text)
    before = snapshot(work)
    refused(invoke("scenario", work / "extreme.yaml"), work, before, "extreme.yaml", *words)


def test_9_a_scenario_built_in_code_with_an_extreme_weight_is_refused(work):
    from auvplan.env import Scenario

    scenario = Scenario.from_yaml(work / "scenario.yaml")
    from dataclasses import replace

    with pytest.raises(ConfigError, match="rewards.penalty"):
        auvplan.plan(xr.open_dataset(work / "field.nc"), replace(scenario, rewards=replace(scenario.rewards, penalty=-1e308)),
                     planner="random")


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_10_a_checkpoint_with_nan_or_inf_weights_is_refused(learned_work, bad):
    path = learned_work / "run" / train_step.CHECKPOINT
    payload = torch.load(path, weights_only=True)
    name = next(iter(payload["trainer"]["online"]))
    payload["trainer"]["online"][name] = torch.full_like(payload["trainer"]["online"][name], bad)
    torch.save(payload, learned_work / "diverged.pt")
    before = snapshot(learned_work)
    result = invoke("plan", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml",
                    "--checkpoint", learned_work / "diverged.pt", "-o", learned_work / "p.nc")
    refused(result, learned_work, before, "diverged.pt", name, "NaN or infinite")


@pytest.mark.parametrize("extra, words", [(("--method", "pf", "--jitter", "1e308"), ("--jitter", "finite")),
                                          (("--method", "pf", "--jitter", "50"), ("--jitter", "to 10")),
                                          (("--obs-error", "1e308"), ("--obs-error", "finite")),
                                          (("--obs-error", "1000"), ("--obs-error", "to 100")),
                                          (("--method", "letkf", "--obs-error", "1e-300"), ("--obs-error", "from 0.001")),
                                          (("--method", "letkf", "--inflation", "1e308"), ("--inflation", "finite"))])
def test_11_assimilate_options_have_magnitude_bounds(work, extra, words):
    before = snapshot(work)
    refused(invoke(*assimilate_args(work, work / "a.nc", *extra)), work, before, *words)


def test_11_letkf_at_the_smallest_obs_error_runs(work):
    result = invoke(*assimilate_args(work, work / "a.nc", "--method", "letkf", "--obs-error", "0.001"))
    assert result.exit_code == 0, result.output
    assert np.isfinite(xr.open_dataset(work / "a.nc").temp_mean).any()


@pytest.mark.parametrize("value, words", [("1e308", ("--sensor-noise", "finite")), ("500", ("noise", "at most 5")),
                                          ("-1", ("noise", "non-negative"))])
def test_11_plan_sensor_noise_is_bounded(work, value, words):
    before = snapshot(work)
    refused(invoke(*plan_args(work, work / "p.nc", "--sensor-noise", value)), work, before, *words)


@pytest.mark.parametrize("interval, words", [("6", "no unit"), ("nan", "not a duration")])
def test_12_a_prep_interval_without_a_unit_is_refused(work, interval, words):
    before = snapshot(work)
    refused(invoke("prep", work / "forecast.nc", "-o", work / "f.nc", "--interval", interval), work, before, "--interval", words)


# ---------------------------------------------------------------- time not bounded (13–14)


@pytest.mark.parametrize("minutes, words", [("inf", "finite"), ("1e308", "finite"), ("5000", "to 1440")])
def test_13_cycle_fine_tuning_time_is_bounded(work, learned_work, tmp_path, minutes, words):
    before = snapshot(tmp_path)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--checkpoint", learned_work / "run",
                    "--train-minutes", minutes, "-o", tmp_path / "c")
    refused(result, tmp_path, before, "--train-minutes", words)


def test_14_a_netcdf_input_that_is_a_fifo_is_refused_not_waited_on(work, tmp_path):
    os.mkfifo(work / "fifo.nc")
    before = snapshot(work)
    refused(invoke("info", work / "fifo.nc"), work, before, "fifo.nc", "is a FIFO")
    refused(invoke("plan", "--field", work / "fifo.nc", "--scenario", work / "scenario.yaml", "--planner", "random", "-o", work / "p.nc"),
            work, before, "fifo.nc", "is a FIFO")
    refused(invoke("report", work, "-o", tmp_path / "r"), work, before, "fifo.nc", "is a FIFO")


def test_14_a_yaml_input_that_is_a_fifo_is_refused(work):
    os.mkfifo(work / "fifo.yaml")
    before = snapshot(work)
    refused(invoke("scenario", work / "fifo.yaml"), work, before, "fifo.yaml", "is a FIFO")


# ---------------------------------------------------------------- internal errors (exit 1) instead of one line (15–25)


@pytest.mark.parametrize("command", ["info", "prep", "assimilate prior", "assimilate truth", "plan truth"])
def test_15_a_file_with_one_damaged_chunk_is_one_line(work, command):
    role = {"info": "forecast", "prep": "forecast", "assimilate prior": "ensemble", "assimilate truth": "truth", "plan truth": "truth"}[command]
    bad = damaged_chunk(work / f"{role}.nc", work / "bad.nc")
    before = snapshot(work)
    args = {"info": ("info", bad), "prep": ("prep", bad, "-o", work / "f.nc"),
            "assimilate prior": ("assimilate", "--prior", bad, "--obs", work / "paths.nc", "-o", work / "a.nc"),
            "assimilate truth": ("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "paths.nc", "--truth", bad, "-o", work / "a.nc"),
            "plan truth": plan_args(work, work / "p.nc", "--truth", bad)}[command]
    refused(invoke(*args), work, before, "bad.nc", "cannot be read", "HDF error")


def test_16_a_prior_that_equals_the_truth_is_scored_without_dividing_by_zero(work):
    ensemble = xr.open_dataset(work / "ensemble.nc").load()
    truth = xr.open_dataset(work / "truth.nc").load()
    same = ensemble.assign(temp=ensemble.temp * 0 + truth.temp.sel(time=ensemble.time))  # every member is the truth
    same.to_netcdf(work / "same.nc")
    result = invoke("assimilate", "--prior", work / "same.nc", "--obs", work / "paths.nc", "--truth", work / "truth.nc", "-o", work / "a.nc")
    assert result.exit_code == 0, result.output
    analysis = xr.open_dataset(work / "a.nc")
    assert analysis.attrs["score_prior_degC"] == 0 and np.isnan(analysis.attrs["improvement_percent"])


@pytest.mark.parametrize("text, words", [("steps: " + "9" * 5000 + "\n", ("5,000 digits",)),
                                         ("step_hours: " + "9" * 400 + "\n", ("400 digits",)),
                                         ("steps: 123456789012\n", ("steps", "1e+09")),
                                         ("steps: 0x10\n", ("0x10", "not a decimal number")),
                                         ("steps: 010\n", ("010", "not a decimal number")),
                                         ("steps: 1:30\n", ("1:30", "not a decimal number")),
                                         ("step_hours: 1:30.5\n", ("1:30.5", "sexagesimal"))])
def test_17_yaml_numbers_that_are_huge_or_not_decimal_are_one_line(work, text, words):
    (work / "odd.yaml").write_text((work / "scenario.yaml").read_text() + text)
    before = snapshot(work)
    refused(invoke("scenario", work / "odd.yaml"), work, before, "odd.yaml", *words)


def test_17_a_train_config_with_a_huge_integer_is_one_line(learned_work):
    (learned_work / "huge.yaml").write_text((learned_work / "train.yaml").read_text().replace("episodes: 4", "episodes: " + "7" * 4400))
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "--config",
                    learned_work / "huge.yaml", "-o", learned_work / "new", "--device", "cpu")
    refused(result, learned_work, before, "huge.yaml", "4,400 digits")


def test_17_a_sweep_config_with_a_huge_seed_is_one_line(learned_work, tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"field": str(learned_work / "field.nc"), "scenarios": [str(learned_work / "scenario.yaml")],
                                     "agents": ["gru"], "config": str(learned_work / "train.yaml")}) + "seeds: [" + "1" * 30 + "]\n")
    before = snapshot(tmp_path)
    refused(invoke("sweep", sweep, "-o", tmp_path / "out", "--local"), tmp_path, before, "sweep.yaml", "seeds[0]", "4.29497e+09")


def test_18_seeds_are_bounded_to_what_the_generators_take(work, learned_work, tmp_path):
    before = snapshot(work)
    refused(invoke(*plan_args(work, work / "p.nc", "--seed", str(2**70))), work, before, "--seed", "from 0 to 4.29497e+09")
    refused(invoke(*plan_args(work, work / "p.nc", "--seed", "-3")), work, before, "--seed")
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "-o", learned_work / "new",
                    "--seed", str(2**64), "--device", "cpu")
    refused(result, learned_work, before, "--seed", "from 0 to 4.29497e+09")
    with pytest.raises(ConfigError, match="plan: seed: must be a finite number from 0 to 4.29497e"):
        auvplan.plan(xr.open_dataset(work / "field.nc"), work / "scenario.yaml", planner="random", seed=2**40)
    result = invoke("cycle", "--ocean", work, "--scenario", work / "scenario.yaml", "--planner", "random", "--seeds", f"0,{2**33}",
                    "-o", tmp_path / "c")
    assert result.exit_code == 2 and "--seeds" in result.output, result.output


def test_20_an_unreadable_yaml_is_one_line(work, monkeypatch):
    read = Path.read_text

    def denied(self, *args, **kwargs):
        if self.name == "scenario.yaml":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return read(self, *args, **kwargs)

    monkeypatch.setattr(Path, "read_text", denied)
    before = snapshot(work)
    refused(invoke("scenario", work / "scenario.yaml"), work, before, "scenario.yaml", "cannot be read", "Permission denied")


# ---------------------------------------------------------------- the bounded-number validator itself


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 1e10, -1e10, 10**400, "3"])
def test_the_one_number_validator_refuses_what_is_not_a_bounded_number(value):
    from auvplan.schema import number_problems

    (problem,) = number_problems(value, "x")
    assert problem.startswith("x: must be a finite number from -1e+09 to 1e+09")


def test_the_one_number_validator_bounds_seeds_by_their_key():
    from auvplan.schema import SEED_MAX, number_problems

    for key in ("seed", "--seed", "train.seed", "plan: seed", "--seeds"):
        assert number_problems(SEED_MAX, key) == [] and number_problems(SEED_MAX + 1, key)
    assert number_problems(-1, "episodes") == [] and number_problems(-1, "seed")



@pytest.mark.parametrize("name", ["runs/gru-s0/train_log.csv", "runs/gru-s0/run.json", "cycles.csv", "paths.metrics.json"])
def test_19_report_on_a_folder_named_like_a_side_file_is_one_line(work, tmp_path, name):
    run = work / "runs" / "gru-s0"
    run.mkdir(parents=True)
    (run / "train_log.csv").write_text("episode,fleet_reward\n1,3.5\n")
    target = work / name
    if target.exists():
        target.unlink()
    target.mkdir()
    before = snapshot(tmp_path)
    refused(invoke("report", work, "-o", tmp_path / "r"), tmp_path, before, name.rsplit("/", 1)[-1], "is a folder")


def test_19_report_on_an_unreadable_side_file_is_one_line(work, tmp_path, monkeypatch):
    read = Path.read_bytes

    def denied(self):
        if self.name == "paths.metrics.json":
            raise PermissionError(errno.EACCES, "Permission denied", str(self))
        return read(self)

    before = snapshot(tmp_path)
    with monkeypatch.context() as patch:
        patch.setattr(Path, "read_bytes", denied)
        result = invoke("report", work, "-o", tmp_path / "r")
    refused(result, tmp_path, before, "paths.metrics.json", "cannot be read", "Permission denied")


@pytest.mark.parametrize("extra, words", [(("--scheduler", "localhost"), ("--scheduler localhost", "cannot connect")),
                                          (("--scheduler", "tcp://"), ("--scheduler tcp://", "cannot connect")),
                                          (("--workers", "1", "--worker-memory", "lots"), ("--worker-memory", "'lots'")),
                                          (("--workers", "1", "--worker-memory=-5GB"), ("--worker-memory", "'-5GB'"))])
def test_21_malformed_dask_options_are_one_line(work, extra, words):
    before = snapshot(work)
    refused(invoke("prep", work / "forecast.nc", "-o", work / "f.nc", *extra), work, before, *words)


def test_22_running_out_of_memory_is_one_line(work, monkeypatch):
    from auvplan.steps import prep as prep_step

    def too_big(*_args, **_kwargs):
        raise MemoryError

    monkeypatch.setattr(prep_step, "build", too_big)
    before = snapshot(work)
    refused(invoke("prep", work / "forecast.nc", "-o", work / "f.nc", "--frames", "100000", "--interval", "4s"), work, before,
            "out of memory")


def test_23_info_summarises_a_variable_length_variable(tmp_path):
    import netCDF4

    with netCDF4.Dataset(tmp_path / "vlen.nc", "w") as ds:
        ds.createDimension("x", 3)
        ragged = ds.createVariable("ragged", ds.createVLType(np.int32, "ragged_t"), ("x",))
        for i in range(3):
            ragged[i] = np.arange(i + 1, dtype=np.int32)
        ds.createVariable("plain", "f8", ("x",))[:] = [1.0, 2.0, 3.0]
    result = invoke("info", tmp_path / "vlen.nc")
    assert result.exit_code == 0, result.output
    assert "ragged" in result.output and "plain" in result.output


@pytest.mark.parametrize("command", ["info", "scenario"])
def test_24_a_locale_that_cannot_show_the_summary_characters_does_not_fail_the_command(work, command):
    import subprocess
    import sys

    target = work / ("forecast.nc" if command == "info" else "scenario.yaml")
    result = subprocess.run([sys.executable, "-m", "auvplan", command, str(target)], capture_output=True, text=True, errors="replace",
                            env=os.environ | {"PYTHONIOENCODING": "ascii", "LC_ALL": "C", "PYTHONUTF8": "0"}, timeout=120)
    assert result.returncode == 0, result.stderr
    assert "?" in result.stdout and "Traceback" not in result.stderr


def test_25_library_log_warnings_are_hidden_and_shown_with_verbose(work, tmp_path, monkeypatch):
    import logging

    from auvplan.steps import report as report_step

    drawn = report_step.make_figures
    library = logging.getLogger("matplotlib.font_manager")  # as a fresh process has it (another test's library may have reconfigured it)
    for name, value in (("disabled", False), ("propagate", True), ("level", logging.NOTSET)):
        monkeypatch.setattr(library, name, value)

    def cold_cache(*args, **kwargs):
        logging.getLogger("matplotlib.font_manager").warning("Could not save font_manager cache [Errno 28] No space left on device")
        return drawn(*args, **kwargs)

    monkeypatch.setattr(report_step, "make_figures", cold_cache)
    result = invoke("report", work, "-o", tmp_path / "r")
    assert result.exit_code == 0 and "font_manager" not in result.output, result.output
    result = invoke("-v", "report", work, "-o", tmp_path / "r", "--overwrite")
    assert result.exit_code == 0 and "font_manager" in result.output, result.output


# ---------------------------------------------------------------- Python API and messages (26–29)


@pytest.mark.parametrize("call, words", [
    (lambda w, f, p, e: auvplan.assimilate(e, p, twins=1.5), "twins must be an integer"),
    (lambda w, f, p, e: auvplan.assimilate(e, p, twins="2"), "twins must be an integer"),
    (lambda w, f, p, e: auvplan.assimilate(e, p, twins=None), "twins must be an integer"),
    (lambda w, f, p, e: auvplan.assimilate(e, p, localization_km="50"), "localization_km must be a number"),
    (lambda w, f, p, e: auvplan.assimilate(e, p, temp_range=None), "temp_range must be"),
    (lambda w, f, p, e: auvplan.assimilate(e, p, client="host:port"), "client must be a dask.distributed Client"),
    (lambda w, f, p, e: auvplan.plan(f, w / "scenario.yaml", planner="random", planner_options="horizon=4"), "planner_options must be"),
    (lambda w, f, p, e: auvplan.plan(f, w / "scenario.yaml", checkpoint=3), "checkpoint must be a path"),
    (lambda w, f, p, e: auvplan.save(f, 3), "path must be a path"),
])
def test_26_api_arguments_of_the_wrong_type_are_the_projects_errors(work, call, words):
    field, paths, ensemble = (xr.open_dataset(work / name) for name in ("field.nc", "paths.nc", "ensemble.nc"))
    with pytest.raises(ConfigError, match=words):
        call(work, field, paths, ensemble)


def test_27_a_lazy_api_input_whose_read_fails_is_the_inputs_one_line_error(work):
    ensemble = xr.open_dataset(damaged_chunk(work / "ensemble.nc", work / "bad_ensemble.nc"))
    with pytest.raises(InputError, match="bad_ensemble.nc: cannot be read .*HDF error"):
        auvplan.assimilate(ensemble, xr.open_dataset(work / "paths.nc"))
    forecast = xr.open_dataset(damaged_chunk(work / "forecast.nc", work / "bad_forecast.nc"))
    with pytest.raises(InputError, match="bad_forecast.nc: cannot be read .*HDF error"):
        auvplan.prepare(forecast)
    field = xr.open_dataset(damaged_chunk(work / "truth.nc", work / "bad_truth.nc"))
    with pytest.raises(InputError, match="bad_truth.nc: cannot be read .*HDF error"):
        auvplan.plan(xr.open_dataset(work / "field.nc"), work / "scenario.yaml", planner="random", truth=field)


def test_28_a_model_calendar_is_named(work):
    forecast = xr.open_dataset(work / "forecast.nc", decode_times=False).load()
    forecast["time"].attrs["calendar"] = "360_day"
    forecast.to_netcdf(work / "360.nc")
    before = snapshot(work)
    refused(invoke("prep", work / "360.nc", "-o", work / "f.nc"), work, before, "360.nc", "'360_day' calendar")


def test_29_a_compare_file_that_is_not_a_paths_file_is_refused_before_any_assimilation(work, monkeypatch):
    from auvplan.steps import assimilate as assimilate_step

    windows = []
    run_window = assimilate_step.run_window
    monkeypatch.setattr(assimilate_step, "run_window", lambda *a, **k: windows.append(1) or run_window(*a, **k))
    before = snapshot(work)
    refused(invoke(*assimilate_args(work, work / "a.nc", "--compare", work / "field.nc")), work, before, "field.nc")
    assert windows == []


def test_21_a_scheduler_that_fails_to_connect_leaves_dask_as_it_was(work):
    import dask

    before, scheduler = dask.config.get("scheduler", None), dask.base.get_scheduler()
    assert invoke(*assimilate_args(work, work / "a.nc", "--scheduler", "tcp://")).exit_code == 2
    assert dask.config.get("scheduler", None) == before
    assert dask.base.get_scheduler() == scheduler  # nor as distributed's default client (xarray's file locks would use it)
