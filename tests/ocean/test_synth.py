"""Realism of the synthetic ocean: the ranges an oceanographer would check."""

import numpy as np
import pytest
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.errors import ConfigError
from auvplan.ocean import synth
from auvplan.ocean.synth import SynthConfig, simulate
from auvplan.schema import validated
from tests.conftest import TINY


def layer_rmse(a, b):
    """Layer-mean RMSE over time: RMSE per (time, layer) over the water, averaged over layers."""
    err = np.sqrt(((a - b) ** 2).mean(("lat", "lon"), skipna=True))
    return err.mean("depth")


def test_same_seed_same_ocean_other_seed_other_ocean():
    first, again = simulate(TINY), simulate(TINY)
    for name in ("forecast", "truth", "ensemble", "currents"):
        assert getattr(first, name).identical(getattr(again, name))
        np.testing.assert_array_equal(getattr(first, name).to_array().values, getattr(again, name).to_array().values)
    other = simulate(SynthConfig(**{**TINY.__dict__, "seed": TINY.seed + 1}))
    assert not np.allclose(other.truth.temp.values, first.truth.temp.values, equal_nan=True)


def test_summer_stratification(scs_ocean):
    _, ocean = scs_ocean
    profile = ocean.truth.temp.mean(("time", "lat", "lon"))
    assert 28.0 < float(profile.isel(depth=0)) < 30.5
    gradient = -profile.differentiate("depth")
    thermocline = float(gradient.idxmax("depth"))
    assert 50.0 <= thermocline <= 150.0
    deep = profile.sel(depth=slice(2000, 3500))
    assert deep.size and float(deep.min()) > 2.0 and float(deep.max()) < 3.0


def test_eddies_displace_the_thermocline_by_tens_of_metres(scs_ocean):
    _, ocean = scs_ocean
    temp = ocean.truth.temp.isel(time=0)
    columns = temp.values.reshape(temp.sizes["depth"], -1)
    deep_water = np.isfinite(columns[:26]).all(axis=0)  # columns deeper than 160 m
    # depth of the 22 °C isotherm in each column (temperature falls with depth)
    depth_22 = np.array([np.interp(-22.0, -col[:26], temp.depth.values[:26]) for col in columns[:, deep_water].T])
    assert 60.0 < np.median(depth_22) < 140.0
    assert 20.0 < np.percentile(depth_22, 95) - np.percentile(depth_22, 5) < 150.0


def test_eddy_sizes_and_drift():
    config = SynthConfig()
    eddies = synth.draw_truth_eddies(config, np.random.default_rng(0))
    assert eddies.lon.shape[1] == config.n_eddies
    assert np.all((eddies.radius_km >= 50) & (eddies.radius_km <= 150))
    lon0, _ = eddies.centres(0.0)
    lon1, _ = eddies.centres(86400.0)
    km_per_day = (lon0 - lon1) * synth.KM_PER_DEG * np.cos(np.deg2rad(eddies.lat))
    assert np.all((km_per_day > 1.5) & (km_per_day < 6.5))  # westward, a few km/day


def test_currents_are_geostrophic_with_the_eddies(scs_ocean):
    _, ocean = scs_ocean
    surface = ocean.truth.isel(time=0, depth=0)
    speed = np.hypot(surface.u, surface.v)
    assert 0.1 < float(speed.max()) < 1.2
    deep = np.hypot(ocean.truth.u, ocean.truth.v).isel(time=0).sel(depth=1000, method="nearest")
    assert float(deep.max()) < 0.5 * float(speed.max())
    # anticyclones (negative relative vorticity in the north) hold warm, deepened thermoclines
    vorticity = surface.v.differentiate("lon") - surface.u.differentiate("lat")
    anomaly = ocean.truth.temp.isel(time=0).sel(depth=100.0)
    anomaly = anomaly - anomaly.mean()
    valid = np.isfinite(vorticity.values) & np.isfinite(anomaly.values)
    correlation = np.corrcoef(vorticity.values[valid], anomaly.values[valid])[0, 1]
    assert correlation < -0.5


