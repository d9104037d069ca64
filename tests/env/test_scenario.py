import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.env import FleetEnv, Scenario
from auvplan.env.info import info_variables
from auvplan.env.scenario import scenario_for_box
from auvplan.errors import ConfigError
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from tests.conftest import EXAMPLES
from tests.env.conftest import N_LAT, N_LAYER, N_LON, make_field

ALL = sorted(EXAMPLES.glob("*.yaml"))


@pytest.fixture(scope="module")
def scs_field(scs_ocean):
    """field.nc of the default synthetic ocean (1/6°, 32 layers) with the 8-member ensemble's tables, built in memory."""
    _, ocean = scs_ocean
    temp = ocean.forecast.temp
    currents = tuple(ocean.currents[name] for name in ("u", "v"))
    field = build_field(temp, frame_times(temp.time.values[0], 21, pd.Timedelta("6h")), currents)
    return field.assign(info_variables(ocean.ensemble.temp, field))


def test_the_paper_scenarios_ship():
    names = {p.stem for p in ALL}
    assert {"table2", "table4", "scenario3", "fleet3", "fleet5", "fleet7"} <= names
    sizes = {p.stem: Scenario.from_yaml(p).n_auv for p in ALL}
    assert sizes["fleet3"] == 3 and sizes["fleet5"] == 5 and sizes["fleet7"] == 7 and sizes["table2"] == 5
    assert Scenario.from_yaml(EXAMPLES / "table2.yaml").fleet.starts[4] == (112.4, 19.5, 25.0)
    assert not Scenario.from_yaml(EXAMPLES / "table2.yaml").currents and Scenario.from_yaml(EXAMPLES / "table4.yaml").currents
    obstacles = Scenario.from_yaml(EXAMPLES / "scenario3.yaml").obstacles
    assert obstacles.spheres and obstacles.cuboids and obstacles.dynamic


@pytest.mark.parametrize("path", ALL, ids=lambda p: p.stem)
def test_every_scenario_runs_on_the_synthetic_ocean(scs_field, path):
    env = FleetEnv(scs_field, Scenario.from_yaml(path), n_envs=2, seed=0)
    env.reset()
    rng = np.random.default_rng(0)
    done = False
    while not done:
        _, reward, terminated, _, info = env.step(rng.integers(0, 81, (2, env.n_auv)))
        done = terminated.all()
        assert np.isfinite(reward).all()
    assert env.obstacles.water[tuple(np.array(env.grid.nearest_cell(env.pos)).reshape(3, -1))].all()


def write(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "text, message",
    [
        ("fleet: {starts: [[113, 18, 5]]}\nspeed: 3\n", "s.yaml: speed: unknown key"),
        ("fleet: {starts: [[113, 18, 5]], speed_kmh: fast}\n", "s.yaml: fleet.speed_kmh: expected float, got 'fast'"),
        ("fleet: {starts: [[113, 18]]}\n", r"s.yaml: fleet.starts\[0\]: expected 3 values, got 2"),
        ("currents: yes please\nfleet: {starts: [[113, 18, 5]]}\n", "s.yaml: currents: expected bool"),
        ("name: x\n", "s.yaml: fleet: required key is missing"),
        ("fleet: {starts: [[113, 18, 5]], speed_kmh: -1}\n", "s.yaml: fleet.speed_kmh: must be positive"),
        ("fleet: {starts: [[113, 18, 5]]}\nobstacles: {spheres: [{centre: [113, 18, 5], radius_km: 5, colour: red}]}\n",
         r"obstacles.spheres\[0\].colour: unknown key"),
        ("fleet: {starts: [[113, 18, 5]]}\nregion: {lon: [117, 112]}\n", "region.lon: lower bound"),
        ("fleet: [unclosed\n", "not valid YAML"),
        ("- just a list\n", "expected a mapping"),
    ],
)
def test_validation_names_the_file_and_key(tmp_path, text, message):
    with pytest.raises(ConfigError, match=message):
        Scenario.from_yaml(write(tmp_path, text))


