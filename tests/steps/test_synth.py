import json

import numpy as np
import pytest
import xarray as xr

from auvplan.errors import OutputError
from auvplan.steps import synth as step
from tests.conftest import TINY


def test_files_have_the_layouts_users_bring(tiny_ocean_dir):
    forecast = xr.open_dataset(tiny_ocean_dir / "forecast.nc", mask_and_scale=False)
    assert forecast.t.dims == ("time", "depth", "lat", "lon") and forecast.sizes["time"] == 11
    assert "_FillValue" not in forecast.t.encoding or forecast.t.encoding["_FillValue"] is None
    assert (forecast.t.values == -10.0).any() and np.isfinite(forecast.t.values).all()
    assert np.all(np.diff(forecast.time.values) == np.timedelta64(12, "h"))

    currents = xr.open_dataset(tiny_ocean_dir / "currents.nc")
    assert currents.u.attrs["standard_name"] == "eastward_sea_water_velocity"
    assert currents.v.attrs["standard_name"] == "northward_sea_water_velocity"
    assert np.allclose(np.diff(currents.longitude.values), 0.1) and currents.sizes["time"] == 6
    assert np.all(np.diff(currents.time.values) == np.timedelta64(24, "h"))

    truth = xr.open_dataset(tiny_ocean_dir / "truth.nc")
    assert truth.sizes["time"] == 21 and {"temp", "u", "v"} <= set(truth.data_vars)
    ensemble = xr.open_dataset(tiny_ocean_dir / "ensemble.nc")
    assert ensemble.temp.dims == ("member", "time", "depth", "lat", "lon") and ensemble.sizes["member"] == TINY.members


def test_provenance_records_the_configuration(tiny_ocean_dir):
    attrs = xr.open_dataset(tiny_ocean_dir / "truth.nc").attrs
    options = json.loads(attrs["auvplan_options"])
    assert options["seed"] == TINY.seed and options["layers"] == TINY.layers
    assert "numpy" in json.loads(attrs["auvplan_versions"])
    assert 0.0 < attrs["forecast_rmse_degC"] < 5.0
    assert attrs["input_bathymetry"] == "scs_bathymetry.nc" and len(attrs["input_bathymetry_sha256"]) == 64


def test_same_seed_same_files(tmp_path, tiny_ocean_dir):
    step.run(tmp_path, TINY)
    for name in ("forecast.nc", "truth.nc", "ensemble.nc", "currents.nc"):
        again, first = (xr.open_dataset(folder / name).assign_attrs(history=None) for folder in (tmp_path, tiny_ocean_dir))  # history: when
        xr.testing.assert_identical(again, first)


def test_existing_files_are_kept_without_overwrite(tmp_path):
    (tmp_path / "truth.nc").write_text("precious")
    with pytest.raises(OutputError, match="already exists; pass --overwrite"):
        step.run(tmp_path, TINY)
    assert (tmp_path / "truth.nc").read_text() == "precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["truth.nc"]
