"""The maths of the prior ensembles (auvplan/ocean/ensemble.py): perturbations of the scales and amplitude asked,
displacement, EnOI anomalies of a series, the lagged issues, and the spread by depth."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.errors import ConfigError, InputError
from auvplan.ocean import ensemble as core

DEPTH = np.array([0.0, 50.0, 100.0, 200.0])


def forecast(frames: int = 3, n: int = 40, cell_deg: float = 0.1, start: str = "2024-01-01", step_h: float = 6.0, land: bool = True,
             pattern=None) -> xr.DataArray:
    """``(time, depth, lat, lon)`` on a regular 0.1° grid near the equator (11 km cells); a west–east front by default."""
    lat, lon = np.arange(n) * cell_deg, 100.0 + np.arange(n) * cell_deg
    y, x = np.meshgrid(lat, lon, indexing="ij")
    plane = 20.0 + 2.0 * np.tanh((x - x.mean()) / 0.5) if pattern is None else pattern(y, x)
    values = np.broadcast_to(plane, (frames, DEPTH.size, n, n)) - 0.01 * DEPTH[None, :, None, None]
    values = values.copy()
    if land:
        values[:, :, :4, :4] = np.nan
    times = pd.Timestamp(start) + pd.to_timedelta(np.arange(frames) * step_h, unit="h")
    return xr.DataArray(values, dims=core.DIMS, coords={"time": times, "depth": DEPTH, "lat": lat, "lon": lon})


def test_perturbations_have_the_amplitude_and_the_correlation_lengths_asked():
    settings = core.PerturbSettings(length_km=55.0, depth_m=80.0, amplitude=(0.5,))
    members = core.perturbed_members(forecast(land=False), 200, np.random.default_rng(1), settings)
    noise = (members - members.mean("member")).isel(time=0).values  # (member, depth, lat, lon)
    assert noise.std() == pytest.approx(0.5, rel=0.1)
    lag = 5  # cells of 11.1 km: 55 km
    inner = noise[:, :, 10:30, 10:30]
    horizontal = np.mean(inner * noise[:, :, 10:30, 10 + lag:30 + lag]) / np.mean(inner ** 2)
    assert horizontal == pytest.approx(np.exp(-0.5), abs=0.1)  # exp(−r²/2L²) at r = L
    vertical = np.mean(noise[:, 0] * noise[:, 1]) / np.sqrt(np.mean(noise[:, 0] ** 2) * np.mean(noise[:, 1] ** 2))
    assert vertical == pytest.approx(np.exp(-0.5 * (50 / 80) ** 2), abs=0.08)
    assert np.allclose(members.isel(time=0).values - members.isel(time=2).values,
                       forecast(land=False).isel(time=0).values - forecast(land=False).isel(time=2).values)  # the same at every frame


def test_land_stays_land_and_the_same_seed_gives_the_same_members():
    settings = core.PerturbSettings(amplitude=(0.3,))
    a, b = (core.perturbed_members(forecast(), 4, np.random.default_rng(7), settings) for _ in range(2))
    np.testing.assert_array_equal(a.values, b.values)
    assert np.isnan(a.values[:, :, :, :4, :4]).all() and np.isfinite(a.values[:, :, :, 10:, 10:]).all()
    other = core.perturbed_members(forecast(), 4, np.random.default_rng(8), settings)
    assert not np.allclose(other.values[:, :, :, 10:, 10:], a.values[:, :, :, 10:, 10:])


def test_the_amplitude_is_estimated_from_the_forecasts_own_variability_on_the_scale():
    flat = core.estimated_amplitude(np.full((2, 20, 20), 15.0), (2.0, 2.0))
    assert np.allclose(flat, 0.0)
    front = forecast().isel(time=0).values
    estimate = core.estimated_amplitude(front, (2.0, 2.0))
    assert (estimate > 0.05).all() and (estimate < 2.0).all()  # a 4 °C front has variability at the 30-km scale


def test_a_displacement_moves_features_and_leaves_a_uniform_field_alone():
    settings = core.PerturbSettings(length_km=80.0, amplitude=(0.0,), displacement_km=20.0)
    moved = core.perturbed_members(forecast(land=False), 16, np.random.default_rng(2), settings)
    spread = moved.std("member").isel(time=0, depth=0).values
    assert spread[:, 18:22].mean() > 0.3 and spread[:, :5].mean() < 0.05  # spread at the front, none far from it
    flat = forecast(land=False, pattern=lambda y, x: np.full(y.shape, 12.0))
    assert np.allclose(core.perturbed_members(flat, 4, np.random.default_rng(2), settings).values, flat.values[None])


@pytest.mark.parametrize("settings, message", [
    (core.PerturbSettings(length_km=5000.0), "--length-km: 5000 km is beyond the domain"),
    (core.PerturbSettings(depth_m=900.0), "--depth-m: 900 m is beyond the depth range"),
    (core.PerturbSettings(amplitude=(0.1, 0.2)), "--amplitude: give 1 value or one per layer"),
])
def test_scales_beyond_the_domain_are_refused(settings, message):
    with pytest.raises(ConfigError, match=message):
        core.check_scales(settings, forecast(), "f.nc")


def test_settings_out_of_range_are_problems():
    assert core.PerturbSettings(length_km=0.0).problems()[0].startswith("length_km: must be positive")
    assert core.PerturbSettings(displacement_km=-1.0).problems()[0].startswith("displacement_km")
    assert core.PerturbSettings(amplitude=(-0.1,)).problems()[0].startswith("amplitude")


def series_of(days: int, step_h: float = 24.0) -> xr.DataArray:
    """A daily series whose anomaly about a 30-day running mean is a known 10-day oscillation times a pattern."""
    n = int(days * 24 / step_h)
    base = forecast(frames=n, step_h=step_h, start="2023-01-01", land=False)
    hours = np.arange(n) * step_h
    wave = np.sin(2 * np.pi * hours / 240.0)[:, None, None, None]
    return base + wave * np.linspace(0.0, 1.0, base.sizes["lon"])[None, None, None, :]


def test_series_members_are_the_forecast_plus_re_centred_scaled_anomalies():
    window = forecast(frames=5, step_h=6.0)
    members = core.series_members(window, series_of(120), 10, running_days=30.0, scale=0.5, source="series.nc")
    assert members.sizes["member"] == 10 and members.sizes["time"] == 5
    water = np.isfinite(window.values)
    np.testing.assert_allclose(members.mean("member").values[water], window.values[water], atol=1e-9)
    anomaly = members - window
    assert anomaly.isel(lon=0).std().item() < 1e-6  # the pattern is 0 at the west edge
    east = anomaly.isel(lon=-1, depth=0, lat=20, time=0).values
    assert 0.15 < east.std() < 0.5  # 0.5 × a unit sine (std 0.71), sampled at 10 starts
    twice = core.series_members(window, series_of(120), 10, running_days=30.0, scale=1.0, source="series.nc")
    np.testing.assert_allclose((twice - window).values[:, water], 2 * anomaly.values[:, water], atol=1e-9)


def test_a_series_too_short_for_the_members_is_refused():
    with pytest.raises(InputError, match="series.nc: the series is too short for 40 members"):
        core.series_members(forecast(frames=5), series_of(30), 40, running_days=10.0, scale=1.0, source="series.nc")
    with pytest.raises(InputError, match="too short"):
        core.series_members(forecast(frames=5), series_of(20), 4, running_days=60.0, scale=1.0, source="series.nc")


def test_a_series_on_another_grid_is_refused():
    other = series_of(60).isel(lat=slice(0, 30))
    with pytest.raises(InputError, match="the series' lat grid"):
        core.series_members(forecast(frames=5), other, 4, 30.0, 1.0, "series.nc")


def test_lagged_members_are_the_issues_and_land_in_any_is_land_in_all():
    issues = [forecast() + k for k in range(3)]
    issues[1][:, :, 10, 10] = np.nan
    members = core.lagged_members(issues)
    assert members.sizes["member"] == 3
    np.testing.assert_allclose(members.isel(member=2).values[:, :, 20:, 20:], issues[2].values[:, :, 20:, 20:])
    assert np.isnan(members.values[:, :, :, 10, 10]).all()


def test_spread_by_depth_is_the_rms_of_the_members_standard_deviation():
    rng = np.random.default_rng(0)
    values = rng.normal(0, 1, (50, 2, DEPTH.size, 5, 5)) * np.array([0.1, 0.2, 0.4, 0.8])[None, None, :, None, None]
    members = xr.DataArray(values, dims=("member", *core.DIMS), coords={"depth": DEPTH})
    np.testing.assert_allclose(core.spread_by_depth(members).values, [0.1, 0.2, 0.4, 0.8], rtol=0.1)
