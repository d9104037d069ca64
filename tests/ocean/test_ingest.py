import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.errors import InputError
from auvplan.ocean import ingest
from tests.conftest import DATA, analytic_temperature, hycom_like


def load(path, land_value=-10.0, temp_range=(-5.0, 45.0)):
    return ingest.load_temperature(ingest.open_dataset(path), path, land_value, temp_range)


def test_cmems_layout_is_decoded_to_canonical_axes(cmems_file):
    temp = load(cmems_file)
    assert temp.dims == ("time", "depth", "lat", "lon")
    assert temp.shape == (3, 4, 5, 7)  # non-square, lat and lon not swapped
    assert np.all(np.diff(temp.lat) > 0) and np.all(np.diff(temp.lon) > 0)
    np.testing.assert_allclose(temp.lon.values[[0, -1]], [-115.0, -112.0])
    np.testing.assert_allclose(temp.lat.values[[0, -1]], [30.0, 32.0])
    point = temp.sel(lat=31.5, lon=-114.5).isel(time=2, depth=1)
    assert float(point) == pytest.approx(analytic_temperature(24.0, 10.0, 31.5, -114.5), abs=1e-3)  # int16 packing
    assert np.isnan(temp.sel(lat=30.0, lon=-112.0)).all()  # the land column (last row/col before flipping)
    assert np.isnan(temp.sel(lat=32.0, lon=-115.0).isel(depth=-1)).all()  # the seabed cell


def test_currents_by_standard_name(cmems_file):
    u, v = ingest.load_currents(ingest.open_dataset(cmems_file), cmems_file)
    assert u.dims == ("time", "depth", "lat", "lon")
    assert float(u.isel(time=0, depth=0, lat=0, lon=0)) == pytest.approx(0.2, abs=1e-3)
    assert float(v.isel(time=0, depth=0, lat=0, lon=0)) == pytest.approx(-0.2, abs=1e-3)


def pom_like(path, values, **attrs):
    ds = xr.Dataset(
        {"t": (("time", "depth", "lat", "lon"), values, attrs)},
        coords={
            "time": pd.date_range("2021-07-01", periods=values.shape[0], freq="12h"),
            "depth": np.arange(values.shape[1]) * 10.0,
            "lat": np.linspace(15, 16, values.shape[2]),
            "lon": np.linspace(112, 113, values.shape[3]),
        },
    )
    ds.to_netcdf(path, encoding={"t": {"_FillValue": None}})
    return path


def test_pom_sentinel_and_common_name(tmp_path):
    values = np.full((2, 3, 4, 5), 25.0)
    values[:, :, 0, 0] = -10.0
    temp = load(pom_like(tmp_path / "pom.nc", values))
    assert np.isnan(temp.values[:, :, 0, 0]).all() and np.isfinite(temp.values[:, :, 1:, :]).all()
    with pytest.raises(InputError, match="-10 … 25 °C lie outside the plausible"):  # kept, the sentinel is implausible
        load(tmp_path / "pom.nc", land_value=None)
    kept = load(tmp_path / "pom.nc", land_value=None, temp_range=(-20.0, 45.0))
    assert (kept.values[:, :, 0, 0] == -10.0).all()


def test_kelvin_becomes_celsius(tmp_path):
    temp = load(pom_like(tmp_path / "k.nc", np.full((2, 2, 2, 2), 300.0), units="K"))
    np.testing.assert_allclose(temp.values, 26.85)


def test_depth_positive_up_is_flipped(tmp_path):
    path = pom_like(tmp_path / "up.nc", np.arange(2 * 3 * 2 * 2, dtype=float).reshape(2, 3, 2, 2))
    ds = xr.open_dataset(path).load()
    ds = ds.assign_coords(depth=("depth", -ds.depth.values, {"positive": "up"}))
    ds.to_netcdf(tmp_path / "up2.nc")
    temp = load(tmp_path / "up2.nc")
    np.testing.assert_allclose(temp.depth.values, [0.0, 10.0, 20.0])


