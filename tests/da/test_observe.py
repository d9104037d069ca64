import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.da.methods import FILTERS, make_filter
from auvplan.da.observe import ObsModel, Sensor, sample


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


def test_the_filters_r_is_its_observation_model():
    model = ObsModel(0.3)
    np.testing.assert_array_equal(model.variances(3), [0.09, 0.09, 0.09])
    for name in FILTERS:
        assert make_filter(name, obs_error=0.3).obs_model == model


def test_a_sensor_without_position_error_is_the_operator_plus_bias_and_noise():
    field = linear_field()
    points = (np.array([field.time.values[0], field.time.values[1]]), np.array([5.0, 12.0]), np.array([15.2, 15.4]), np.array([112.1, 112.3]))
    sensor = Sensor(noise=0.3, bias=0.2, position_error_m=0.0, depth_error_m=0.0)
    measured = sensor.measure(field, *points, np.random.default_rng(7))
    noise = np.random.default_rng(7).normal(0.0, 0.3, 2)
    np.testing.assert_allclose(measured, sample(field, *points) + 0.2 + noise, rtol=0, atol=1e-12)
    exact = Sensor(noise=0.0, position_error_m=0.0, depth_error_m=0.0)
    assert exact.measure(field, *points, np.random.default_rng(7)).tolist() == sample(field, *points).tolist()


def test_the_sensors_position_error_moves_where_it_samples():
    field = linear_field()
    n = 4000
    points = (np.full(n, field.time.values[0]), np.full(n, 10.0), np.full(n, 15.5), np.full(n, 112.5))
    here = sample(field, *points)
    lost = Sensor(noise=0.0, position_error_m=5000.0, depth_error_m=0.0).measure(field, *points, np.random.default_rng(3))
    # a linear field: the values spread by the field's gradient times the position error, centred where the AUV believes it is
    assert lost.std() > 0 and abs(lost.mean() - here.mean()) < 3 * lost.std() / np.sqrt(n)
    moved = Sensor(noise=0.0, position_error_m=0.0, depth_error_m=2.0).measure(field, *points, np.random.default_rng(3))
    assert moved.std() > 0


@pytest.mark.parametrize("values, key", [({"noise": -0.1}, "noise"), ({"noise": float("nan")}, "noise"), ({"bias": 50.0}, "bias"),
                                         ({"position_error_m": -1.0}, "position_error_m"), ({"depth_error_m": float("inf")}, "depth_error_m")])
def test_a_wrong_sensor_value_is_named(values, key):
    problems = Sensor(**values).problems()
    assert problems and problems[0].startswith(key)


def test_the_sensors_error_reaches_the_samples_and_never_the_filters_r():
    from auvplan.da.window import Settings

    noisy = Settings(make_filter("lpf", obs_error=0.3), sensor=Sensor(noise=2.0, bias=1.0, position_error_m=5000.0))
    np.testing.assert_array_equal(noisy.filter.variances(3), [0.09, 0.09, 0.09])  # R is what the filter assumes
    field = linear_field()
    points = (np.full(500, field.time.values[0]), np.full(500, 10.0), np.full(500, 15.5), np.full(500, 112.5))
    measured = noisy.sensor.measure(field, *points, np.random.default_rng(0))
    assert 1.7 < measured.std() < 2.3 and abs((measured - sample(field, *points)).mean() - 1.0) < 0.3  # the samples carry it
