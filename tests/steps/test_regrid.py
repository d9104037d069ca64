"""``auvplan regrid`` from the command line: the real Arctic20 subset to a regular grid prep reads; bad input refused."""

from __future__ import annotations

import pytest
import xarray as xr
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.loaders import load_field
from tests.conftest import DATA, cmems_like, message_lines

runner = CliRunner()


def test_regrid_writes_a_regular_file_that_prep_takes(tmp_path):
    out = tmp_path / "regular.nc"
    done = runner.invoke(app, ["regrid", str(DATA / "arctic20_subset.nc"), "-o", str(out), "--resolution", "0.2"])
    assert done.exit_code == 0, done.output
    ds = xr.open_dataset(out)
    assert ds["temperature"].dims == ("time", "depth", "lat", "lon") and float(ds.lat[1] - ds.lat[0]) == pytest.approx(0.2)
    assert ds.attrs["Conventions"] == "CF-1.8" and "auvplan regrid" in ds.attrs["history"]
    field = tmp_path / "field.nc"
    prepped = runner.invoke(app, ["prep", str(out), "-o", str(field), "--land-value", "none", "--frames", "5", "--interval", "1D"])
    assert prepped.exit_code == 0, prepped.output
    assert load_field(field).sizes["lat"] == ds.sizes["lat"]


def test_regrid_refuses_a_regular_file_and_a_bad_resolution_writing_nothing(tmp_path):
    out = tmp_path / "out.nc"
    regular = cmems_like(tmp_path / "regular.nc")
    for args, message in ((["regrid", str(regular), "-o", str(out)], "no 2-D longitude and latitude"),
                          (["regrid", str(DATA / "arctic20_subset.nc"), "-o", str(out), "--resolution", "0"], "--resolution: must be positive")):
        done = runner.invoke(app, args)
        lines = message_lines(done.output)
        assert done.exit_code == 2 and len(lines) == 1 and message in lines[0], done.output
        assert not out.exists()


def test_the_regridded_file_has_no_cf_errors(tmp_path):
    from tests.test_cf import ERROR, cf_findings

    out = tmp_path / "regular.nc"
    assert runner.invoke(app, ["regrid", str(DATA / "arctic20_subset.nc"), "-o", str(out)]).exit_code == 0
    assert cf_findings(out, ERROR) == []
