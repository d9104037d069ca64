"""The real-data tutorial (docs/tutorial-real-data.md) as a user runs it: examples/real_data.sh on the GLORYS
subset in tests/data, through the command line in subprocesses, and what it leaves: an ensemble, GeoJSON waypoints
in the box and in water (info-rollout's among them), an analysis of the samples and the maps."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
import xarray as xr

from auvplan.env import Scenario

ROOT = Path(__file__).parents[1]
SCRIPT = ROOT / "examples" / "real_data.sh"
TUTORIAL = ROOT / "docs" / "tutorial-real-data.md"
BOX = {"lon": (-8.0, -1.0), "lat": (55.0, 60.0)}  # the script's --lon, --lat
PLANNERS = ("greedy", "lawnmower", "info-rollout")


def cli_env() -> dict[str, str]:
    """The environment in which ``$AUVPLAN`` is this Python's ``-m auvplan`` on this checkout."""
    return os.environ | {"AUVPLAN": f"{shlex.quote(sys.executable)} -m auvplan", "OMP_NUM_THREADS": "1",
                         "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}


def ran(script: Path, out: Path, timeout: float) -> Path:
    """``out``, written by the example ``script`` run as a user runs it (``bash SCRIPT OUT``); its output shown if it fails."""
    done = subprocess.run(["bash", str(script), str(out)], env=cli_env(), capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory) -> Path:
    """The folder examples/real_data.sh wrote (about 40 s of CPU)."""
    return ran(SCRIPT, tmp_path_factory.mktemp("tutorial") / "real-data", timeout=900)


def test_the_tutorial_gives_waypoints_of_every_auv_inside_the_box_and_in_water(tutorial):
    scenario = Scenario.from_yaml(tutorial / "north-of-scotland.yaml")
    assert scenario.region.lon == BOX["lon"] and scenario.region.lat == BOX["lat"] and scenario.currents
    field = xr.open_dataset(tutorial / "field.nc")
    water, depth = field["mask"].values.astype(bool), field.depth.values
    lon0, dlon = float(field.lon[0]), float(field.lon[1] - field.lon[0])
    lat0, dlat = float(field.lat[0]), float(field.lat[1] - field.lat[0])
    for planner in PLANNERS:
        collection = json.loads((tutorial / "paths" / f"{planner}.geojson").read_text())
        assert collection["type"] == "FeatureCollection" and len(collection["features"]) == scenario.n_auv >= 2
        for feature in collection["features"]:
            assert feature["type"] == "Feature" and feature["geometry"]["type"] == "LineString"
            assert feature["properties"]["planner"] == planner and len(feature["properties"]["times"]) == field.sizes["time"]
            lon, lat, elevation = np.array(feature["geometry"]["coordinates"], dtype=float).T  # [lon, lat, −depth m]
            assert lon.size == field.sizes["time"] and np.isfinite(lon).all()
            assert (BOX["lon"][0] - 1e-4 <= lon).all() and (lon <= BOX["lon"][1] + 1e-4).all()
            assert (BOX["lat"][0] - 1e-4 <= lat).all() and (lat <= BOX["lat"][1] + 1e-4).all()
            assert (elevation <= 0).all()
            z = np.rint(np.interp(-elevation, depth, np.arange(depth.size))).astype(int)  # the cell of each waypoint
            y = np.rint((lat - lat0) / dlat).astype(int)
            x = np.rint((lon - lon0) / dlon).astype(int)
            assert water[z, y, x].all(), f"{planner} {feature['properties']['auv']}: a waypoint on land or below the seabed"
        moved = [np.ptp(np.array(f["geometry"]["coordinates"])[:, :2], axis=0).max() for f in collection["features"]]
        assert min(moved) > 0.5  # every AUV went somewhere (degrees)


def test_the_tutorial_makes_an_ensemble_and_assimilates_the_samples_of_info_rollout(tutorial):
    ensemble = xr.open_dataset(tutorial / "ensemble.nc")
    field = xr.open_dataset(tutorial / "field.nc")
    assert ensemble.sizes["member"] == 16 and ensemble.sizes["time"] == field.sizes["time"] and "info_gain" in field
    assert ensemble.attrs["ensemble_method"] == "perturb"
    analysis = xr.open_dataset(tutorial / "analysis" / "analysis.nc")
    paths = xr.open_dataset(tutorial / "paths" / "info-rollout.nc")
    assert analysis.sizes["obs"] == int(paths["valid"].sum())
    increment = (analysis.temp_mean - analysis.temp_prior_mean).values
    misfit_before = np.abs(analysis.obs_value - analysis.obs_prior_mean).mean()
    misfit_after = np.abs(analysis.obs_value - analysis.obs_analysis_mean).mean()
    assert np.nanmax(np.abs(increment)) > 0.01 and misfit_after < misfit_before  # the analysis moved toward the samples
    png = tutorial / "map" / "increment_analysis.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_tutorial_draws_the_map_of_the_paths(tutorial):
    png = tutorial / "map" / "paths_north-of-scotland.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    height, width = matplotlib.image.imread(png).shape[:2]
    assert height > 300 and width > 600  # one panel per planner
    assert "north-of-scotland" in (tutorial / "map" / "report.md").read_text()


@pytest.mark.parametrize("lon, lat, message", [
    ("-4.7,-3.7", "56.1,57.1", "is all land in"),  # Scotland, in GLORYS's own mask
    ("10,20", "56,57", "lies outside the field"),
])
def test_a_box_of_the_real_field_that_holds_no_start_is_refused_in_one_line(tutorial, tmp_path, lon, lat, message):
    out = tmp_path / "box.yaml"
    command = [*shlex.split(cli_env()["AUVPLAN"]), "scenario", str(out), "--new", "--field", str(tutorial / "field.nc"),
               "--lon", lon, "--lat", lat]
    done = subprocess.run(command, env=cli_env(), capture_output=True, text=True, timeout=120)
    lines = (done.stdout + done.stderr).strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1 and message in lines[0], lines
    assert not out.exists()


def test_the_tutorial_shows_the_commands_the_script_runs():
    text = TUTORIAL.read_text()
    assert "examples/real_data.sh" in text
    for flags in ("--new", "--lon -8,-1 --lat 55,60", "--format geojson", "--planner greedy", "--planner lawnmower", "auvplan report",
                  "auvplan ensemble", "--ensemble", "--planner info-rollout", "auvplan assimilate"):
        assert flags in text, flags