@pytest.mark.parametrize("name, attrs, values", [
    ("sigma", {"standard_name": "ocean_sigma_coordinate", "formula_terms": "sigma: sigma eta: el depth: h"}, [-0.05, -0.5, -0.95]),
    ("sigma", {"units": "1"}, [-0.05, -0.5, -0.95]),  # POM's sigma without CF attributes
    ("s_rho", {"standard_name": "ocean_s_coordinate_g2"}, [-0.9, -0.5, -0.1]),
])
def test_terrain_following_levels_are_refused_with_advice(tmp_path, name, attrs, values):
    path = pom_like(tmp_path / "pom.nc", np.full((2, 3, 4, 5), 25.0))
    ds = xr.open_dataset(path).load().rename({"depth": name})
    ds = ds.assign_coords({name: (name, np.array(values), attrs)})
    if name == "s_rho":
        ds[name].attrs["axis"] = "Z"
    ds.to_netcdf(tmp_path / "sigma.nc")
    with pytest.raises(InputError, match=f"vertical coordinate '{name}' is .*not depth in metres; interpolate the file to z levels"):
        load(tmp_path / "sigma.nc")


def test_depth_in_metres_named_sigma_elsewhere_still_loads(tmp_path):
    path = pom_like(tmp_path / "pom.nc", np.full((2, 3, 4, 5), 25.0))
    ds = xr.open_dataset(path).load().rename({"depth": "sigma"})
    ds = ds.assign_coords(sigma=("sigma", [0.0, 10.0, 20.0], {"units": "m"}))  # metres: a depth, whatever its name
    ds.to_netcdf(tmp_path / "z.nc")
    np.testing.assert_allclose(load(tmp_path / "z.nc").depth.values, [0.0, 10.0, 20.0])


def test_unevenly_spaced_grids_are_refused(tmp_path):
    path = pom_like(tmp_path / "pom.nc", np.full((2, 3, 4, 5), 25.0))
    ds = xr.open_dataset(path).load()
    ds.assign_coords(lat=[15.0, 15.1, 15.3, 15.6]).to_netcdf(tmp_path / "uneven.nc")
    with pytest.raises(InputError, match=r"lat is not evenly spaced \(steps 0.1…0.3°\); regrid"):
        load(tmp_path / "uneven.nc")
    jitter = ds.lon.values + np.array([0.0, 1e-6, -1e-6, 0.0, 1e-6])  # float rounding of a regular grid: accepted
    assert load_ok(ds.assign_coords(lon=jitter), tmp_path / "rounded.nc")


def load_ok(ds, path) -> bool:
    ds.to_netcdf(path)
    return load(path).sizes["lon"] == ds.sizes["lon"]


def test_non_monotonic_coordinate_is_refused(tmp_path):
    path = pom_like(tmp_path / "bad.nc", np.ones((2, 2, 3, 2)))
    ds = xr.open_dataset(path).load()
    ds.assign_coords(lat=[15.0, 15.5, 15.2]).to_netcdf(tmp_path / "bad2.nc")
    with pytest.raises(InputError, match="'lat' is not strictly monotonic"):
        load(tmp_path / "bad2.nc")


def test_real_glorys_file_with_time_beyond_valid_max(caplog):
    path = DATA / "glorys_na_2012.nc"
    temp = load(path)
    assert temp.sizes["time"] == 2 and temp.sizes["lat"] == 12 and temp.sizes["lon"] == 18
    assert str(temp.time.values[1])[:10] == "2012-12-31"
    assert "outside the variable's valid_min/valid_max" in caplog.text
    assert 0.0 < float(temp.max()) < 15.0  # int16-packed North Atlantic temperatures, decoded


def test_real_glorys_single_frame_is_refused():
    with pytest.raises(InputError, match="single time frame"):
        load(DATA / "glorys_coarse_one_frame.nc")