def test_cli_checks_a_scenario(tmp_path, scs_field):
    field_path = tmp_path / "field.nc"
    scs_field.to_netcdf(field_path)
    runner = CliRunner()
    result = runner.invoke(app, ["scenario", str(EXAMPLES / "scenario3.yaml"), "--field", str(field_path)])
    assert result.exit_code == 0, result.output
    assert "auv_4" in result.output and "2 spheres" in result.output
    bad = write(tmp_path, "fleet: {starts: [[114.5, 16.5, 1]]}\n")  # the island cell
    result = runner.invoke(app, ["scenario", str(bad), "--field", str(field_path)])
    assert result.exit_code == 2 and "on land or below the seabed" in result.output
    assert len(result.output.strip().splitlines()) == 1
    result = runner.invoke(app, ["scenario", str(write(tmp_path, "fleet: {starts: [[113, 18, 5]]}\nspeed: 3\n"))])
    assert result.exit_code == 2 and "speed: unknown key" in result.output


# ---- scenario_for_box (auvplan scenario --new): a scenario for a lon/lat box of a field


def box_env(field, lon=(112.45, 113.55), lat=(17.15, 18.55), **options):
    """The mapping scenario_for_box makes, and the environment of the scenario it holds (which checks it again)."""
    mapping = scenario_for_box(field, lon, lat, **options)
    return mapping, FleetEnv(field, Scenario.from_mapping(mapping, "box.yaml"))


def test_a_box_of_open_water_gets_a_fleet_along_its_east_edge_heading_west():
    mapping, env = box_env(make_field(), lon=(112.45, 113.55), lat=(17.15, 18.55), spacing_km=50.0)  # rows 2…15 (14 × 11.1 km), columns 5…15
    assert mapping["fleet"]["heading_deg"] == 180.0 and mapping["currents"] and mapping["step_hours"] == 6.0
    assert mapping["region"] == {"lon": [112.45, 113.55], "lat": [17.15, 18.55]}
    assert mapping["fleet"]["starts"] == [[113.5, 17.4, 1], [113.5, 17.9, 1], [113.5, 18.3, 1]]  # 156 km / 50 km: 3, spread evenly
    assert env.n_auv == 3 and "3 AUVs entering lon [112.45, 113.55], lat [17.15, 18.55] from the east" in mapping["description"]
    assert len(scenario_for_box(make_field(), (112.45, 113.55), (17.15, 18.55))["fleet"]["starts"]) == 2  # 156 km / 100 km by default
    on_edges = scenario_for_box(make_field(), (112.5, 113.5), (17.2, 18.5), spacing_km=50.0)["fleet"]["starts"]  # centres on the edges
    assert {start[0] for start in on_edges} == {113.4} and min(start[1] for start in on_edges) > 17.2  # are not inside the box


@pytest.mark.parametrize("edge, heading, column", [("auto", 0.0, 5), ("east", 180.0, 12)])
def test_the_fleet_enters_from_the_open_sea_or_at_the_first_water_from_the_edge_asked_for(edge, heading, column):
    mask = np.ones((N_LAYER, N_LAT, N_LON), bool)
    mask[:, :, 13:] = False  # a coast: land east of column 12, where the box's east edge (column 15) lies
    field = make_field(mask=mask)
    mapping, env = box_env(field, auvs=4, edge=edge)
    assert mapping["fleet"]["heading_deg"] == heading and env.n_auv == 4
    lons = {start[0] for start in mapping["fleet"]["starts"]}
    assert lons == {round(float(field.lon[column]), 4)}
    z, y, x = env.grid.nearest_cell(env.starts)
    assert env.obstacles.water[z, y, x].all()


def test_the_starts_may_be_deeper_and_the_box_in_the_other_longitude_convention():
    field = make_field().assign_coords(lon=lambda ds: ds.lon - 130.0)  # −18 … −15.1
    mapping, env = box_env(field, lon=(342.45, 343.55), layer=4, auvs=2)
    assert [start[0] for start in mapping["fleet"]["starts"]] == [-16.5, -16.5]  # the field's convention, the east edge
    assert [start[2] for start in mapping["fleet"]["starts"]] == [4, 4] and env.grid.to_geo(env.starts)["depth"].tolist() == [30.0, 30.0]


