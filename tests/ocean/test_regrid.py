import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.errors import InputError
from auvplan.ocean.regrid import fill_nearest, regrid_currents, regrid_horizontal, regrid_vertical

SRC_LAT, SRC_LON = np.arange(14.5, 20.51, 0.1), np.arange(111.5, 117.51, 0.1)
DST_LAT, DST_LON = np.linspace(15, 20, 31), np.linspace(112, 117, 21)  # non-square target


def test_uniform_stays_uniform():
    values = np.full((2, SRC_LAT.size, SRC_LON.size), 0.37)
    values[:, 5:9, 10:20] = np.nan  # land does not bleed into the water
    out = regrid_horizontal(values, SRC_LAT, SRC_LON, DST_LAT, DST_LON)
    np.testing.assert_allclose(out[np.isfinite(out)], 0.37, rtol=1e-12)


def test_linear_stays_linear():
    lat, lon = np.meshgrid(SRC_LAT, SRC_LON, indexing="ij")
    out = regrid_horizontal(0.3 * lon - 0.7 * lat + 2.0, SRC_LAT, SRC_LON, DST_LAT, DST_LON)
    lat_d, lon_d = np.meshgrid(DST_LAT, DST_LON, indexing="ij")
    np.testing.assert_allclose(out, 0.3 * lon_d - 0.7 * lat_d + 2.0, atol=1e-10)


def test_vertical_is_linear_and_clamped():
    values = np.array([[0.0, 1.0, 3.0]])  # at 0, 10, 30 m
    out = regrid_vertical(values, [0.0, 10.0, 30.0], [5.0, 20.0, 50.0], axis=1)
    np.testing.assert_allclose(out, [[0.5, 2.0, 3.0]])


def test_fill_nearest_fills_water_and_blanks_land():
    values = np.full((1, 1, 3, 3), np.nan)
    values[0, 0, 0, 0] = 1.0
    mask = np.ones((1, 3, 3), bool)
    mask[0, 2, 2] = False
    out = fill_nearest(values, mask)
    assert np.isnan(out[0, 0, 2, 2]) and np.all(out[0, 0][mask[0]] == 1.0)


def component(lat, lon, hours=(0, 24)):
    data = np.full((len(hours), 2, lat.size, lon.size), 0.5)
    return xr.DataArray(
        data, dims=("time", "depth", "lat", "lon"),
        coords={"time": pd.Timestamp("2021-07-01") + pd.to_timedelta(hours, unit="h"), "depth": [0.0, 100.0], "lat": lat, "lon": lon},
    )


def test_currents_onto_the_temperature_grid():
    temp = component(DST_LAT, DST_LON)
    mask = np.ones((2, DST_LAT.size, DST_LON.size), bool)
    mask[1, :3, :3] = False
    out = regrid_currents(component(SRC_LAT, SRC_LON), temp, mask, "c.nc")
    assert out.shape == (2, 2, 31, 21)
    assert np.isnan(out[:, 1, :3, :3]).all()
    np.testing.assert_allclose(out[:, mask], 0.5)


def test_currents_that_miss_the_domain_are_refused():
    temp = component(DST_LAT, DST_LON)
    mask = np.ones((2, DST_LAT.size, DST_LON.size), bool)
    with pytest.raises(InputError, match="do not overlap"):
        regrid_currents(component(SRC_LAT + 30, SRC_LON), temp, mask, "c.nc")
    with pytest.raises(InputError, match="cover only part"):
        regrid_currents(component(SRC_LAT[20:], SRC_LON), temp, mask, "c.nc")
