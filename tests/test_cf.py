"""The files the pipeline writes follow CF-1.8: IOOS compliance-checker finds no error in field.nc,
paths.nc and analysis.nc (nor in synth's files), and trajan opens paths.nc as trajectories."""

import dataclasses
import functools
import warnings

import netCDF4
import numpy as np
import pandas as pd
import pytest
import xarray as xr
import yaml

from auvplan.contracts import SYNTH_FILES
from auvplan.da.methods import make_filter
from auvplan.da.window import Settings
from auvplan.steps import assimilate, plan, prep

checker = pytest.importorskip("compliance_checker.suite", reason="compliance-checker is in the test extra")

CHECK = "cf:1.8"
ERROR = 3  # compliance-checker's high priority: what its report lists under "Errors" (2: "Warnings", 1: suggestions)


@pytest.fixture(scope="module")
def outputs(tiny_ocean_dir, tmp_path_factory):
    """field.nc, paths.nc and analysis.nc of the tiny synthetic ocean (3 AUVs on random paths, LETKF)."""
    folder = tmp_path_factory.mktemp("cf")
    scenario = folder / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"name": "tiny", "currents": True,
                                        "fleet": {"heading_deg": 180.0, "starts": [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]}}))
    files = {name: folder / f"{name}.nc" for name in ("field", "paths", "analysis")} | {"scenario": scenario}
    prep.run(tiny_ocean_dir / "forecast.nc", files["field"], currents=tiny_ocean_dir / "currents.nc")
    plan.run(files["field"], scenario, files["paths"], planner="random", truth=tiny_ocean_dir / "truth.nc")
    assimilate.run(tiny_ocean_dir / "ensemble.nc", files["paths"], files["analysis"], truth_path=tiny_ocean_dir / "truth.nc",
                   settings=Settings(make_filter("letkf")))
    return files


@functools.cache
def _suite():
    with warnings.catch_warnings():  # its deprecated IOOS SOS checkers warn when loaded
        warnings.simplefilter("ignore", DeprecationWarning)
        suite = checker.CheckSuite()
        suite.load_all_available_checkers()
    return suite


def cf_findings(path, weight: int) -> list[str]:
    """The messages of the CF-1.8 checks of ``weight`` that ``path`` fails; a check that crashes fails the test
    (it would hide what it checks)."""
    suite = _suite()
    dataset = suite.load_dataset(str(path))
    try:
        results, crashed = suite.run_all(dataset, [CHECK], skip_checks=[])[CHECK]
    finally:
        dataset.close()
    assert not crashed, f"{path.name}: checks raised {crashed}"
    return [f"{result.name}: {message}" for result in results if result.weight == weight and result.value[0] < result.value[1]
            for message in result.msgs]


@pytest.mark.parametrize("name, command", [("field", "prep"), ("paths", "plan"), ("analysis", "assimilate")])
def test_pipeline_outputs_have_no_cf_errors(outputs, name, command):
    assert cf_findings(outputs[name], ERROR) == []
    attrs = xr.open_dataset(outputs[name]).attrs
    assert attrs["Conventions"] == "CF-1.8" and attrs["history"].endswith(f"auvplan {command} (called from Python)")


@pytest.mark.parametrize("name", SYNTH_FILES)
def test_synthetic_ocean_files_have_no_cf_errors(tiny_ocean_dir, name):
    assert cf_findings(tiny_ocean_dir / name, ERROR) == []


def test_the_fraternal_truth_and_the_held_out_twins_have_no_cf_errors(tmp_path):
    from auvplan.ocean.synth import SynthConfig
    from auvplan.steps import synth

    synth.run(tmp_path, SynthConfig(seed=3, resolution=0.5, layers=8, members=3, hours=24.0, nature="fraternal", twins=2))
    for name in ("truth.nc", "twins.nc"):
        assert cf_findings(tmp_path / name, ERROR) == []


