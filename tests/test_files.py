"""auvplan.files: content hashes, provenance attributes, early write checks and atomic writes."""

import hashlib
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import netCDF4
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan import __version__, files, invocation
from auvplan.errors import OutputError

WRITERS = [lambda path: files.write_text(path, "x"), lambda path: files.write_netcdf(xr.Dataset({"a": ("x", [1.0])}), path)]


def test_sha256_is_the_hash_of_the_bytes_whatever_the_chunk(tmp_path):
    data = bytes(range(256)) * 41  # 10 496 bytes: several chunks of 1000, the last one partial
    path = tmp_path / "data.bin"
    path.write_bytes(data)
    expected = hashlib.sha256(data).hexdigest()
    assert files.sha256(path) == expected
    assert files.sha256(str(path), chunk=1000) == expected
    path.write_bytes(data[:-1])
    assert files.sha256(path) != expected


def test_sha256_of_an_empty_file(tmp_path):
    (tmp_path / "empty").write_bytes(b"")
    assert files.sha256(tmp_path / "empty") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"


def test_package_versions_name_python_auvplan_and_the_stack():
    versions = files.package_versions()
    assert versions["python"] == platform.python_version()
    assert versions["auvplan"] == __version__
    assert versions["numpy"] == np.__version__ and versions["xarray"] == xr.__version__


def test_package_versions_skip_what_is_not_installed(monkeypatch):
    monkeypatch.setattr(files, "_VERSIONED", ("numpy", "surely-not-an-installed-package"))
    assert set(files.package_versions()) == {"python", "auvplan", "numpy"}


def test_provenance_names_every_input_and_its_hash(tmp_path):
    inputs = {"field": tmp_path / "field.nc", "truth": tmp_path / "sub" / "truth.nc"}
    inputs["truth"].parent.mkdir()
    inputs["field"].write_bytes(b"field bytes")
    inputs["truth"].write_bytes(b"truth bytes")
    attrs = files.provenance("plan", {"seed": 3, "out": tmp_path / "p.nc"}, inputs)
    assert attrs["auvplan_command"] == "plan" and attrs["auvplan_version"] == __version__
    assert attrs["input_field"] == "field.nc" and attrs["input_truth"] == "truth.nc"  # the name, not the full path
    assert attrs["input_field_sha256"] == hashlib.sha256(b"field bytes").hexdigest()
    assert attrs["input_truth_sha256"] == hashlib.sha256(b"truth bytes").hexdigest()
    assert json.loads(attrs["auvplan_options"]) == {"out": str(tmp_path / "p.nc"), "seed": 3}  # str() fallback for paths
    assert json.loads(attrs["auvplan_versions"]) == files.package_versions()
    assert all(isinstance(value, str) for value in attrs.values())  # NetCDF attributes


def test_provenance_without_inputs_has_no_input_attributes():
    attrs = files.provenance("synth", {}, {})
    assert not [key for key in attrs if key.startswith("input_")] and json.loads(attrs["auvplan_options"]) == {}


def test_history_is_the_utc_time_and_the_command_line(monkeypatch):
    line = files.history("plan")
    stamp, _, command = line.partition(": ")
    assert abs(pd.Timestamp(stamp) - pd.Timestamp.now(tz="UTC")) < pd.Timedelta("1min") and command == "auvplan plan (called from Python)"
    with invocation.command_line(["plan", "--field", "my field.nc"]):
        assert files.history("plan").endswith(": auvplan plan --field 'my field.nc'")  # quoted as a shell would need it
        assert files.provenance("plan", {}, {})["history"].endswith("'my field.nc'")
    assert files.history("plan").endswith("(called from Python)")  # only while the command runs


def test_netcdf_outputs_use_cf_storage_types(tmp_path):
    times = pd.date_range("2021-07-01", periods=3, freq="90min").values
    ds = xr.Dataset({"n": ("x", np.array([1, 2], np.int64)), "big": ("x", np.array([0, 2**40])), "when": ("x", times[:2])},
                    coords={"time": times, "x": [0.5, 1.5]})
    files.write_netcdf(ds, tmp_path / "a.nc", {"n": {"dtype": "int16"}})
    with netCDF4.Dataset(tmp_path / "a.nc") as raw:
        assert raw["time"].dtype == raw["when"].dtype == np.float64  # CF-1.8 has no 64-bit integers
        assert raw["n"].dtype == np.int16 and raw["big"].dtype == np.int64  # the caller's encoding wins; int64 that does not fit stays
        assert "_FillValue" not in raw["x"].ncattrs() and "_FillValue" not in raw["time"].ncattrs()  # coordinate variables have none
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "a.nc"), ds)


def test_check_writable_accepts_a_new_file_and_an_overwrite(tmp_path):
    files.check_writable(tmp_path / "new.nc", overwrite=False)
    (tmp_path / "old.nc").write_text("x")
    files.check_writable(tmp_path / "old.nc", overwrite=True)


def test_check_writable_refuses_an_existing_file_without_overwrite(tmp_path):
    (tmp_path / "old.nc").write_text("x")
    with pytest.raises(OutputError, match="already exists; pass --overwrite"):
        files.check_writable(tmp_path / "old.nc", overwrite=False)