def _coast_at_depth():
    mask = np.ones((N_LAYER, N_LAT, N_LON), bool)
    mask[:2] = False  # no water in the two top layers
    return mask


@pytest.mark.parametrize(
    "lon, lat, options, message",
    [
        ((120.0, 121.0), (17.2, 18.5), {}, r"box lon \[120, 121\], lat \[17.2, 18.5\] lies outside the field field.nc \(lon 112.000…114.900"),
        ((112.52, 112.58), (17.2, 18.5), {}, "holds no cell centre of field.nc"),
        ((113.5, 112.5), (17.2, 18.5), {}, "each lower bound must be below its upper bound"),
        ((112.5, float("nan")), (17.2, 18.5), {}, "the bounds must be finite numbers"),
        ((112.5, 113.5), (17.2, 95.0), {}, "latitudes in -90…90"),
        ((112.5, 113.5), (17.2, 18.5), {"layer": 11}, r"layer 11: field.nc has layers 1…10 \(0…90 m\)"),
        ((112.5, 113.5), (17.2, 18.5), {"auvs": 15}, "15 AUVs need 15 water cells along the east edge at layer 1, field.nc has 12 there"),
        ((112.5, 113.5), (17.2, 18.5), {"auvs": 0}, "at least one AUV"),
        ((112.5, 113.5), (17.2, 18.5), {"edge": "up"}, "edge must be one of auto, east, west, north, south"),
        ((112.5, 113.5), (17.2, 18.5), {"mask": "land"}, "is all land in field.nc: no water cell at any depth"),
        ((112.5, 113.5), (17.2, 18.5), {"mask": "deep"}, r"no water at layer 1 \(0 m\) in field.nc; the box has water at layers 3…10"),
    ],
)
def test_a_box_the_field_cannot_hold_is_refused_in_one_line(lon, lat, options, message):
    mask = {"land": np.zeros((N_LAYER, N_LAT, N_LON), bool), "deep": _coast_at_depth()}.get(options.pop("mask", None))
    field = make_field(mask=mask if mask is not None else np.ones((N_LAYER, N_LAT, N_LON), bool))
    field.encoding["source"] = "field.nc"
    if mask is not None and not mask.any():
        field["mask"][0, 0, 0] = 1  # water outside the box only: the field itself is valid
    with pytest.raises(ConfigError, match=message):
        scenario_for_box(field, lon, lat, **options)


def test_cli_writes_a_scenario_for_a_box_and_refuses_what_it_cannot_make(tmp_path):
    field_path = tmp_path / "field.nc"
    make_field().to_netcdf(field_path)
    out = tmp_path / "box.yaml"
    runner = CliRunner()
    box = ["--lon", "112.45,113.55", "--lat", "17.15,18.55"]
    result = runner.invoke(app, ["scenario", str(out), "--new", "--field", str(field_path), *box, "--spacing-km", "50"])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output and "auv_2" in result.output and "auv_3" not in result.output
    assert out.read_text().startswith("# A scenario for a box of field.nc")
    written = Scenario.from_yaml(out)
    assert written.n_auv == 3 and written.region.lat == (17.15, 18.55) and written.fleet.heading_deg == 180.0
    assert runner.invoke(app, ["scenario", str(out), "--field", str(field_path)]).exit_code == 0  # it checks as any scenario does
    for args, message in [
        ([str(out), "--new", "--field", str(field_path), *box], "already exists; pass --overwrite"),
        ([str(tmp_path / "x.yaml"), "--new", "--field", str(field_path), "--lon", "120,121", "--lat", "17.2,18.5"], "lies outside the field"),
        ([str(tmp_path / "x.yaml"), "--new", *box], "--new needs --field"),
        ([str(tmp_path / "x.yaml"), "--new", "--field", str(field_path), "--lon", "112.5", "--lat", "17,18"], "--lon must be WEST,EAST"),
        ([str(out), "--auvs", "3"], "--auvs makes a new scenario: give it with --new"),
    ]:
        result = runner.invoke(app, ["scenario", *args])
        assert result.exit_code == 2 and message in result.output, result.output
        assert len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "x.yaml").exists()