def test_the_checker_finds_what_the_old_layout_got_wrong(outputs, tmp_path):
    """The checks above can fail: a string flag_values (as paths.nc had) and an int64 time are errors."""
    broken = xr.open_dataset(outputs["paths"]).load()
    broken["valid"].attrs["flag_values"] = "0 1"
    broken.to_netcdf(tmp_path / "broken.nc", encoding={"time": {"dtype": "int64", "units": "hours since 2000-01-01"}})
    findings = cf_findings(tmp_path / "broken.nc", ERROR)
    assert any("flag_values" in f and "valid" in f for f in findings) and any("time" in f and "int64" in f for f in findings)


def test_trajan_reads_paths_as_trajectories(outputs):
    pytest.importorskip("trajan", reason="trajan is in the test extra")  # registers the ds.traj accessor
    paths = xr.open_dataset(outputs["paths"])
    traj = paths.traj
    assert (traj.trajectory_dim, traj.obs_dim, traj.time_varname) == ("trajectory", "obs", "time")
    assert traj.is_ragged() and dict(paths.sizes) == {"trajectory": 3, "obs": 21}  # trajan's name for a 2-D time
    np.testing.assert_array_equal(traj.tx, paths.lon)
    np.testing.assert_array_equal(traj.ty, paths.lat)
    assert traj.timestep(average=np.nanmedian) == pd.Timedelta(hours=paths.attrs["step_hours"])


@pytest.fixture(scope="module")
def api_outputs(tiny_ocean_dir, outputs, tmp_path_factory):
    """What a notebook writes: the Python API's results on the inputs of :func:`outputs`, saved with a plain ``to_netcdf``."""
    import auvplan
    from tests.conftest import TINY

    folder = tmp_path_factory.mktemp("cf_api")
    opened = {name: xr.open_dataset(tiny_ocean_dir / f"{name}.nc") for name in ("forecast", "currents", "truth", "ensemble")}
    results = {name: ds for name, ds in auvplan.synth(**dataclasses.asdict(TINY)).items()}
    results["field"] = auvplan.prepare(opened["forecast"], opened["currents"])
    results["paths"] = auvplan.plan(results["field"], outputs["scenario"], planner="random", truth=opened["truth"])
    results["analysis"] = auvplan.assimilate(opened["ensemble"], results["paths"], truth=opened["truth"], method="letkf")
    for name, ds in results.items():
        ds.to_netcdf(folder / f"{name}.nc")
    return {name: folder / f"{name}.nc" for name in results}


def storage(path) -> dict:
    """How each variable of a NetCDF file is stored: type, dims, attributes (``_FillValue`` included), filters, chunks;
    and the file's attributes that do not differ from run to run."""
    with netCDF4.Dataset(path) as nc:
        variables = {name: (var.dtype, var.dimensions, {key: var.getncattr(key) for key in var.ncattrs()}, var.filters(), var.chunking())
                     for name, var in nc.variables.items()}
        kept = {key for key in nc.ncattrs() if not key.startswith("input_") and key not in ("history", "auvplan_options", "metrics_json")}
        return {"variables": variables, "attributes": {key: nc.getncattr(key) for key in kept}}


def assert_stored_alike(path, expected_path, api_only: tuple[str, ...] = ()) -> None:
    """``path`` stores what ``expected_path`` stores in the same way (:func:`storage`), and the variables whose names start
    with one of ``api_only`` besides."""
    written, expected = storage(path), storage(expected_path)
    assert {name for name in written["variables"] if not name.startswith(api_only) or not api_only} == expected["variables"].keys()
    for variable, (dtype, dims, attrs, filters, chunking) in expected["variables"].items():
        got = written["variables"][variable]
        assert (got[0], got[1], got[3], got[4]) == (dtype, dims, filters, chunking), variable
        assert got[2].keys() == attrs.keys(), variable
        for key, value in attrs.items():
            np.testing.assert_array_equal(got[2][key], value, err_msg=f"{variable}.{key}")
    assert written["attributes"].keys() == expected["attributes"].keys()


