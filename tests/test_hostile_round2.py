# ruff: noqa: F811  (the fixtures of tests/test_hostile_inputs.py are imported, and named by the tests' parameters)
"""Hostile inputs, round 2 (issue 27): resource bombs from small files, outputs replaced without --overwrite,
silent wrong results and internal errors — each case of the campaign through the command line (or the API).

The promise: every bad input → exit 2 and one line naming the file, the key and what is wrong; nothing on
disk replaced without --overwrite; no input under 10 MB makes a command take more than 1 GB. Memory is
measured in-process, the test's address space capped first (:func:`bounded_memory`), so that a regression
fails with a MemoryError instead of taking the machine down.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import resource
import shutil
import signal
import zipfile
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import torch
import xarray as xr
import yaml

import auvplan
from auvplan import files
from auvplan.agents import checkpoint
from auvplan.env import FleetEnv
from auvplan.errors import AuvplanError, ConfigError, InputError
from auvplan.steps import train as train_step
from tests.conftest import message_lines
from tests.env.conftest import LAT0, LON0, N_LAT, N_LAYER, N_LON, make_field, scenario
from tests.test_hostile_inputs import (  # noqa: F401 (fixtures)
    base,
    forecast_with,
    invoke,
    learned,
    learned_work,
    plan_args,
    refused,
    snapshot,
    work,
)

MB = 2**20


# ---------------------------------------------------------------- helpers


def _status(key: str) -> int:
    """A VmSize/VmRSS/VmHWM line of /proc/self/status, in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(f"{key}:"):
            return int(line.split()[1]) * 1024
    raise KeyError(key)


