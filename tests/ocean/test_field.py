import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.contracts import field_problems, validate_field
from auvplan.errors import InputError
from auvplan.ocean.field import build_field, invert_rankgauss
from auvplan.ocean.frames import frame_times


def forecast_cube(n_time=11, shape=(4, 6, 7), seed=0):
    rng = np.random.default_rng(seed)
    nz, ny, nx = shape
    hours = np.arange(n_time) * 12.0
    base = 25.0 - np.arange(nz)[:, None, None] * 3.0 + rng.normal(0, 0.5, shape)
    trend = rng.normal(0, 0.05, shape)
    data = base[None] + trend[None] * hours[:, None, None, None]
    data[:, -1, :2, :2] = np.nan  # seabed
    return xr.DataArray(
        data, dims=("time", "depth", "lat", "lon"),
        coords={"time": pd.Timestamp("2021-07-01") + pd.to_timedelta(hours, unit="h"),
                "depth": np.arange(nz) * 20.0, "lat": np.linspace(15, 17, ny), "lon": np.linspace(112, 115, nx)},
    )


@pytest.fixture
def field():
    temp = forecast_cube()
    return build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")))


def test_field_follows_the_contract(field):
    assert validate_field(field, "field.nc") is field
    assert field.sizes["time"] == 21 and field.sizes["gtime"] == 20
    assert field.mask.dtype == np.int8 and int(field.mask.sum()) == 4 * 6 * 7 - 4


def test_rankgauss_scores_are_standard_on_water(field):
    water = field.mask.values.astype(bool)
    scores = field.temp_rg.values[:, water]
    assert abs(scores.mean()) < 0.05 and abs(scores.std() - 1) < 0.1
    assert np.isnan(field.temp_rg.values[:, ~water]).all()


def test_scores_invert_to_temperature(field):
    back = invert_rankgauss(field, "temp", field.temp_rg.values)
    water = np.isfinite(field.temp.values)
    np.testing.assert_allclose(back[water], field.temp.values[water], atol=0.05)


def test_gradient_rankgauss_is_of_the_magnitude(field):
    magnitude = np.abs(field.dtemp.values)
    scores = field.dtemp_rg.values
    water = np.isfinite(magnitude)
    order = np.argsort(magnitude[water])
    assert np.all(np.diff(scores[water][order]) >= -1e-12)  # monotone in |dtemp|, sign ignored
    np.testing.assert_allclose(invert_rankgauss(field, "dtemp", scores)[water], magnitude[water], atol=0.01)


def test_currents_join_the_field():
    temp = forecast_cube()
    u = xr.DataArray(
        np.full((6, 2, 21, 31), 0.3), dims=("time", "depth", "lat", "lon"),
        coords={"time": pd.Timestamp("2021-07-01") + pd.to_timedelta(np.arange(6) * 24, unit="h"),
                "depth": [0.0, 100.0], "lat": np.linspace(14.9, 17.1, 21), "lon": np.linspace(111.9, 115.1, 31)},
    )
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (u, -u))
    assert not field_problems(field)
    water = field.mask.values.astype(bool)
    np.testing.assert_allclose(field.u.values[:, water], 0.3)
    np.testing.assert_allclose(field.v.values[:, water], -0.3)
    assert np.isnan(field.u.values[:, ~water]).all()


def test_currents_outside_the_window_are_refused():
    temp = forecast_cube()
    u = temp.isel(time=slice(0, 2)).assign_coords(time=temp.time.values[:2] + np.timedelta64(400, "D"))
    with pytest.raises(InputError, match="do not overlap"):
        build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (u, u))
    with pytest.raises(InputError, match="cover only part"):
        build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (temp.isel(time=slice(0, 5)),) * 2)


def test_validation_lists_every_problem(field):
    broken = field.drop_vars("dtemp_rg").assign_attrs(auvplan_format="field/0")
    problems = field_problems(broken)
    assert any("dtemp_rg" in p for p in problems) and any("auvplan_format" in p for p in problems)
    with pytest.raises(InputError, match="not a valid field.nc"):
        validate_field(broken, "x.nc")
