"""Shared fixtures: hand-made CF files and small synthetic oceans, built in code."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.ocean.synth import SynthConfig, simulate
from auvplan.steps import synth as synth_step

PROGRESS_LINE = re.compile(r"\d+:\d\d:\d\d elapsed(, ETA \d+:\d\d:\d\d)?( · .*)?$")


def message_lines(output: str) -> list[str]:
    """The non-blank lines of a command's output, less the progress lines that a log gets outside a terminal
    (``what: 3/21 frames (14 %), 0:00:01 elapsed, ETA …``: docs/training.md, "Monitoring"), which a command that
    fails after working for a while has printed before its one error line."""
    return [line for line in output.splitlines() if line.strip() and not PROGRESS_LINE.search(line)]

DATA = Path(__file__).parent / "data"
EXAMPLES = Path(__file__).parents[1] / "examples" / "scenarios"  # the scenario YAMLs that ship
TINY = SynthConfig(seed=3, resolution=0.5, layers=8, members=3)


def analytic_temperature(t_hours, depth, lat, lon):
    """A smooth field with distinct dependence on every axis: 20 + 0.1·lon − 0.2·lat − 0.01·z + 0.05·t."""
    return 20.0 + 0.1 * lon - 0.2 * lat - 0.01 * depth + 0.05 * t_hours


def cmems_like(path: Path, n_time: int = 3, step_h: float = 12.0) -> Path:
    """A CMEMS-style file: descending latitude, 0–360 longitude, packed int16 with _FillValue, non-square grid."""
    lon = np.array([245.0, 245.5, 246.0, 246.5, 247.0, 247.5, 248.0])  # 0..360 (= −115 … −112)
    lat = np.array([32.0, 31.5, 31.0, 30.5, 30.0])  # descending
    depth = np.array([0.5, 10.0, 50.0, 100.0])
    hours = np.arange(n_time) * step_h
    t, z, y, x = np.meshgrid(hours, depth, lat, np.where(lon > 180, lon - 360, lon), indexing="ij")
    temp = analytic_temperature(t, z, y, x)
    temp[:, -1, 0, 0] = np.nan  # a seabed cell
    temp[:, :, -1, -1] = np.nan  # a land column
    u = np.full(temp.shape, 0.2)
    u[np.isnan(temp)] = np.nan
    ds = xr.Dataset(
        {
            "thetao": (("time", "depth", "latitude", "longitude"), temp, {"standard_name": "sea_water_potential_temperature", "units": "degrees_C"}),
            "uo": (("time", "depth", "latitude", "longitude"), u, {"standard_name": "eastward_sea_water_velocity", "units": "m s-1"}),
            "vo": (("time", "depth", "latitude", "longitude"), -u, {"standard_name": "northward_sea_water_velocity", "units": "m s-1"}),
        },
        coords={
            "time": pd.Timestamp("2020-07-01") + pd.to_timedelta(hours, unit="h"),
            "depth": ("depth", depth, {"units": "m", "positive": "down", "standard_name": "depth"}),
            "latitude": ("latitude", lat, {"units": "degrees_north", "standard_name": "latitude"}),
            "longitude": ("longitude", lon, {"units": "degrees_east", "standard_name": "longitude"}),
        },
    )
    packed = {"dtype": "int16", "scale_factor": 0.001, "add_offset": 20.0, "_FillValue": np.int16(-32767)}
    encoding = {"thetao": packed, "uo": packed | {"add_offset": 0.0}, "vo": packed | {"add_offset": 0.0}}
    ds.to_netcdf(path, encoding=encoding)
    return path


def hycom_like(path: Path, n_time: int = 4, step_h: float = 3.0) -> Path:
    """A HYCOM THREDDS/NCSS subset as it comes: ``water_temp`` packed int16 (``scale_factor``/``add_offset``,
    ``_FillValue`` −30000 on a land column), ``time`` in "hours since 2000-01-01 00:00:00", 0–360 longitude, and
    ``tau(time)``, the forecast hour, in "hours since analysis" (not a CF time)."""
    lon, lat, depth = np.arange(244.0, 246.01, 0.5), np.arange(30.0, 32.01, 0.5), np.array([0.0, 10.0, 50.0, 100.0])
    hours = np.arange(n_time) * step_h
    t, z, y, x = np.meshgrid(hours, depth, lat, lon - 360.0, indexing="ij")
    temp = analytic_temperature(t, z, y, x)
    packed = np.round((temp - 20.0) / 0.001).astype(np.int16)
    packed[:, :, -1, -1] = -30000  # land
    ds = xr.Dataset(
        {
            "water_temp": (("time", "depth", "lat", "lon"), packed, {
                "long_name": "Water Temperature", "standard_name": "sea_water_temperature", "units": "degC",
                "_FillValue": np.int16(-30000), "missing_value": np.int16(-30000), "scale_factor": 0.001, "add_offset": 20.0,
                "NAVO_code": 15}),
            "tau": ("time", hours, {"long_name": "Tau", "units": "hours since analysis", "time_origin": "2020-07-01 00:00:00",
                                    "NAVO_code": 56}),
        },
        coords={
            "time": ("time", 179_688.0 + hours, {"long_name": "Valid Time", "units": "hours since 2000-01-01 00:00:00",
                                                "time_origin": "2000-01-01 00:00:00", "calendar": "gregorian", "axis": "T"}),
            "depth": ("depth", depth, {"long_name": "Depth", "standard_name": "depth", "units": "m", "positive": "down", "axis": "Z"}),
            "lat": ("lat", lat, {"long_name": "Latitude", "standard_name": "latitude", "units": "degrees_north", "axis": "Y"}),
            "lon": ("lon", lon, {"long_name": "Longitude", "standard_name": "longitude", "units": "degrees_east", "axis": "X"}),
        },
        attrs={"Conventions": "CF-1.0", "source": "HYCOM archive file", "title": "HYCOM GLBy0.08/expt_93.0"},
    )
    ds.to_netcdf(path, encoding={"water_temp": {"dtype": "int16"}})  # the packing attributes are written as they are
    return path


def paths_v1(paths: xr.Dataset) -> xr.Dataset:
    """A paths/2 dataset in the layout auvplan wrote before CF's names (paths/1): dims ``auv``, ``step``, the
    AUV names as the trajectory id, ``flag_values`` as a string, no bearing."""
    names = paths["auv"].values if "auv" in paths.variables else np.array([f"auv_{i}" for i in range(paths.sizes["trajectory"])], dtype=object)
    old = paths.drop_vars(["trajectory", "auv", "bearing"], errors="ignore").rename_dims(trajectory="auv", obs="step")
    old = old.assign(trajectory=("auv", names, {"cf_role": "trajectory_id", "long_name": "AUV"}))
    if "valid" in old:
        old["valid"].attrs.update(flag_values="0 1", flag_meanings="no_sample sample")
    return old.assign_attrs(auvplan_format="paths/1")


@pytest.fixture
def cmems_file(tmp_path) -> Path:
    return cmems_like(tmp_path / "cmems.nc")


@pytest.fixture(scope="session")
def tiny_ocean_dir(tmp_path_factory) -> Path:
    """synth output of a tiny configuration (0.5°, 8 layers, 3 members), written once per session."""
    out = tmp_path_factory.mktemp("tiny_ocean")
    synth_step.run(out, TINY)
    return out


@pytest.fixture(scope="session")
def scs_ocean():
    """The default synthetic ocean at full resolution with a small ensemble, in memory."""
    config = SynthConfig(seed=0, members=8)
    return config, simulate(config)


@pytest.fixture(scope="session")
def scs_files(scs_ocean, tmp_path_factory):
    """The default synthetic ocean (8 members) on disk: field.nc, truth.nc, ensemble.nc."""
    from auvplan.ocean.field import build_field
    from auvplan.ocean.frames import frame_times

    _, ocean = scs_ocean
    folder = tmp_path_factory.mktemp("scs")
    temp = ocean.forecast.temp
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), (ocean.currents.u, ocean.currents.v))
    field.attrs["auvplan_format"] = "field/1"
    paths = {"field": folder / "field.nc", "truth": folder / "truth.nc", "ensemble": folder / "ensemble.nc", "forecast": folder / "forecast.nc"}
    field.to_netcdf(paths["field"])
    ocean.truth.to_netcdf(paths["truth"])
    ocean.ensemble.to_netcdf(paths["ensemble"])
    ocean.forecast.to_netcdf(paths["forecast"])
    return paths


@pytest.fixture(scope="session")
def dask_client():
    """A dask.distributed LocalCluster of 2 single-threaded worker processes, shared by the session."""
    from auvplan.parallel import cluster

    with cluster(workers=2) as client:
        yield client
