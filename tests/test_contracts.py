"""auvplan.contracts: every problem of a field.nc or paths file is listed, exactly, and validate_* name the file.

tests/ocean/test_field.py checks a built field passes and that a dropped variable plus a bad format
tag are both reported; tests/steps/test_plan.py checks a written paths.nc passes and a wrong
featureType. Here: each other check alone, with its exact message, on datasets built in code.
"""

import json

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from auvplan.contracts import (
    ANALYSIS_FORMAT,
    FIELD_CURRENTS,
    FIELD_VARIABLES,
    ScoredPaths,
    compare_json,
    field_problems,
    has_info,
    paths_problems,
    paths_upgraded,
    scored_paths,
    validate_field,
    validate_paths,
)
from auvplan.errors import InputError
from tests.conftest import paths_v1
from tests.env.conftest import N_TIME, make_field


@pytest.fixture(scope="module")
def field() -> xr.Dataset:
    return make_field(u=0.1, v=-0.1)


def test_a_field_with_or_without_currents_is_valid(field):
    assert field_problems(field) == []
    assert field_problems(field.drop_vars(["u", "v"])) == []


def test_an_empty_dataset_lists_the_format_and_every_variable():
    problems = field_problems(xr.Dataset())
    assert problems == ["attribute auvplan_format is None, expected 'field/1'"] + [f"variable '{name}' is missing" for name in FIELD_VARIABLES]


@pytest.mark.parametrize("present, missing", [("u", "v"), ("v", "u")])
def test_one_current_component_asks_for_the_other(field, present, missing):
    assert field_problems(field.drop_vars(missing)) == [f"variable '{missing}' is missing"]


TRANSPOSED = [("temp", ("time", "lat", "depth", "lon")), ("mask", ("depth", "lon", "lat")), ("u", ("time", "depth", "lon", "lat"))]


@pytest.mark.parametrize("name, dims", TRANSPOSED)
def test_wrong_dims_are_named_with_the_expected_ones(field, name, dims):
    broken = field.assign({name: field[name].transpose(*dims)})
    expected = FIELD_VARIABLES.get(name) or FIELD_CURRENTS[name]
    assert field_problems(broken) == [f"variable '{name}' has dims {dims}, expected {expected}"]


@pytest.mark.parametrize("coord", ["lon", "lat", "depth"])
def test_a_descending_coordinate_is_refused(field, coord):
    assert field_problems(field.isel({coord: slice(None, None, -1)})) == [f"coordinate '{coord}' is not ascending"]


def test_a_repeated_coordinate_value_is_not_ascending(field):
    lon = field.lon.values.copy()
    lon[1] = lon[0]
    assert field_problems(field.assign_coords(lon=lon)) == ["coordinate 'lon' is not ascending"]


def test_gradient_frames_must_be_one_fewer_than_frames(field):
    assert field_problems(field.isel(gtime=slice(1, None))) == [f"gtime has {N_TIME - 2} frames, expected time - 1 = {N_TIME - 1}"]


def test_validate_field_names_the_file_and_joins_every_problem(field):
    broken = field.drop_vars("mask").isel(lat=slice(None, None, -1)).assign_attrs(auvplan_format="field/0")
    problems = field_problems(broken)
    assert len(problems) == 3
    with pytest.raises(InputError) as raised:
        validate_field(broken, "runs/field.nc")
    assert str(raised.value) == f"runs/field.nc: not a valid field.nc ({'; '.join(problems)})"


def test_the_info_tables_come_in_pairs_with_their_attributes():
    from tests.env.conftest import info_field

    full = info_field()
    assert field_problems(full) == [] and has_info(full) and not has_info(make_field())
    assert field_problems(full.drop_vars("info_anomaly")) == ["variable 'info_anomaly' is missing"]
    bare = full.copy()
    bare["info_gain"].attrs = {}
    assert "variable 'info_gain' lacks attribute 'localization_km'" in field_problems(bare)
    old = full.copy()
    old["info_gain"].attrs = {k: v for k, v in full["info_gain"].attrs.items() if k != "taper"}
    assert field_problems(old) == ["variable 'info_gain' was made by an older auvplan (a box, before the tapered r_info): "
                                   "prep the field again with --ensemble"]
    with pytest.raises(InputError, match=r"^old/field.nc: not a valid field.nc \(variable 'info_gain' was made by an older"):
        validate_field(old, "old/field.nc")


