import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.errors import ConfigError, InputError
from auvplan.ocean.frames import frame_times, interpolate_time, linear_weights, parse_interval, time_gradient


def forecast(values_per_frame, step_h=12.0):
    """(time, depth=1, lat=2, lon=3) array whose frame k holds values_per_frame[k] everywhere."""
    times = pd.Timestamp("2021-07-01") + pd.to_timedelta(np.arange(len(values_per_frame)) * step_h, unit="h")
    data = np.asarray(values_per_frame, float)[:, None, None, None] * np.ones((1, 1, 2, 3))
    return xr.DataArray(data, dims=("time", "depth", "lat", "lon"), coords={"time": times.values})


def test_frame_times_are_evenly_spaced():
    times = frame_times(np.datetime64("2021-07-01T00:00"), 21, parse_interval("6h"))
    assert times.size == 21 and times.dtype == np.dtype("datetime64[ns]")
    assert np.all(np.diff(times) == np.timedelta64(6, "h"))
    assert times[-1] - times[0] == np.timedelta64(120, "h")


def test_eleven_frames_become_twenty_one_exact_at_the_nodes():
    rng = np.random.default_rng(0)
    da = forecast(rng.normal(20, 2, 11))
    out = interpolate_time(da, frame_times(da.time.values[0], 21, pd.Timedelta("6h")))
    np.testing.assert_array_equal(out.values[::2], da.values)  # exact, not merely close
    np.testing.assert_allclose(out.values[1::2], 0.5 * (da.values[:-1] + da.values[1:]))


def test_cubic_is_exact_at_nodes_and_reproduces_a_cubic():
    hours = np.arange(11) * 12.0
    da = forecast(1.0 + 0.01 * hours - 2e-4 * hours**2 + 1e-6 * hours**3)
    times = frame_times(da.time.values[0], 21, pd.Timedelta("6h"))
    out = interpolate_time(da, times, "cubic")
    fine = np.arange(21) * 6.0
    np.testing.assert_allclose(out.values[:, 0, 0, 0], 1.0 + 0.01 * fine - 2e-4 * fine**2 + 1e-6 * fine**3, atol=1e-9)
    np.testing.assert_allclose(out.values[::2], da.values, atol=1e-12)


def test_land_stays_nan():
    da = forecast([1.0, 2.0, 3.0, 4.0])
    da[:, 0, 1, 2] = np.nan
    for method in ("linear", "cubic"):
        out = interpolate_time(da, frame_times(da.time.values[0], 7, pd.Timedelta("6h")), method)
        assert np.isnan(out.values[:, 0, 1, 2]).all() and np.isfinite(out.values[:, 0, 0, 0]).all()


def test_frames_beyond_the_forecast_are_refused():
    da = forecast([1.0, 2.0, 3.0])  # 24 h
    with pytest.raises(InputError, match="beyond the file's time span"):
        interpolate_time(da, frame_times(da.time.values[0], 21, pd.Timedelta("6h")), path="f.nc")


def test_bad_options_are_config_errors():
    with pytest.raises(ConfigError):
        parse_interval("soon")
    with pytest.raises(ConfigError):
        frame_times(np.datetime64("2021-07-01"), 1, pd.Timedelta("6h"))
    with pytest.raises(ConfigError, match="time_method"):
        interpolate_time(forecast([1.0, 2.0]), forecast([1.0, 2.0]).time.values, "quadratic")


def test_gradient_is_the_change_over_the_step_ending_at_gtime():
    da = forecast([10.0, 10.5, 10.25, 11.0], step_h=6.0)
    grad = time_gradient(da)
    assert grad.dims[0] == "gtime"
    np.testing.assert_array_equal(grad.gtime.values, da.time.values[1:])
    np.testing.assert_allclose(grad.values[:, 0, 0, 0], [0.5, -0.25, 0.75])  # warming is positive


def test_linear_weights_rows_sum_to_one_inside_and_zero_outside():
    weights = linear_weights(np.array([0.0, 1.0, 3.0]), np.array([-1.0, 0.0, 0.5, 2.0, 3.0, 4.0]))
    np.testing.assert_allclose(weights.sum(axis=1), [0, 1, 1, 1, 1, 0])
    np.testing.assert_allclose(weights[3], [0.0, 0.5, 0.5])