def test_check_writable_refuses_a_missing_folder(tmp_path):
    with pytest.raises(OutputError, match=r"folder .*missing does not exist"):
        files.check_writable(tmp_path / "missing" / "out.nc", overwrite=True)


@pytest.mark.parametrize("overwrite", [False, True])
def test_check_writable_refuses_a_folder(tmp_path, overwrite):
    with pytest.raises(OutputError, match="is a folder, expected a file name"):
        files.check_writable(tmp_path, overwrite=overwrite)


def test_check_writable_refuses_an_unwritable_folder(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as root: a read-only folder is still writable")
        with pytest.raises(OutputError, match="is not writable"):
            files.check_writable(locked / "out.nc", overwrite=False)
    finally:
        locked.chmod(0o700)


def test_check_writable_reports_what_os_access_refuses(tmp_path, monkeypatch):
    """The same refusal, also where the test runs as root (os.access says no)."""
    monkeypatch.setattr(files.os, "access", lambda path, mode: False)
    with pytest.raises(OutputError, match=f"folder {tmp_path} is not writable"):
        files.check_writable(tmp_path / "out.nc", overwrite=False)


def test_atomic_path_renames_on_success_with_the_usual_mode(tmp_path):
    target = tmp_path / "out.txt"
    with files.atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp != target and not target.exists()
        tmp.write_text("done")
    assert target.read_text() == "done" and not tmp.exists()
    assert target.stat().st_mode & 0o777 == 0o666 & ~files._umask()
    assert os.listdir(tmp_path) == ["out.txt"]


def test_atomic_path_leaves_nothing_and_keeps_the_old_file_on_an_exception(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError, match="crash"):
        with files.atomic_path(target) as tmp:
            tmp.write_text("half written")
            raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.txt"]


def test_atomic_path_cleans_up_on_keyboard_interrupt(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with files.atomic_path(tmp_path / "out.txt") as tmp:
            tmp.write_text("partial")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


def test_write_text_replaces_atomically(tmp_path):
    target = tmp_path / "a.json"
    assert files.write_text(target, "one") == target
    files.write_text(str(target), "two")
    assert target.read_text() == "two" and os.listdir(tmp_path) == ["a.json"]


def test_write_netcdf_round_trips_with_its_encoding(tmp_path):
    ds = xr.Dataset({"temp": (("lat", "lon"), np.arange(6.0).reshape(2, 3))}, coords={"lat": [17.0, 17.1], "lon": [112.0, 112.1, 112.2]})
    target = files.write_netcdf(ds, tmp_path / "t.nc", {"temp": {"dtype": "float32"}})
    with xr.open_dataset(target) as back:
        assert back.temp.dtype == np.float32
        xr.testing.assert_allclose(back.load(), ds)
    assert os.listdir(tmp_path) == ["t.nc"]


@pytest.mark.parametrize("write", WRITERS, ids=["text", "netcdf"])
def test_writes_into_a_missing_folder_are_output_errors(tmp_path, write):
    with pytest.raises(OutputError, match=r"missing/out: cannot write \(No such file or directory\)"):
        write(tmp_path / "missing" / "out")


@pytest.mark.parametrize("write", WRITERS, ids=["text", "netcdf"])
def test_writes_onto_a_folder_are_output_errors_and_leave_nothing(tmp_path, write):
    target = tmp_path / "taken"
    (target / "inside").mkdir(parents=True)
    with pytest.raises(OutputError, match="taken: cannot write"):
        write(target)
    assert sorted(os.listdir(tmp_path)) == ["taken"] and os.listdir(target) == ["inside"]


@pytest.mark.parametrize("portable", [False, True], ids=["flock", "filelock"])
def test_a_lock_refuses_a_second_holder_and_is_free_after_release(tmp_path, monkeypatch, portable):
    """The flock locks of POSIX and, where there is no fcntl (Windows; here by hiding it), filelock's portable ones:
    a second claim of a held file or folder, in this process or another, is refused; a released one can be taken again."""
    if portable:
        monkeypatch.setattr(files, "fcntl", None)
    folder, out = tmp_path / "run", tmp_path / "out.nc"
    folder.mkdir()
    holder = ("import sys; from pathlib import Path; from auvplan import files\n"
              "files.fcntl = files.fcntl if sys.argv[2] == 'flock' else None\n"
              "try:\n    with files.locked(Path(sys.argv[1])): print('taken')\nexcept Exception as err: print(err)")
    for path in (out, folder):
        with files.locked(path):
            with pytest.raises(OutputError, match="in use by another auvplan run"), files.locked(path):
                pass
            if portable:
                assert (tmp_path / f".{path.name}.lock").exists()  # beside the file or the folder, never inside the folder
            other = subprocess.run([sys.executable, "-c", holder, str(path), "filelock" if portable else "flock"], capture_output=True,
                                   text=True, check=True, env=os.environ | {"PYTHONPATH": str(Path(__file__).parents[1])})
            assert "in use by another auvplan run" in other.stdout
        with files.locked(path):
            pass
        assert list(folder.iterdir()) == []
        assert portable or not list(tmp_path.glob(".*.lock"))  # (filelock leaves an unlocked lock file on POSIX; Windows removes it)