def make_paths(n_auv: int = 2, n_step: int = 3) -> xr.Dataset:
    """A minimal valid paths dataset: CF DSG trajectories of ``n_auv`` AUVs sampled ``n_step`` times."""
    dims = ("trajectory", "obs")
    times = pd.Timestamp("2021-07-01") + pd.to_timedelta(np.arange(n_step) * 6, unit="h")
    grid = np.ones((n_auv, n_step))
    data = {
        "trajectory": (("trajectory",), np.arange(n_auv), {"cf_role": "trajectory_id"}),
        "time": (dims, np.broadcast_to(times.values, (n_auv, n_step))),
        "lon": (dims, 112.0 + 0.1 * grid, {"units": "degrees_east"}),
        "lat": (dims, 17.0 + 0.2 * grid, {"units": "degrees_north"}),
        "depth": (dims, 40.0 * grid, {"units": "m", "positive": "down"}),
        "valid": (dims, grid.astype(bool)),
        "temp_obs": (dims, 25.0 * grid, {"units": "degC"}),
    }
    return xr.Dataset(data, attrs={"featureType": "trajectory"})


def _attrs(ds, name, **attrs):
    ds[name].attrs.update(attrs)
    return ds


def _transposed(ds, name):
    return ds.assign({name: ds[name].transpose("obs", "trajectory")})


BROKEN_PATHS = {
    "no trajectory id": (lambda ds: ds.drop_vars("trajectory"), ["expected one variable with cf_role='trajectory_id', found 0"]),
    "two trajectory ids": (lambda ds: ds.assign(name=ds.trajectory.copy()), ["expected one variable with cf_role='trajectory_id', found 2"]),
    "trajectory along obs": (lambda ds: ds.drop_vars("trajectory").assign(name=("obs", ["a", "b", "c"], {"cf_role": "trajectory_id"})),
                             ["'name' has dims ('obs',), expected ('trajectory',)"]),
    "no lat": (lambda ds: ds.drop_vars("lat"), ["coordinate 'lat' is missing"]),
    "lon in degrees": (lambda ds: _attrs(ds, "lon", units="degrees"), ["'lon' has units 'degrees', expected 'degrees_east'"]),
    "lat transposed": (lambda ds: _transposed(ds, "lat"), ["'lat' has dims ('obs', 'trajectory'), expected ('trajectory', 'obs')"]),
    "depth up": (lambda ds: _attrs(ds, "depth", positive="up"), ["'depth' must have positive='down'"]),
    "depth in km, no positive": (lambda ds: ds.assign(depth=(("trajectory", "obs"), ds.depth.values / 1000, {"units": "km"})),
                                 ["'depth' has units 'km', expected 'm'", "'depth' must have positive='down'"]),
    "no time": (lambda ds: ds.drop_vars("time"), ["'time' is missing or not a CF time"]),
    "time in hours": (lambda ds: ds.assign(time=(("trajectory", "obs"), np.zeros((2, 3)))), ["'time' is missing or not a CF time"]),
    "time transposed": (lambda ds: _transposed(ds, "time"), ["'time' has dims ('obs', 'trajectory'), expected ('trajectory', 'obs')"]),
    "valid transposed": (lambda ds: _transposed(ds, "valid"), ["'valid' has dims ('obs', 'trajectory'), expected ('trajectory', 'obs')"]),
    "temp_obs in kelvin": (lambda ds: _attrs(ds, "temp_obs", units="K"), ["'temp_obs' must be in degC"]),
}


def test_a_minimal_paths_file_is_valid_and_optional_variables_may_be_absent():
    assert paths_problems(make_paths()) == []
    assert paths_problems(make_paths().drop_vars(["valid", "temp_obs"])) == []


@pytest.mark.parametrize("case", list(BROKEN_PATHS))
def test_each_paths_problem_is_listed_alone(case):
    damage, expected = BROKEN_PATHS[case]
    assert paths_problems(damage(make_paths())) == expected