def test_diurnal_signal_peaks_in_the_afternoon(scs_ocean):
    _, ocean = scs_ocean
    surface = ocean.truth.temp.isel(depth=0).mean(("lat", "lon"))
    deeper = ocean.truth.temp.sel(depth=60.0).mean(("lat", "lon"))
    signal = (surface - deeper).values
    signal = signal - signal.mean()
    assert 0.1 < np.ptp(signal) < 1.5
    local_hour = (surface.time.dt.hour.values + 114.5 / 15.0) % 24
    warmest = local_hour[np.argsort(signal)[-4:]]
    assert np.all((warmest >= 11) & (warmest <= 19))


def test_real_bathymetry_shelf_slope_basin_island():
    config = SynthConfig()
    lon, lat = synth.grid_axes(config.lon_range, config.lat_range, config.resolution)
    seabed = synth.seabed_depth(lon, lat)
    assert lon.size == 31 and lat.size == 31
    assert float(np.median(seabed[lat > 19.6][:, lon < 113.0])) < 200.0  # the northern shelf
    assert float(seabed.max()) > 4000.0  # the deep basin
    assert (seabed == 0).sum() >= 1  # the island cell
    assert seabed[np.abs(lat - 16.5).argmin(), np.abs(lon - 114.5).argmin()] == 0.0


def test_forecast_errs_like_a_real_forecast(scs_ocean):
    _, ocean = scs_ocean
    forecast = ocean.forecast.temp.interp(time=ocean.truth.time)
    rmse = layer_rmse(forecast, ocean.truth.temp)
    assert 0.4 < float(rmse.mean()) < 1.2
    assert synth.forecast_rmse(ocean) == pytest.approx(float(rmse.mean()))


def test_truth_is_statistically_one_more_member(scs_ocean):
    config, ocean = scs_ocean
    mean = ocean.ensemble.temp.mean("member")
    skill = float(layer_rmse(mean, ocean.truth.temp).mean())
    spread = float(np.sqrt((ocean.ensemble.temp.var("member", ddof=1)).mean(("lat", "lon"))).mean())
    # for a reliable ensemble, RMSE of the mean ≈ spread·sqrt(1 + 1/N)
    ratio = skill / (spread * np.sqrt(1 + 1 / config.members))
    assert 0.6 < ratio < 1.6


def test_layers_keep_the_paper_start_points_in_water():
    config = SynthConfig()
    lon, lat = synth.grid_axes(config.lon_range, config.lat_range, config.resolution)
    grid = synth.make_grid(lon, lat, synth.layer_depths(32))
    for lon0, lat0, layer in [(112.4, 19.5, 25), (112.4, 15.9, 5), (117.0, 16.0, 28), (117.0, 19.5, 30)]:
        assert grid.mask[layer - 1, np.abs(lat - lat0).argmin(), np.abs(lon - lon0).argmin()]


def test_the_default_32_layers_are_those_of_before_and_fewer_step_down_gradually():
    before = np.concatenate([np.linspace(0.0, 120.0, 25), np.geomspace(160.0, 4000.0, 7)])  # the formula of every earlier release
    assert synth.layer_depths(32).tobytes() == before.tobytes()  # bit for bit: default synth files are unchanged
    np.testing.assert_allclose(synth.layer_depths(8), [0, 40, 80, 120, 160, 467.8, 1368.0, 4000], rtol=1e-3)
    for layers in range(1, 65):
        depths = synth.layer_depths(layers)
        assert depths.size == layers and depths[0] == 0 and (np.diff(depths) > 0).all()
        if depths[-1] == 4000:  # a column that reaches the basin floor: no step over 5× the depth above it (before: 160 → 4000 m)
            assert (depths[2:] / depths[1:-1]).max() < 5.1, (layers, depths)


def test_invalid_configuration():
    with pytest.raises(ConfigError, match="synth config: layers: must be between 2 and 200"):
        validated(SynthConfig(layers=1), "synth config")
    with pytest.raises(ConfigError, match="resolution"):
        validated(SynthConfig(resolution=0.0), "synth config")
    for hours in (-5.0, float("nan"), 0.0):
        with pytest.raises(ConfigError, match="hours"):
            validated(SynthConfig(hours=hours), "synth config")