def test_real_curvilinear_grid_is_regridded_on_reading():
    temp = load(DATA / "arctic20_subset.nc")  # (tests/ocean/test_curvilinear.py checks the values)
    assert temp.dims == ("time", "depth", "lat", "lon") and temp.lat.ndim == 1


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: p.write_text("not a netcdf file"), "not a readable NetCDF file"),
        (lambda p: xr.Dataset({"salt": (("time", "lat", "lon"), np.ones((2, 2, 2)))}).to_netcdf(p), "no temperature variable"),
        (
            lambda p: xr.Dataset(
                {"temp": (("depth", "lat", "lon"), np.ones((2, 2, 2)))}, coords={"lat": [1.0, 2.0], "lon": [1.0, 2.0], "depth": [0.0, 5.0]}
            ).to_netcdf(p),
            "no time dimension",
        ),
        (lambda p: pom_like(p, np.full((2, 2, 2, 2), np.nan)), "missing everywhere"),
    ],
)
def test_bad_files(tmp_path, make, message):
    path = tmp_path / "bad.nc"
    make(path)
    with pytest.raises(InputError, match=message):
        load(path)


def test_missing_file():
    with pytest.raises(InputError, match="no such file"):
        ingest.open_dataset("/nonexistent/forecast.nc")


def test_a_hycom_subset_keeps_tau_as_numbers_and_decodes_time(tmp_path):
    path = hycom_like(tmp_path / "hycom.nc")
    ds = ingest.open_dataset(path)
    assert ds["time"].dtype.kind == "M" and pd.Timestamp(ds["time"].values[0]) == pd.Timestamp("2020-07-01")
    assert ds["tau"].dtype.kind == "f" and ds["tau"].attrs["units"] == "hours since analysis"
    np.testing.assert_array_equal(ds["tau"].values, [0.0, 3.0, 6.0, 9.0])
    temp = ingest.load_temperature(ds, path)
    assert float(temp.isel(time=1, depth=1, lat=0, lon=0)) == pytest.approx(analytic_temperature(3.0, 10.0, 30.0, -116.0), abs=1e-3)
    assert np.isnan(temp.values[:, :, -1, -1]).all()  # the int16 _FillValue: land


@pytest.mark.parametrize("units", ["hours since analysis", "fortnights since 2000-01-01", "hours since the big bang began in earnest"])
def test_an_undecodable_time_is_named_with_its_units(tmp_path, units):
    path = hycom_like(tmp_path / "hycom.nc")
    ds = xr.open_dataset(path, decode_times=False)
    ds["time"].attrs["units"] = units
    ds.to_netcdf(tmp_path / "bad.nc")
    with pytest.raises(InputError) as caught:
        ingest.open_dataset(tmp_path / "bad.nc")
    message = str(caught.value)
    assert message.startswith(f"{tmp_path / 'bad.nc'}: time variable 'time' (units {units!r}, calendar 'gregorian') cannot be decoded")
    assert "decode_times" not in message and "\n" not in message  # xarray's advice names its own options, not auvplan's


def test_a_temperature_is_labelled_with_its_kind(tmp_path, cmems_file):
    """Its own standard_name, else its model's name (POM's t and CMEMS' thetao are potential, HYCOM's water_temp in
    situ), else CF's generic sea_water_temperature: what field.nc's temp, paths.nc's temp_obs and the analysis carry."""
    assert load(cmems_file).attrs["standard_name"] == "sea_water_potential_temperature"
    assert load(hycom_like(tmp_path / "hycom.nc")).attrs["standard_name"] == "sea_water_temperature"
    pom = load(pom_like(tmp_path / "pom.nc", np.full((2, 3, 4, 5), 25.0)))
    assert pom.attrs == {"units": "degC", "standard_name": "sea_water_potential_temperature", "long_name": "sea water potential temperature"}
    assert ingest.temperature_standard_name({}, "Temperature") == "sea_water_temperature"
    assert ingest.temperature_standard_name({"standard_name": "sea_water_conservative_temperature"}, "t") == "sea_water_conservative_temperature"
    assert ingest.temperature_standard_name({"standard_name": "air_temperature"}, "thetao") == "sea_water_potential_temperature"