def test_an_empty_dataset_is_every_paths_problem_at_once():
    assert paths_problems(xr.Dataset()) == [
        "attribute featureType is None, expected 'trajectory'", "expected one variable with cf_role='trajectory_id', found 0",
        "coordinate 'lon' is missing", "coordinate 'lat' is missing", "coordinate 'depth' is missing", "'time' is missing or not a CF time",
    ]


def test_validate_paths_names_the_file_and_joins_every_problem():
    broken = _attrs(make_paths().drop_vars("time"), "temp_obs", units="K")
    with pytest.raises(InputError) as raised:
        validate_paths(broken, "out/paths.nc")
    assert str(raised.value) == "out/paths.nc: not a valid paths file ('time' is missing or not a CF time; 'temp_obs' must be in degC)"
    valid = make_paths()
    assert validate_paths(valid, "out/paths.nc") is valid


def test_a_curvilinear_file_is_an_input_error_not_a_traceback():
    lat, lon = np.meshgrid(np.linspace(17, 18, 4), np.linspace(112, 113, 5), indexing="ij")
    roms = xr.Dataset({"temp": (("time", "depth", "y", "x"), np.zeros((2, 3, 4, 5)))}, coords={"lat": (("y", "x"), lat), "lon": (("y", "x"), lon)})
    with pytest.raises(InputError, match="roms.nc: not a valid field.nc"):
        validate_field(roms, "roms.nc")


def test_paths_of_the_old_layout_are_renamed_to_the_cf_names():
    old = paths_v1(make_paths(n_auv=2, n_step=3))
    assert set(old.dims) == {"auv", "step"} and paths_problems(old) == ["'trajectory' has dims ('auv',), expected ('trajectory',)"] + [
        f"'{name}' has dims ('auv', 'step'), expected ('trajectory', 'obs')" for name in ("lon", "lat", "depth", "time", "valid", "temp_obs")]
    upgraded = paths_upgraded(old)
    assert paths_problems(upgraded) == [] and dict(upgraded.sizes) == {"trajectory": 2, "obs": 3}
    assert list(upgraded.trajectory.values) == ["auv_0", "auv_1"]  # the old names stay the ids
    np.testing.assert_array_equal(upgraded.lat, make_paths().lat)
    foreign = old.drop_vars("trajectory").assign(id=("auv", [7, 8], {"cf_role": "trajectory_id"}))  # another id variable
    assert paths_problems(paths_upgraded(foreign)) == [] and paths_upgraded(new := make_paths()) is new


def test_a_scored_path_set_round_trips_through_its_json_and_old_entries_take_the_defaults():
    record = ScoredPaths("a.nc", 0.5, 0.4, "greedy", "table4", 5, seed=1, currents=True, n_obs=105, twin_scores=(0.41, 0.39))
    assert scored_paths(json.loads(compare_json([record])), "x.nc") == [record]
    old = {"paths": "b.nc", "score_prior": 0.5, "score": None, "planner": "random", "scenario": "s", "n_auv": 3, "later_key": 1}
    (read,) = scored_paths([old], "x.nc")
    assert (read.score, read.reward, read.n_obs, read.twin_scores) == (None, "gradient", None, None)  # unknown keys dropped
    assert "twin_scores" not in read.to_json()


@pytest.mark.parametrize("entries", [{"paths": "a.nc"}, [1], [{"paths": "a.nc", "planner": "p", "scenario": "s", "n_auv": "5"}],
                                     [{"paths": "a.nc", "planner": "p", "scenario": "s", "n_auv": 5, "score": "0.4"}],
                                     [{"paths": "a.nc", "planner": "p", "scenario": "s", "n_auv": 5, "twin_scores": [True]}]])
def test_a_compare_attribute_that_is_not_records_is_one_input_error_naming_the_file(entries):
    with pytest.raises(InputError, match=r"^x\.nc: its compare attribute is not a list of scored path sets"):
        scored_paths(entries, "x.nc")


def test_formats_md_describes_every_key_of_the_scored_record():
    from dataclasses import fields
    from pathlib import Path

    text = (Path(__file__).parents[1] / "docs" / "formats.md").read_text()
    section = text[text.index("## analysis.nc"):].split("\n## ")[0]
    assert ANALYSIS_FORMAT in section
    assert not [f.name for f in fields(ScoredPaths) if f"`{f.name}`" not in section]
