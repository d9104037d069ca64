import numpy as np
import pandas as pd
import xarray as xr

from auvplan.da.methods import FILTERS, make_filter
from auvplan.da.observe import ObsModel, sample


def linear_field(nan_corner=False):
    time = pd.Timestamp("2021-07-01") + pd.to_timedelta(np.arange(3) * 6, unit="h")
    depth, lat, lon = np.array([0.0, 10.0, 30.0]), np.linspace(15, 16, 5), np.linspace(112, 114, 7)
    t, z, y, x = np.meshgrid(np.arange(3) * 6.0, depth, lat, lon, indexing="ij")
    values = 20 + 0.5 * t - 0.1 * z + 2 * y - 1.5 * x
    if nan_corner:
        values[:, :, 0, 0] = np.nan
    return xr.DataArray(values, dims=("time", "depth", "lat", "lon"), coords={"time": time, "depth": depth, "lat": lat, "lon": lon})


def test_linear_in_time_and_trilinear_in_space_is_exact_for_a_linear_field():
    field = linear_field()
    hours = np.array([1.5, 7.0, 11.9])
    z, y, x = np.array([3.0, 17.0, 29.0]), np.array([15.1, 15.55, 15.9]), np.array([112.3, 113.1, 113.95])
    times = (pd.Timestamp("2021-07-01") + pd.to_timedelta(hours, unit="h")).values
    np.testing.assert_allclose(sample(field, times, z, y, x), 20 + 0.5 * hours - 0.1 * z + 2 * y - 1.5 * x)


def test_land_corners_are_left_out():
    field = linear_field(nan_corner=True)
    t = np.array([field.time.values[0]])
    value = sample(field, t, np.array([0.0]), np.array([15.1]), np.array([112.1]))
    assert np.isfinite(value).all()
    assert np.isnan(sample(field, t, np.array([0.0]), np.array([15.0]), np.array([112.0]))).all()


def test_leading_member_dimension():
    field = xr.concat([linear_field(), linear_field() + 1.0], dim="member")
    out = sample(field, field.time.values[:2], np.array([0.0, 10.0]), np.array([15.0, 16.0]), np.array([112.0, 114.0]))
    assert out.shape == (2, 2)
    np.testing.assert_allclose(out[1] - out[0], 1.0)


def test_the_observation_model_is_the_operator_plus_its_noise_and_the_filters_r():
    field = linear_field()
    points = (np.array([field.time.values[0], field.time.values[1]]), np.array([5.0, 12.0]), np.array([15.2, 15.4]), np.array([112.1, 112.3]))
    model = ObsModel(0.3)
    simulated = model.simulate(field, *points, np.random.default_rng(7))
    noise = np.random.default_rng(7).normal(0.0, 0.3, 2)
    np.testing.assert_allclose(simulated, sample(field, *points) + noise, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(model.variances(3), [0.09, 0.09, 0.09])
    for name in FILTERS:
        assert make_filter(name, obs_error=0.3).obs_model == model  # the filter's R is the model a twin experiment simulates with
    assert ObsModel(0.0).simulate(field, *points, np.random.default_rng(7)).tolist() == sample(field, *points).tolist()
