"""Observations from the sea (auvplan/obs_readers.py): real OG1.0, IOOS glider DAC and Argo files and a CSV, read by
content, QC honoured, samples off the prior's window, region or water counted and skipped, unusable files refused."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import auvplan
from auvplan import obs_readers
from auvplan.errors import InputError
from tests.conftest import DATA

OG1 = DATA / "og1_dfo_eva035_subset.nc"
DAC = DATA / "ioos_dac_dfo_eva035_subset.nc"
DAC_EMPTY = DATA / "ioos_dac_ru07_no_temperature.nc"
ARGO = DATA / "argo_D4900785_048.nc"


def prior_over(lon, lat, start, frames=5, depth=(0.0, 50.0, 100.0, 200.0, 400.0), members=4, land_corner=True) -> xr.Dataset:
    """A small prior ensemble on a regular grid over ``lon``, ``lat`` (0.1° cells), 6-hourly frames from ``start``; the
    south-west 3 × 3 cells land when ``land_corner``."""
    lon, lat = np.arange(*lon, 0.1), np.arange(*lat, 0.1)
    rng = np.random.default_rng(0)
    temp = 10.0 + rng.normal(0, 0.3, (members, frames, len(depth), lat.size, lon.size))
    if land_corner:
        temp[..., :3, :3] = np.nan
    times = pd.Timestamp(start) + pd.to_timedelta(np.arange(frames) * 6, unit="h")
    return xr.Dataset({"temp": (("member", "time", "depth", "lat", "lon"), temp, {"units": "degC"})},
                      coords={"member": np.arange(members), "time": times, "depth": ("depth", list(depth), {"units": "m", "positive": "down"}),
                              "lat": ("lat", lat, {"units": "degrees_north"}), "lon": ("lon", lon, {"units": "degrees_east"})})


GLIDER_PRIOR = dict(lon=(-130.9, -130.25), lat=(48.75, 49.15), start="2019-07-22T00:00")  # the glider's box, a 24 h window of its 46 h


@pytest.mark.parametrize("path, kind", [(OG1, "og1"), (DAC, "ioos-dac"), (DAC_EMPTY, "ioos-dac"), (ARGO, "argo")])
def test_each_real_file_is_told_apart_by_its_content(path, kind):
    assert obs_readers.kind_of(xr.open_dataset(path)) == kind


def test_a_paths_file_is_not_taken_for_a_file_from_the_sea():
    assert obs_readers.kind_of(xr.Dataset(attrs={"auvplan_format": "paths/2", "featureType": "trajectory"})) is None


def test_the_og1_and_dac_files_of_one_mission_give_the_same_samples():
    og1, dac = (obs_readers.read_netcdf(xr.open_dataset(p), p) for p in (OG1, DAC))
    assert og1.value.size == dac.value.size == 1381 and og1.kind == "OG1.0 glider" and dac.kind == "IOOS glider DAC"
    np.testing.assert_allclose(og1.value, dac.value)
    np.testing.assert_allclose(og1.depth, dac.depth)
    assert np.isfinite(og1.value).all() and 4 < og1.value.min() and og1.value.max() < 34  # °C as the file holds them
    assert og1.good.all()


def test_the_argo_profile_uses_adjusted_values_and_depth_from_pressure():
    samples = obs_readers.read_netcdf(xr.open_dataset(ARGO), ARGO)
    assert samples.kind == "Argo profile" and samples.value.size == 75
    assert samples.value[0] == pytest.approx(22.884) and samples.value[-1] == pytest.approx(3.997)  # DATA_MODE D: TEMP_ADJUSTED
    assert samples.error is not None and np.allclose(samples.error, 0.002)
    assert samples.depth[-1] == pytest.approx(1632.6, abs=1.0)  # 1650 dbar at 27.9° N
    assert (samples.depth < np.concatenate([samples.depth[1:], [np.inf]])).all()


def test_unesco_depth_matches_its_check_value():
    # UNESCO Technical Paper 44's check value: 10000 dbar at 30° latitude is 9712.653 m
    assert obs_readers.depth_from_pressure(np.array(10000.0), np.array(30.0)) == pytest.approx(9712.653, abs=1e-3)


def test_og1_samples_outside_the_window_region_and_water_are_counted_and_skipped(caplog):
    prior = prior_over(**GLIDER_PRIOR)
    samples = obs_readers.read_netcdf(xr.open_dataset(OG1), OG1)
    obs = obs_readers.sea_observations(OG1, samples, prior)
    window = (samples.time >= prior.time.values[0] - np.timedelta64(3, "h")) & (samples.time <= prior.time.values[-1] + np.timedelta64(3, "h"))
    assert 0 < obs.value.size < window.sum() <= samples.value.size  # the 24 h window holds part, the deep samples drop out
    assert (obs.depth <= 400).all() and (obs.time >= prior.time.values[0] - np.timedelta64(3, "h")).all()
    line = next(r.getMessage() for r in caplog.records if "OG1.0 glider file" in r.getMessage())
    assert f"1381 samples, {obs.value.size} used" in line and "outside the window" in line and "below its deepest layer" in line


def test_qc_flags_are_honoured(tmp_path):
    ds = xr.open_dataset(OG1).load()
    flags = np.ones(ds.sizes["N_MEASUREMENTS"], np.int8)
    flags[::2] = 4  # bad data (Argo reference table 2, as OG1.0 uses)
    meanings = ("no_qc_performed good_data probably_good_data bad_data_that_are_potentially_correctable bad_data value_changed "
                "interpolated_value missing_value")
    ds["TEMP_QC"] = ("N_MEASUREMENTS", flags, {"flag_values": np.int8([0, 1, 2, 3, 4, 5, 8, 9]), "flag_meanings": meanings})
    samples = obs_readers.read_netcdf(ds, "flagged")
    assert samples.good.sum() == flags.size - flags[::2].size
    obs = obs_readers.sea_observations("flagged", samples, prior_over(**GLIDER_PRIOR))
    full = obs_readers.sea_observations(OG1, obs_readers.read_netcdf(xr.open_dataset(OG1), OG1), prior_over(**GLIDER_PRIOR))
    assert 0 < obs.value.size < full.value.size


def test_a_real_dac_file_without_any_temperature_is_refused_in_one_line():
    samples = obs_readers.read_netcdf(xr.open_dataset(DAC_EMPTY), DAC_EMPTY)
    prior = prior_over(lon=(-121.0, -120.5), lat=(34.6, 35.0), start="2013-08-24T15:00")
    with pytest.raises(InputError, match="188 samples, 0 used; skipped: 188 without a value or position: no usable sample"):
        obs_readers.sea_observations(DAC_EMPTY, samples, prior)


def test_argo_file_outside_the_window_is_refused_naming_the_window():
    samples = obs_readers.read_netcdf(xr.open_dataset(ARGO), ARGO)
    prior = prior_over(lon=(-76.3, -75.5), lat=(27.6, 28.3), start="2009-01-01", depth=(5.0, 100.0, 500.0, 1500.0))
    with pytest.raises(InputError, match="75 outside the window: no usable sample in the prior's window 2009-01-01"):
        obs_readers.sea_observations(ARGO, samples, prior)


def test_argo_profile_in_its_window_is_assimilated_through_the_api():
    samples_ds = xr.open_dataset(ARGO)
    prior = prior_over(lon=(-76.3, -75.5), lat=(27.6, 28.3), start="2008-01-11T00:00", depth=(5.0, 100.0, 500.0, 1500.0), land_corner=False)
    analysis = auvplan.assimilate(prior, samples_ds, method="letkf", seed=0)
    used = analysis.sizes["obs"]
    assert 0 < used < 75  # those below the deepest layer, 1500 m, are skipped
    assert np.isclose(analysis.obs_value.values[0], 22.884, atol=1e-3)
    first = analysis.temp_mean.isel(time=2, depth=0).values - analysis.temp_prior_mean.isel(time=2, depth=0).values
    assert np.nanmax(np.abs(first)) > 0.5  # a 22.9 °C sample pulls a 10 °C prior


def write_csv(path, rows, header="time,lon,lat,depth,temperature,error"):
    path.write_text(header + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def test_a_csv_is_read_with_its_errors_and_skips_its_bad_rows(tmp_path, caplog):
    prior = prior_over(**GLIDER_PRIOR)
    rows = [("2019-07-22T06:00:00Z", -130.6, 48.95, 10.0, 11.2, 0.05),
            ("2019-07-22T07:00:00Z", -130.5, 48.95, 60.0, 9.0, 0.1),
            ("2019-07-22T07:00:00Z", -130.85, 48.77, 5.0, 9.0, 0.1),  # in the land corner
            ("2019-07-25T00:00:00Z", -130.5, 48.95, 60.0, 9.0, 0.1),  # after the window
            ("2019-07-22T08:00:00Z", -120.0, 48.95, 60.0, 9.0, 0.1),  # east of the region
            ("2019-07-22T08:00:00Z", -130.5, 48.95, 60.0, 9.0, -1)]  # a negative error: not a sample to trust
    path = write_csv(tmp_path / "ctd.csv", rows)
    assert obs_readers.is_csv(path)
    obs = obs_readers.sea_observations(path, obs_readers.read_csv(path), prior)
    assert obs.value.tolist() == [11.2, 9.0]
    line = next(r.getMessage() for r in caplog.records if "CSV file" in r.getMessage())
    assert "6 samples, 2 used" in line and "1 outside the window" in line and "1 in land" in line and "1 outside the region" in line
    assert "1 flagged bad by QC" in line


@pytest.mark.parametrize("header, rows, message", [
    ("time,lon,lat,depth,temperature", [("yesterday", -130.6, 48.95, 10.0, 11.2)], "column 'time'"),
    ("time,lon,lat,depth,temperature", [("2019-07-22T06:00Z", -130.6, "north", 10.0, 11.2)], "column 'lat' holds a value that is not a number"),
    ("time,lon,lat,depth,temperature", [("2019-07-22T06:00Z", -130.6, 48.95, 10.0, 2000.0)], "outside"),
])
def test_a_bad_csv_is_refused_in_one_line(tmp_path, header, rows, message):
    path = write_csv(tmp_path / "bad.csv", rows, header)
    with pytest.raises(InputError, match=message):
        obs_readers.sea_observations(path, obs_readers.read_csv(path), prior_over(**GLIDER_PRIOR))


def test_unknown_temperature_units_are_refused(tmp_path):
    ds = xr.open_dataset(OG1).load()
    ds["TEMP"].attrs["units"] = "degF"
    with pytest.raises(InputError, match="'TEMP' has units 'degF'"):
        obs_readers.read_netcdf(ds, "fahrenheit")


def test_assimilate_takes_a_glider_file_from_the_command_line_and_writes_nothing_when_none_is_usable(tmp_path):
    prior = prior_over(**GLIDER_PRIOR)
    prior.to_netcdf(tmp_path / "prior.nc")
    out = tmp_path / "analysis.nc"
    base = [sys.executable, "-m", "auvplan", "assimilate", "--prior", str(tmp_path / "prior.nc"), "--method", "letkf", "-o", str(out)]
    done = subprocess.run([*base, "--obs", str(OG1)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    analysis = xr.open_dataset(out)
    assert 0 < analysis.sizes["obs"] < 1381 and "OG1.0 glider file: 1381 samples" in " ".join(done.stderr.split())
    refused = subprocess.run([*base[:-1], str(tmp_path / "none.nc"), "--obs", str(DAC_EMPTY)], capture_output=True, text=True, timeout=300)
    lines = [line for line in refused.stderr.splitlines() if line.strip()]
    assert refused.returncode == 2 and len(lines) == 1 and "no usable sample" in lines[0], refused.stderr
    assert not (tmp_path / "none.nc").exists()