def test_the_command_line_names_the_flag(tmp_path):
    result = CliRunner().invoke(app, ["synth", str(tmp_path / "o"), "--hours", "-5"])
    assert result.exit_code == 2
    assert "command line: --hours: must be between" in result.output
    assert not (tmp_path / "o").exists()


# the identical world's sums at the commit before the fraternal nature existed (5dd1aa3): its files keep their values
IDENTICAL_PIN = {
    ("truth", "temp"): (412979.4301693796, 10563418.383225149),
    ("truth", "u"): (-1519.8268291163, 786.8882533015682),
    ("forecast", "temp"): (249049.38110105402, 6400132.180421376),
    ("ensemble", "temp"): (1647187.2480126661, 42070090.0570487),
    ("ensemble", "v"): (5602.763332718376, 2676.005852079755),
    ("currents", "u"): (-20096.126808672365, 8970.201190041887),
}


def test_the_identical_world_is_unchanged_by_the_fraternal_one():
    ocean = simulate(SynthConfig(seed=3, resolution=0.5, layers=32, members=4, hours=24.0))
    for (part, name), (total, squares) in IDENTICAL_PIN.items():
        values = getattr(ocean, part)[name].values
        np.testing.assert_allclose([np.nansum(values), np.nansum(values**2)], [total, squares], rtol=1e-9)


def test_the_fraternal_truth_is_outside_the_members_span_and_shares_their_forecast():
    from auvplan.da.calibration import knowability

    config = SynthConfig(seed=3, resolution=0.5, layers=8, members=8, nature="fraternal")
    fraternal = simulate(config)
    identical = simulate(SynthConfig(**{**config.__dict__, "nature": "identical"}))
    for part in ("forecast", "ensemble", "currents"):  # the forecast system's files are the same in both worlds
        assert getattr(fraternal, part).identical(getattr(identical, part))
    xr_identical = synth.identical_truth(config)
    np.testing.assert_array_equal(xr_identical.temp.values, identical.truth.temp.values)
    members = fraternal.ensemble.temp.values
    twin, nature = knowability(members, identical.truth.temp.values), knowability(members, fraternal.truth.temp.values)
    assert nature.span_share < 0.5 and nature.span_share < 0.75 * twin.span_share
    assert nature.rmse_over_spread > twin.rmse_over_spread
    land = np.isnan(identical.truth.temp.values)
    np.testing.assert_array_equal(np.isnan(fraternal.truth.temp.values), land)  # the same coast and seabed
    assert np.nanmax(np.abs(fraternal.truth.temp.values - identical.truth.temp.values)) > 0.1


def test_the_nature_runs_grid_is_averaged_back_block_by_block():
    values = np.arange(36.0).reshape(6, 6)
    values[0, 0] = np.nan
    np.testing.assert_allclose(synth.block_mean(values, 3), [[np.nanmean(values[:3, :3]), values[:3, 3:].mean()],
                                                             [values[3:, :3].mean(), values[3:, 3:].mean()]])
    grid = synth.make_grid(*synth.grid_axes((112.0, 113.0), (15.0, 16.0), 0.5), np.array([0.0, 50.0]))
    fine = synth.refined(grid, 3)
    assert fine.mask.shape == (2, 9, 9) and np.allclose(synth.block_mean(np.tile(fine.lon, (9, 1)), 3)[0], grid.lon)


def test_a_wrong_nature_is_one_line(tmp_path):
    result = CliRunner().invoke(app, ["synth", str(tmp_path / "o"), "--nature", "cousin"])
    assert result.exit_code == 2 and "cousin" in result.output
    assert not (tmp_path / "o").exists()
    with pytest.raises(ConfigError, match="fraternal.refinement"):
        validated(SynthConfig(nature="fraternal", fraternal=synth.NatureConfig(refinement=0)), "synth")


def test_held_out_twins_leave_the_ensemble_as_it_is():
    config = SynthConfig(seed=3, resolution=0.5, layers=8, members=4, hours=24.0)
    with_twins = simulate(SynthConfig(**{**config.__dict__, "twins": 2}))
    assert with_twins.ensemble.identical(simulate(config).ensemble)
    assert with_twins.twins.sizes["member"] == 2
    assert not np.allclose(with_twins.twins.temp.values[0], with_twins.ensemble.temp.values[0], equal_nan=True)
