import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.env import FleetEnv, Scenario
from auvplan.env.info import info_variables
from auvplan.errors import ConfigError
from auvplan.ocean.field import build_field
from auvplan.ocean.frames import frame_times
from tests.conftest import EXAMPLES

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
