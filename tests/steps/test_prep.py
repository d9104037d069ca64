import json

import numpy as np
import pytest
import xarray as xr

from auvplan.contracts import validate_field
from auvplan.errors import InputError, OutputError
from auvplan.io import sha256
from auvplan.ocean import synth
from auvplan.steps import prep
from auvplan.steps.prep import PrepOptions
from tests.conftest import DATA, TINY


@pytest.fixture(scope="module")
def tiny_field(tiny_ocean_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("field") / "field.nc"
    prep.run(tiny_ocean_dir / "forecast.nc", out, tiny_ocean_dir / "currents.nc")
    return xr.open_dataset(out), out


def test_field_from_the_synthetic_forecast(tiny_field, tiny_ocean_dir):
    field, path = tiny_field
    validate_field(field, path)
    forecast = xr.open_dataset(tiny_ocean_dir / "forecast.nc")
    decoded = forecast.t.where(forecast.t != -10.0)
    np.testing.assert_array_equal(field.temp.values[::2], decoded.values.astype(np.float32))  # exact at the forecast frames
    assert (field.mask.values == np.isfinite(decoded.values).all(axis=0)).all()


def test_regridded_currents_match_the_currents_of_the_forecast(tiny_field, tiny_ocean_dir):
    field, _ = tiny_field
    currents = xr.open_dataset(tiny_ocean_dir / "currents.nc").rename(latitude="lat", longitude="lon")
    # the 1/10° currents, sampled at the field's cell centres and frames, are what the regrid must give
    reference = currents.u.interp(lat=field.lat, lon=field.lon).interp(time=field.time)
    water = field.mask.values.astype(bool)
    error = np.abs(field.u.values - reference.values)[:, water]
    assert np.nanmax(error) < 0.05 and np.nanmean(error) < 0.01


def test_provenance_hashes_the_inputs(tiny_field, tiny_ocean_dir):
    field, _ = tiny_field
    assert field.attrs["input_forecast_sha256"] == sha256(tiny_ocean_dir / "forecast.nc")
    assert field.attrs["input_currents_sha256"] == sha256(tiny_ocean_dir / "currents.nc")
    assert json.loads(field.attrs["auvplan_options"])["frames"] == 21


def test_real_glorys_file_prepares_with_its_own_velocities(tmp_path, caplog):
    out = tmp_path / "field.nc"
    field = prep.run(DATA / "glorys_na_2012.nc", out)
    assert {"u", "v"} <= set(field.data_vars) and field.sizes["time"] == 21
    assert np.all(np.diff(field.lat.values) > 0)
    assert "valid_min/valid_max" in caplog.text and "blends of two distant states" in caplog.text


def test_cubic_and_custom_frames(tiny_ocean_dir, tmp_path):
    field = prep.run(tiny_ocean_dir / "forecast.nc", tmp_path / "f.nc", options=PrepOptions(frames=11, interval="12h", time_method="cubic"))
    assert field.sizes["time"] == 11 and "u" not in field


def test_output_may_not_replace_an_input(tiny_ocean_dir, tmp_path):
    forecast = tmp_path / "forecast.nc"
    forecast.write_bytes((tiny_ocean_dir / "forecast.nc").read_bytes())
    with pytest.raises(OutputError, match="is also an input"):
        prep.run(forecast, forecast, overwrite=True)


def test_non_overlapping_currents_are_refused(tiny_ocean_dir, tmp_path):
    moved = xr.open_dataset(tiny_ocean_dir / "currents.nc").load()
    moved = moved.assign_coords(longitude=moved.longitude + 20.0)
    moved.to_netcdf(tmp_path / "far.nc")
    with pytest.raises(InputError, match="do not overlap"):
        prep.run(tiny_ocean_dir / "forecast.nc", tmp_path / "f.nc", tmp_path / "far.nc")
    assert not (tmp_path / "f.nc").exists()
