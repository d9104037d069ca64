"""Curvilinear grids regridded to regular lon/lat with pyresample (auvplan/ocean/curvilinear.py): analytic fields, the
rotation of grid-relative currents, and the real Arctic20 ROMS subset read by prep's reader."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from scipy import ndimage

from auvplan.ocean import curvilinear, ingest
from tests.conftest import DATA


def rotated_grid(angle_deg: float = 30.0, n: int = 24, cell_deg: float = 0.1) -> xr.Dataset:
    """A ROMS-like grid rotated by ``angle_deg`` around (5° E, 60° N): ``temp = 10 + lon − 0.5·lat`` (linear), a land block,
    and grid-relative u = 1, v = 0 m s-1."""
    a = np.deg2rad(angle_deg)
    j, i = np.meshgrid(np.arange(n) - n / 2, np.arange(n) - n / 2, indexing="ij")
    lat = 60.0 + cell_deg * (i * np.sin(a) + j * np.cos(a))
    lon = 5.0 + cell_deg * (i * np.cos(a) - j * np.sin(a)) / np.cos(np.deg2rad(lat))
    temp = np.broadcast_to(10.0 + lon - 0.5 * lat, (2, 3, n, n)).copy()
    temp[:, :, :6, :6] = np.nan
    ones = np.ones_like(temp)
    return xr.Dataset(
        {"temp": (("ocean_time", "depth", "eta_rho", "xi_rho"), temp, {"units": "degC"}),
         "u": (("ocean_time", "depth", "eta_rho", "xi_rho"), ones, {"units": "m s-1"}),
         "v": (("ocean_time", "depth", "eta_rho", "xi_rho"), 0 * ones, {"units": "m s-1"})},
        coords={"lon_rho": (("eta_rho", "xi_rho"), lon, {"standard_name": "longitude", "units": "degrees_east"}),
                "lat_rho": (("eta_rho", "xi_rho"), lat, {"standard_name": "latitude", "units": "degrees_north"}),
                "ocean_time": pd.date_range("2024-01-01", periods=2, freq="6h"),
                "depth": ("depth", [0.0, 10.0, 50.0], {"units": "m", "positive": "down"})})


def test_a_linear_field_stays_linear_and_land_stays_land():
    regular = curvilinear.regular(rotated_grid(), "rotated")
    temp = regular["temp"]
    assert temp.dims == ("ocean_time", "depth", "lat", "lon")
    lon, lat = np.meshgrid(regular.lon.values, regular.lat.values)
    water = np.isfinite(temp.values[0, 0])
    assert 0.4 < water.mean() < 0.9  # the corners of the box beyond the rotated grid, and the land block, are NaN
    error = np.abs(temp.values[0, 0] - (10 + lon - 0.5 * lat))
    inner = ndimage.binary_erosion(water, iterations=2)  # 2 cells from land and the grid's edge
    # the field changes 0.2 °C per cell: Gaussian weights of the 8 nearest are within a fifth of a cell's change inside, a cell's at edges
    assert error[inner].max() < 0.05 and error[water].max() < 0.3
    assert np.isnan(temp.sel(lon=4.33, lat=58.70, method="nearest").values).all()  # inside the land block (south-west)


def test_grid_relative_currents_are_rotated_to_east_and_north():
    regular = curvilinear.regular(rotated_grid(30.0), "rotated")
    water = np.isfinite(regular["u"].values)
    np.testing.assert_allclose(regular["u"].values[water], np.cos(np.deg2rad(30.0)), atol=0.02)
    np.testing.assert_allclose(regular["v"].values[water], np.sin(np.deg2rad(30.0)), atol=0.02)  # (one-sided differences at the edges)
    assert regular["u"].attrs["standard_name"] == "eastward_sea_water_velocity"


def test_the_real_arctic20_file_is_read_on_a_regular_grid():
    ds = ingest.open_dataset(DATA / "arctic20_subset.nc")
    temp = ingest.load_temperature(ds, "arctic20", land_value=None)
    assert temp.dims == ("time", "depth", "lat", "lon") and temp.sizes["time"] == 5
    source = ds["temperature"].values
    assert np.nanmin(source) - 0.01 <= float(temp.min()) and float(temp.max()) <= np.nanmax(source) + 0.01
    assert 7.0 < temp.lon.min() and temp.lon.max() < 13.2 and 64.7 < temp.lat.min() and temp.lat.max() < 67.3
    u, v = ingest.load_currents(ds, "arctic20")
    speed_in, speed_out = np.nanmean(np.hypot(ds["u"], ds["v"])), float(np.nanmean(np.hypot(u, v)))
    assert speed_out == pytest.approx(speed_in, rel=0.15)  # a rotation keeps the speed; the regridding smooths a little


def test_a_dataset_without_2d_coordinates_is_refused():
    with pytest.raises(Exception, match="no 2-D longitude and latitude"):
        curvilinear.regular(xr.Dataset({"t": ("x", [1.0])}), "flat.nc")