@contextlib.contextmanager
def bounded_memory(extra_gb: float = 1.5):
    """Cap this process's address space at its current size plus ``extra_gb``, reset its peak RSS, and yield a
    function giving the peak RSS growth since (MB)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (_status("VmSize") + int(extra_gb * 2**30), hard))
    Path("/proc/self/clear_refs").write_text("5")  # VmHWM := VmRSS
    start = _status("VmRSS")
    try:
        yield lambda: (_status("VmHWM") - start) / MB
    finally:
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def one_line(result) -> str:
    """Exit 2 and a single 'error:' line, no traceback."""
    lines = message_lines(result.output)
    assert result.exit_code == 2 and len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]


def plan_with(folder: Path, checkpoint_path: Path, out: Path):
    return invoke("plan", "--field", folder / "field.nc", "--scenario", folder / "scenario.yaml", "--checkpoint", checkpoint_path, "-o", out)


def raw_payload(folder: Path) -> dict:
    return torch.load(folder / "run" / train_step.CHECKPOINT, weights_only=True)


def never_written(path: Path, shape: tuple[int, int, int, int], field: bool = False) -> Path:
    """A NetCDF of a few KB declaring ``t(time, depth, lat, lon)`` of ``shape`` (or a field.nc's variables),
    chunked and never written."""
    T, L, H, W = shape
    with netCDF4.Dataset(path, "w") as ds:
        dims = {"time": T, "depth": L, "lat": H, "lon": W} | ({"gtime": T - 1, "quantile": 5} if field else {})
        for name, size in dims.items():
            ds.createDimension(name, size)
        for name, start, step, attrs in (("time", 0, 6, {"units": "hours since 2021-07-01"}), ("depth", 0, 10, {"units": "m"}),
                                         ("lat", 17, 0.01, {"units": "degrees_north"}), ("lon", 112, 0.01, {"units": "degrees_east"}),
                                         ("gtime", 6, 6, {"units": "hours since 2021-07-01"})):
            if name in dims:
                var = ds.createVariable(name, "f8", (name,))
                var.setncatts(attrs)
                var[:] = start + step * np.arange(dims[name])
        names = [("temp", "time"), ("temp_rg", "time"), ("dtemp", "gtime"), ("dtemp_rg", "gtime")] if field else [("t", "time")]
        for name, time in names:
            var = ds.createVariable(name, "f4", (time, "depth", "lat", "lon"), chunksizes=(1, 1, H, W), zlib=True)
            var.units, var.standard_name = "degC", "sea_water_temperature"
        if field:
            ds.auvplan_format = "field/1"
            ds.createVariable("mask", "i1", ("depth", "lat", "lon"), chunksizes=(1, H, W), zlib=True)
            for name in ("temp_rg_quantiles", "temp_rg_references", "dtemp_rg_quantiles", "dtemp_rg_references"):
                ds.createVariable(name, "f8", ("quantile",))[:] = np.linspace(0, 1, 5)
    return path


# ---------------------------------------------------------------- resource bombs (1–3)


def test_1_a_checkpoint_declaring_a_huge_network_is_refused_before_it_is_built(learned_work):
    payload = raw_payload(learned_work)
    kwargs = payload["model_kwargs"] | {"network": payload["model_kwargs"]["network"] | {"hidden": 20000}}
    torch.save({"format": checkpoint.FORMAT, "model_kwargs": kwargs, "trainer": {"online": {}}, "n_auv": 2}, learned_work / "hidden.pt")
    assert (learned_work / "hidden.pt").stat().st_size < 4000
    before = snapshot(learned_work)
    with bounded_memory() as peak:
        result = plan_with(learned_work, learned_work / "hidden.pt", learned_work / "p.nc")
    refused(result, learned_work, before, "hidden.pt", "model_kwargs", "1,2", "parameters")
    assert peak() < 200, peak()  # was 5.2 GB


def test_2_a_checkpoint_whose_entry_inflates_is_refused_before_it_is_read(learned_work):
    source = zipfile.ZipFile(learned_work / "run" / train_step.CHECKPOINT)
    biggest = max((i for i in source.infolist() if "/data/" in i.filename), key=lambda i: i.file_size)
    with zipfile.ZipFile(learned_work / "bomb.pt", "w") as out:
        for info in source.infolist():
            if info.filename != biggest.filename:
                out.writestr(info, source.read(info.filename))
                continue
            entry = zipfile.ZipInfo(info.filename)
            entry.compress_type = zipfile.ZIP_DEFLATED
            with out.open(entry, "w", force_zip64=True) as handle:
                for _ in range(300):
                    handle.write(bytes(MB))  # 300 MB of zeros, about 0.3 MB deflated
    before = snapshot(learned_work)
    with bounded_memory() as peak:
        result = plan_with(learned_work, learned_work / "bomb.pt", learned_work / "p.nc")
    refused(result, learned_work, before, "bomb.pt", "declares", "zip bomb")
    assert peak() < 100, peak()  # was 1.9 GB at 1.5 GB inflated


@pytest.mark.parametrize("command", ["prep", "plan", "report", "assimilate-truth"])
def test_3_a_netcdf_declaring_values_it_never_wrote_is_refused_before_it_is_read(work, tmp_path, command):
    bomb = never_written(work / "bomb.nc", (21, 10, 600, 600), field=command in ("plan", "report"))
    assert bomb.stat().st_size < 100_000
    if command == "report":
        (work / "report-in").mkdir()
        shutil.move(bomb, work / "report-in" / "bomb.nc")
        shutil.copy(work / "paths.nc", work / "report-in")
    args = {"prep": ("prep", bomb, "-o", tmp_path / "f.nc"), "plan": ("plan", "--field", bomb, "--scenario", work / "scenario.yaml",
                                                                       "--planner", "random", "-o", tmp_path / "p.nc"),
            "report": ("report", work / "report-in", "-o", tmp_path / "report"),
            "assimilate-truth": ("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "paths.nc", "--truth", bomb,
                                 "-o", tmp_path / "a.nc")}[command]
    before = snapshot(tmp_path)
    with bounded_memory() as peak:
        result = invoke(*args)
    refused(result, tmp_path, before, "bomb.nc", "declares", "never written")
    assert peak() < 300, peak()  # prep was 3.1 GB, plan 2.5 GB; report drew the all-fill field


def test_3_info_summarises_a_file_that_declares_much_in_bounded_memory(tmp_path):
    bomb = never_written(tmp_path / "bomb.nc", (11, 32, 600, 600))
    with bounded_memory() as peak:
        result = invoke("info", bomb)
    assert result.exit_code == 0, result.output
    assert "0%" in result.output  # no finite value: it was never written
    assert peak() < 300, peak()  # was 1.7 GB


# ---------------------------------------------------------------- files replaced or written where they should not be (4–7)


def test_4_a_failed_metrics_write_leaves_the_earlier_pair_as_it_was(work, monkeypatch):
    assert invoke(*plan_args(work, work / "out.nc")).exit_code == 0
    before = snapshot(work)

    def full_disk(path, value, indent=2):
        raise auvplan.errors.OutputError(f"{path}: cannot write (No space left on device)")

    monkeypatch.setattr(files, "write_json", full_disk)
    refused(invoke(*plan_args(work, work / "out.nc", "--seed", "5", "--overwrite")), work, before, "out.metrics.json", "cannot write")


@pytest.mark.parametrize("fresh", [True, False])
def test_4_a_signal_between_the_renames_waits_until_both_are_done(work, monkeypatch, fresh):
    if not fresh:
        assert invoke(*plan_args(work, work / "out.nc")).exit_code == 0
    rename, calls = os.replace, []

    def signalled(src, dst):
        if str(src).endswith(".tmp") and str(dst).endswith("out.nc"):
            calls.append(dst)
            os.kill(os.getpid(), signal.SIGTERM)  # arrives between the first output's rename and the second's
        return rename(src, dst)

    monkeypatch.setattr(os, "replace", signalled)
    result = invoke(*plan_args(work, work / "out.nc", "--seed", "7", "--overwrite"))
    assert result.exit_code == 128 + signal.SIGTERM, result.output
    assert calls, "the signal was sent"
    metrics = json.loads((work / "out.metrics.json").read_text())
    assert xr.open_dataset(work / "out.nc").attrs["auvplan_options"].count('"seed": 7') == 1  # the new pair, whole
    assert metrics["planner"] == "random"
    assert not [p for p in work.iterdir() if p.name.startswith(".")]


def test_4_a_failed_rename_puts_back_what_the_earlier_ones_replaced(tmp_path, monkeypatch):
    for name in ("a.txt", "b.txt"):
        (tmp_path / name).write_text("old")
    rename = os.replace

    def second_fails(src, dst):
        if str(dst).endswith("b.txt") and ".old" not in str(dst) and str(src).endswith(".tmp"):
            raise OSError(errno.EXDEV, "Invalid cross-device link")
        return rename(src, dst)

    monkeypatch.setattr(os, "replace", second_fails)
    with pytest.raises(auvplan.errors.OutputError, match="b.txt: cannot write .* no output of this run was replaced"):
        with files.transaction():
            files.write_text(tmp_path / "a.txt", "new")
            files.write_text(tmp_path / "b.txt", "new")
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {"a.txt": "old", "b.txt": "old"}


def test_5_report_never_replaces_a_users_figure_without_overwrite(work, tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "field.png").write_bytes(b"my own picture")
    before = snapshot(tmp_path)
    refused(invoke("report", work, "-o", mine), tmp_path, before, "field.png", "--overwrite")
    assert invoke("report", work, "-o", mine, "--overwrite").exit_code == 0  # with --overwrite it may


def test_6_train_never_replaces_the_files_of_a_folder_without_a_checkpoint(learned_work):
    mine = learned_work / "mine"
    mine.mkdir()
    for name in (train_step.CONFIG, train_step.RUN, train_step.LOG):
        (mine / name).write_text("mine")
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "--config",
                    learned_work / "train.yaml", "-o", mine, "--device", "cpu")
    refused(result, learned_work, before, "mine", "config.yaml", "no checkpoint.pt")


def test_7_a_sweep_scenario_whose_stem_is_dotdot_is_refused(learned_work, tmp_path):
    shutil.copy(learned_work / "scenario.yaml", learned_work / "...yaml")  # stem ".."
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump({"field": str(learned_work / "field.nc"), "scenarios": [str(learned_work / "...yaml")],
                                     "agents": ["gru"], "seeds": [0], "config": str(learned_work / "train.yaml")}))
    before = snapshot(tmp_path)
    refused(invoke("sweep", sweep, "-o", tmp_path / "out", "--local"), tmp_path, before, "scenarios[0]", "'..'")


# ---------------------------------------------------------------- silent wrong results (8–12)


def test_8_a_zero_scale_factor_is_refused(tmp_path):
    zero = _metadata(tmp_path / "zero.nc", "scale_factor zero")  # was: a field of 20 °C (add_offset) everywhere
    before = snapshot(tmp_path)
    refused(invoke("prep", zero, "-o", tmp_path / "f.nc", "--frames", "3", "--interval", "12h"), tmp_path, before,
            "zero.nc", "'t'", "scale_factor 0")


def test_9_a_prior_in_kelvin_labelled_celsius_is_refused(work):
    prior = xr.open_dataset(work / "ensemble.nc").load()
    name = next(n for n in prior.data_vars if prior[n].ndim >= 4)
    prior[name] = prior[name] + 273.15  # units still °C
    prior.to_netcdf(work / "kelvin.nc")
    before = snapshot(work)
    result = invoke("assimilate", "--prior", work / "kelvin.nc", "--obs", work / "paths.nc", "--truth", work / "truth.nc", "-o", work / "a.nc")
    refused(result, work, before, "kelvin.nc", f"'{name}'", "plausible", "--temp-range")


def test_9_the_api_applies_the_same_plausibility_check(work):
    prior = xr.open_dataset(work / "ensemble.nc").load()
    name = next(n for n in prior.data_vars if prior[n].ndim >= 4)
    scaled = prior.assign({name: (prior[name] * 100).fillna(-999).astype(np.int32)})  # int32 × 100, as stored, unscaled
    paths, truth = xr.open_dataset(work / "paths.nc"), xr.open_dataset(work / "truth.nc")
    with pytest.raises(InputError, match="ensemble.nc: .*-999 … 3072 °C lie outside the plausible"):
        auvplan.assimilate(scaled, paths, truth=truth, members=3)
    forecast = xr.open_dataset(work / "forecast.nc").load()
    temp = next(n for n in forecast.data_vars if forecast[n].ndim == 4)
    with pytest.raises(InputError, match=f"'{temp}' holds bool"):
        auvplan.prepare(forecast.assign({temp: forecast[temp] > 20}))


def test_10_duplicate_yaml_keys_are_refused_naming_the_key_and_both_lines(tmp_path):
    twice = tmp_path / "twice.yaml"
    twice.write_text("fleet:\n  starts: [[116.5, 16.0, 3]]\n  speed_kmh: 5\n  heading_deg: 0\n  speed_kmh: 9\n")
    before = snapshot(tmp_path)
    refused(invoke("scenario", twice), tmp_path, before, "twice.yaml", "'speed_kmh'", "lines 3 and 5")
    twice.write_text("currents: true\nfleet:\n  starts: [[116.5, 16.0, 3]]\ncurrents: false\n")
    refused(invoke("scenario", twice), tmp_path, snapshot(tmp_path), "'currents'", "lines 1 and 4")
    twice.write_text("base: &b {speed_kmh: 5}\nfleet:\n  <<: *b\n  speed_kmh: 6\n  starts: [[116.5, 16.0, 3]]\n")
    assert "base: unknown key" in invoke("scenario", twice).output  # a merge key overridden is no duplicate


def test_11_a_region_outside_the_field_is_refused(work):
    field = xr.open_dataset(work / "field.nc")
    east = float(field.lon.max()) + 1.0
    text = yaml.safe_load((work / "scenario.yaml").read_text()) | {"region": {"lon": [east, east + 2.0]}}
    (work / "east.yaml").write_text(yaml.safe_dump(text))
    before = snapshot(work)
    result = invoke("plan", "--field", work / "field.nc", "--scenario", work / "east.yaml", "--planner", "random", "-o", work / "p.nc")
    refused(result, work, before, "east.yaml", "region.lon", "outside the field")


def _moves(env: FleetEnv, actions: np.ndarray) -> np.ndarray:
    """Whether each AUV of each environment moves under ``actions`` (``(E, A)``: as step() decides; ``(E, A, 81)``:
    every action at once, as the action mask decides)."""
    pos, heading = (env.pos, env.heading) if actions.ndim == 2 else (env.pos[:, :, None, :], env.heading[..., None])
    return env.transition(pos, heading, actions, env.t)["moved"]


def test_12_the_action_mask_and_step_agree_on_every_move_and_no_batch_changes_an_outcome():
    rng = np.random.default_rng(0)
    land = rng.random((N_LAYER, N_LAT, N_LON)) < 0.08  # scattered land and seabed cells, 0.1° apart: a move crosses ~4 cells
    field = make_field(u=0.3, v=-0.2, mask=~land)
    starts = [[float(LON0 + 0.1 * x), float(LAT0 + 0.1 * y), float(z + 1)] for z, y, x in np.argwhere(~land)[:3]]
    env = FleetEnv(field, scenario(starts, currents=True), n_envs=6, seed=1)
    env.reset()
    water = np.argwhere(env.obstacles.water)  # (z, y, x) of water cells, many beside land
    every = np.broadcast_to(np.arange(81), (env.n_envs, env.n_auv, 81))
    checked = 0
    for _ in range(8):  # random water positions and headings across the grid
        cells = water[rng.integers(len(water), size=(env.n_envs, env.n_auv))][..., ::-1].astype(float)
        env.pos = np.clip(cells + rng.uniform(-0.3, 0.3, cells.shape), env.obstacles.region_lo, env.obstacles.region_hi)
        env.heading = rng.uniform(-np.pi, np.pi, (env.n_envs, env.n_auv))
        allowed = _moves(env, every)
        assert np.array_equal(env.action_mask(), allowed | ~allowed.any(-1, keepdims=True))
        for action in range(81):  # step's batch (one move per AUV) decides each move as the mask's batch (81 per AUV) did
            assert np.array_equal(_moves(env, np.full((env.n_envs, env.n_auv), action)), allowed[..., action]), action
        alone = env.resized(1)
        for e in range(env.n_envs):  # one environment on its own decides as it does in the batch
            alone.pos, alone.heading, alone.t = env.pos[e:e + 1], env.heading[e:e + 1], env.t
            assert np.array_equal(_moves(alone, every[:1]), allowed[e:e + 1])
        checked += allowed.size
    assert checked > 10_000 and 0 < allowed.mean() < 1


# ---------------------------------------------------------------- internal errors → one line (13–21)


MALFORMED = {
    "model_kwargs missing": lambda p: {k: v for k, v in p.items() if k != "model_kwargs"},
    "model_kwargs a list": lambda p: p | {"model_kwargs": [1, 2]},
    "n_auv text": lambda p: p | {"n_auv": "five"},
    "config a list": lambda p: p | {"config": [1]},
    "scenario text": lambda p: p | {"scenario": "str"},
    "network width text": lambda p: p | {"model_kwargs": p["model_kwargs"] | {"network": p["model_kwargs"]["network"] | {"hidden": "x"}}},
}
WORDS = {"model_kwargs missing": "model_kwargs", "model_kwargs a list": "model_kwargs", "n_auv text": "n_auv", "config a list": "config",
         "scenario text": "scenario", "network width text": "model_kwargs.network.hidden"}


@pytest.mark.parametrize("damage", MALFORMED)
def test_13_malformed_checkpoint_metadata_is_one_line(learned_work, damage):
    torch.save(MALFORMED[damage](raw_payload(learned_work)), learned_work / "bad.pt")
    before = snapshot(learned_work)
    refused(plan_with(learned_work, learned_work / "bad.pt", learned_work / "p.nc"), learned_work, before, "bad.pt", WORDS[damage])


def test_13_a_resume_without_the_field_hash_is_one_line(learned_work):
    payload = raw_payload(learned_work)
    del payload["field_sha256"]
    torch.save(payload, learned_work / "run" / train_step.CHECKPOINT)
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "-o", learned_work / "run",
                    "--resume", "--episodes", "8", "--device", "cpu")
    refused(result, learned_work, before, "checkpoint.pt", "field_sha256 is missing")


def _metadata(path: Path, damage: str) -> Path:
    """A small forecast with one metadata item of the wrong type."""
    with netCDF4.Dataset(path, "w") as ds:
        for name, size in (("time", 3), ("depth", 2), ("lat", 3), ("lon", 4)):
            ds.createDimension(name, size)
        time = ds.createVariable("time", str if damage == "text time" else "f8", ("time",))
        for i in range(3):
            time[i] = f"day {i}" if damage == "text time" else 12.0 * i
        time.units = "hours since 2020-01-01"
        if damage == "valid_min text":
            time.setncattr_string("valid_min", "yesterday")
        for name, size in (("depth", 2), ("lat", 3), ("lon", 4)):
            var = ds.createVariable(name, str if damage == "text lat" and name == "lat" else "f8", (name,))
            for i in range(size):
                var[i] = f"{i}N" if damage == "text lat" and name == "lat" else float(i) + (10.0 if name != "depth" else 0.0)
            var.units = {"depth": "m", "lat": "degrees_north", "lon": "degrees_east"}[name]
        temp = ds.createVariable("t", "i2", ("time", "depth", "lat", "lon"))
        temp.set_auto_maskandscale(False)
        temp[:] = 2000
        temp.units = "degC"
        if damage == "scale_factor text":
            temp.setncattr_string("scale_factor", "0.01")
        elif damage == "scale_factor zero":
            temp.scale_factor, temp.add_offset = 0.0, 20.0
    return path


@pytest.mark.parametrize("damage, words", [("scale_factor text", ("'t'", "scale_factor", "not a number")),
                                           ("valid_min text", ("'time'", "valid_min", "'yesterday'")),
                                           ("text lat", ("coordinate 'lat'", "expected numbers")),
                                           ("text time", ("coordinate 'time'", "expected numbers"))])
def test_14_netcdf_metadata_of_the_wrong_type_is_one_line(tmp_path, damage, words):
    bad = _metadata(tmp_path / "bad.nc", damage)
    before = snapshot(tmp_path)
    refused(invoke("prep", bad, "-o", tmp_path / "f.nc", "--frames", "3", "--interval", "12h"), tmp_path, before, "bad.nc", *words)
    refused(invoke("info", bad), tmp_path, before, "bad.nc", *words)


def test_15_a_full_disk_during_train_is_one_line_and_leaves_no_half_made_run(learned_work, monkeypatch):
    def full(obj, target, *args, **kwargs):
        raise RuntimeError("[enforce fail at inline_container.cc:603] . PytorchStreamWriter failed writing file data/0: file write failed")

    monkeypatch.setattr(torch, "save", full)
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "--config",
                    learned_work / "train.yaml", "-o", learned_work / "fresh", "--device", "cpu", "--episodes", "1")
    refused(result, learned_work, before, "checkpoint.pt", "cannot write the checkpoint")  # no folder without a checkpoint is left


def test_15_a_full_disk_during_report_is_one_line(work, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", full)
    before = snapshot(tmp_path)
    refused(invoke("report", work, "-o", tmp_path / "report"), tmp_path, before, "cannot write the figures", "No space left")


def test_16_output_names_that_are_not_utf8_or_too_long_are_one_line(work, tmp_path):
    before = snapshot(tmp_path)
    refused(invoke(*plan_args(work, tmp_path / os.fsdecode(b"caf\xe9.nc"))), tmp_path, before, "not valid UTF-8")
    refused(invoke(*plan_args(work, tmp_path / ("p" * 250 + ".nc"))), tmp_path, before, "too long")
    refused(invoke("info", tmp_path / ("i" * 300 + ".nc")), tmp_path, before, "cannot be read", "File name too long")


@pytest.mark.parametrize("text, words", [("  speed_kmh: 1.0e+308\n", ("fleet.speed_kmh", "at most")),
                                         ("vertical_cell_km: 1.0e-300\n", ("vertical_cell_km", "at least"))])
def test_17_finite_but_extreme_scenario_numbers_are_one_line(work, text, words):
    scenario = (work / "scenario.yaml").read_text()
    scenario = scenario.replace("fleet:\n", "fleet:\n" + text) if text.startswith("  ") else scenario + text
    (work / "extreme.yaml").write_text(scenario)
    before = snapshot(work)
    refused(invoke("scenario", work / "extreme.yaml"), work, before, "extreme.yaml", *words)


def test_17_an_extreme_letkf_inflation_is_one_line(work):
    before = snapshot(work)
    refused(invoke("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "paths.nc", "--method", "letkf", "--inflation", "1e5",
                   "-o", work / "a.nc"), work, before, "--inflation", "at most 100")


@pytest.mark.parametrize("emptiness", ["no valid sample", "no trajectory"])
def test_18_a_paths_file_with_nothing_to_assimilate_is_one_line(work, emptiness):
    paths = xr.open_dataset(work / "paths.nc").load()
    paths = paths.assign(valid=paths.valid * 0) if emptiness == "no valid sample" else paths.isel(trajectory=slice(0, 0)).drop_vars("auv")
    paths.to_netcdf(work / "empty.nc", unlimited_dims=["trajectory"])  # (netCDF-4 stores a zero-size dimension only as unlimited)
    before = snapshot(work)
    refused(invoke("assimilate", "--prior", work / "ensemble.nc", "--obs", work / "empty.nc", "-o", work / "a.nc"), work, before,
            "empty.nc", "no valid sample")


def _side_file(folder: Path, damage: str) -> None:
    run = folder / "runs" / "gru-s0"
    run.mkdir(parents=True)
    (run / "train_log.csv").write_text("episode,fleet_reward\n1,3.5\n")
    (run / "run.json").write_text(json.dumps({"agent": "GE-D3QN", "scenario": "tiny", "seed": 0}))
    if damage == "run.json not JSON":
        (run / "run.json").write_text("{not json")
    elif damage == "log without fleet_reward":
        (run / "train_log.csv").write_text("episode,reward\n1,3.5\n")
    elif damage == "log with text":
        (run / "train_log.csv").write_text("episode,fleet_reward\n1,lots\n")
    elif damage == "metrics not JSON":
        (folder / "paths.metrics.json").write_text("[[[")
    else:
        analysis = xr.Dataset(attrs={"auvplan_format": "analysis/1", "compare": "{oops" if damage == "compare not JSON" else '[1, 2]'})
        analysis.to_netcdf(folder / "analysis.nc")


@pytest.mark.parametrize("damage, words", [("run.json not JSON", ("run.json", "not JSON")),
                                           ("log without fleet_reward", ("train_log.csv", "fleet_reward")),
                                           ("log with text", ("train_log.csv", "row 2", "'lots'")),
                                           ("metrics not JSON", ("paths.metrics.json", "not JSON")),
                                           ("compare not JSON", ("analysis.nc", "compare", "not JSON")),
                                           ("compare not records", ("analysis.nc", "compare", "not a list of scored path sets"))])
def test_19_report_on_malformed_side_files_is_one_line(work, tmp_path, damage, words):
    _side_file(work, damage)
    before = snapshot(tmp_path)
    refused(invoke("report", work, "-o", tmp_path / "report"), tmp_path, before, *words)


@pytest.mark.parametrize("content, words", [(b"time,score\n1,2\n", ("train_log.csv", "'time'")),
                                            (b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe", ("train_log.csv", "not a training log"))])
def test_20_resume_with_a_damaged_log_is_one_line(learned_work, content, words):
    (learned_work / "run" / train_step.LOG).write_bytes(content)
    before = snapshot(learned_work)
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "-o", learned_work / "run",
                    "--resume", "--episodes", "8", "--device", "cpu")
    refused(result, learned_work, before, *words)


def test_21_the_api_refuses_bad_arguments_with_the_projects_errors(work):
    field, paths = xr.open_dataset(work / "field.nc"), xr.open_dataset(work / "paths.nc").load()
    prior = xr.open_dataset(work / "ensemble.nc")
    for seed in (-1, 1.5):
        with pytest.raises(ConfigError, match=f"plan: seed must be an integer of at least 0, got {seed}"):
            auvplan.plan(field, work / "scenario.yaml", planner="random", seed=seed)
    with pytest.raises(ConfigError, match="assimilate: members must be an integer, got 2.5"):
        auvplan.assimilate(prior, paths, members=2.5)
    with pytest.raises(InputError, match="'lon' holds <U.* values, expected numbers"):
        auvplan.assimilate(prior, paths.assign(lon=paths.lon.astype(str)))
    forecast = xr.open_dataset(work / "forecast.nc").load()
    temp = next(n for n in forecast.data_vars if forecast[n].ndim == 4)
    with pytest.raises(InputError, match=f"'{temp}' holds <U.* values, expected numbers"):
        auvplan.prepare(forecast.assign({temp: forecast[temp].astype(str)}))


# ---------------------------------------------------------------- the smaller ones


def test_a_checkpoint_holding_objects_is_refused_for_safety_not_as_corrupt(work):
    torch.save({"format": checkpoint.FORMAT, "model": AuvplanError("not a weight")}, work / "objects.pt")
    before = snapshot(work)
    result = invoke("plan", "--field", work / "field.nc", "--scenario", work / "scenario.yaml", "--checkpoint", work / "objects.pt",
                    "-o", work / "p.nc")
    line = refused(result, work, before, "objects.pt", "not plain data or weights", "refused for safety")
    assert "corrupt" not in line


def test_train_prints_no_empty_line_before_its_refusal(learned_work):
    result = invoke("train", "--field", learned_work / "field.nc", "--scenario", learned_work / "scenario.yaml", "-o", learned_work / "run",
                    "--resume", "--seed", "7", "--device", "cpu")
    assert result.exit_code == 2 and result.output.startswith("error:"), repr(result.output[:40])