@pytest.mark.parametrize("name", ["field", "paths", "analysis", *(file.removesuffix(".nc") for file in SYNTH_FILES)])
def test_an_api_result_saved_with_to_netcdf_is_stored_as_the_cli_stores_it(outputs, api_outputs, tiny_ocean_dir, name):
    """float32 where the command stores float32, CF-1.8's types (float64 times, no _FillValue on coordinates), the same
    chunks and compression: compliance-checker finds no error in what a notebook writes."""
    api_only = ("metric_", "fleet_") if name == "paths" else ()  # auvplan.plan's metrics as variables (paths.nc leaves them out)
    assert_stored_alike(api_outputs[name], outputs.get(name, tiny_ocean_dir / f"{name}.nc"), api_only)
    assert cf_findings(api_outputs[name], ERROR) == []


def test_save_writes_the_cli_file_atomically_and_refuses_to_replace_one(outputs, tiny_ocean_dir, tmp_path):
    import auvplan
    from auvplan.errors import OutputError

    field = auvplan.prepare(xr.open_dataset(tiny_ocean_dir / "forecast.nc"), xr.open_dataset(tiny_ocean_dir / "currents.nc"))
    target = auvplan.save(field, tmp_path / "field.nc")
    assert_stored_alike(target, outputs["field"])
    np.testing.assert_array_equal(xr.open_dataset(target).temp.values, xr.open_dataset(outputs["field"]).temp.values)
    with pytest.raises(OutputError, match=r"already exists; pass overwrite=True"):  # the API's spelling
        auvplan.save(field, target)
    assert auvplan.save(field, target, overwrite=True) == target and sorted(p.name for p in tmp_path.iterdir()) == ["field.nc"]


POTENTIAL = "sea_water_potential_temperature"  # the synthetic ocean's kind of temperature
GRID = {"time": "time", "latitude": "lat", "longitude": "lon", "depth": "depth", "T": "time", "X": "lon", "Y": "lat", "Z": "depth"}
CF_NAMES = {  # file → what cf_xarray must find in it, by CF name, without ambiguity
    "field": GRID | {POTENTIAL: "temp", "eastward_sea_water_velocity": "u", "northward_sea_water_velocity": "v"},
    "paths": {"time": "time", "latitude": "lat", "longitude": "lon", "depth": "depth", POTENTIAL: "temp_obs", "platform_name": "auv",
              "platform_orientation": "bearing", "trajectory_id": "trajectory"},
    "analysis": GRID | {POTENTIAL: "temp_mean"},
    "truth": GRID | {POTENTIAL: "temp", "eastward_sea_water_velocity": "u", "northward_sea_water_velocity": "v"},
    "ensemble": GRID | {POTENTIAL: "temp", "eastward_sea_water_velocity": "u", "northward_sea_water_velocity": "v", "realization": "member"},
    "currents": GRID | {"latitude": "latitude", "longitude": "longitude", "X": "longitude", "Y": "latitude",
                        "eastward_sea_water_velocity": "u", "northward_sea_water_velocity": "v"},
    "forecast": GRID,  # (its t imitates POM's output, which has no standard_name: prep finds it by name)
}


@pytest.mark.parametrize("source", ["cli", "api"])
@pytest.mark.parametrize("name", list(CF_NAMES))
def test_cf_xarray_finds_the_variables_and_coordinates_of_every_output_by_cf_name(outputs, api_outputs, tiny_ocean_dir, name, source):
    pytest.importorskip("cf_xarray", reason="cf_xarray is in the test extra")
    path = api_outputs[name] if source == "api" else outputs.get(name, tiny_ocean_dir / f"{name}.nc")
    with xr.open_dataset(path) as ds:
        found = {key: ds.cf[key].name for key in CF_NAMES[name]}  # (an ambiguous key raises KeyError)
    assert found == CF_NAMES[name]
