"""experiments/twins.py: planners scored against twin truths, on the suite's field or on each twin's own."""

import hashlib
from pathlib import Path

import pytest
import xarray as xr

from auvplan.ocean.synth import SynthConfig
from auvplan.steps import prep, synth
from experiments.twins import arguments, planner_runs, twin_gains


@pytest.fixture(scope="module")
def small_ocean(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twins") / "ocean"
    synth.run(folder, SynthConfig(seed=3, resolution=0.5, layers=8, members=6, hours=144.0))
    prep.run(folder / "forecast.nc", folder / "field.nc", currents=folder / "currents.nc", ensemble=folder / "ensemble.nc")
    return folder


RUNS = {"random-0": {"planner": "random", "seed": 0}, "random-1": {"planner": "random", "seed": 1},
        "info-greedy": {"planner": "info-greedy", "seed": 0}}


def field_hash(paths_file) -> str:
    """The sha256 of the field a paths file was planned on (its provenance)."""
    with xr.open_dataset(paths_file) as paths:
        return paths.attrs["input_field_sha256"]


def test_an_own_field_twin_plans_on_a_field_of_the_other_members(small_ocean, monkeypatch, tmp_path):
    fleet = tmp_path / "fleet.yaml"
    fleet.write_text("currents: false\nsteps: 6\nfleet:\n  starts: [[114.0, 18.0, 3], [114.5, 18.5, 3]]\n")
    monkeypatch.setattr("experiments.twins.SCENARIO", fleet)  # Table 4's starts lie below this ocean's 8 layers
    shared = twin_gains(small_ocean, 0, RUNS, 2)
    own = twin_gains(small_ocean, 0, RUNS, 2, own_field=True)
    assert set(own) == set(shared) == set(RUNS)
    assert own["random-0"] == shared["random-0"]  # random paths do not read the tables: same tracks, same truth
    work = small_ocean / "twins-own-fields" / "member0"
    suite_field = hashlib.sha256((small_ocean / "field.nc").read_bytes()).hexdigest()
    assert field_hash(small_ocean / "twins" / "member0" / "info-greedy.nc") == suite_field
    assert field_hash(work / "info-greedy.nc") != suite_field  # planned on the twin's own field
    assert not (work / "field.nc").exists() and not (work / "prior.nc").exists()  # the twin's field is not kept


def test_a_joint_rollout_is_info_rollout_of_the_checkpoint_with_info_greedy_as_second_base():
    runs = planner_runs(108, arguments(["--work", "W", "--joint-rollout", "L=RUNS/ocean{seed}"]))
    assert runs["L"] == {"planner": "info-rollout", "checkpoint": Path("RUNS/ocean108"), "seed": 0,
                         "planner_options": {"with_info_greedy": True}}
