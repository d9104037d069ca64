"""The recipes of docs/architecture.md, each followed on a toy addition: a module of its own (on the path of a
child process) plus the one table line the recipe names, made before the command line starts. Each check
runs the command line and the Python API on the addition; the benchmarks read the same tables."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
import yaml

import auvplan
from auvplan import choices
from auvplan.env import FleetEnv, rewards
from tests.conftest import cmems_like
from tests.env.conftest import make_field, scenario

TOYS = '''
from dataclasses import dataclass

import numpy as np

from auvplan.agents.recurrent import DenseCore
from auvplan.da.methods import Filter


class StraightPlanner:
    """Every AUV keeps its heading and depth (action 40)."""

    name = "straight"
    sampling = None

    def __init__(self, seed=None):
        self.seed = seed

    def reset(self, env):
        return None

    def act(self, env, obs):
        return np.full((env.n_envs, env.n_auv), 40)


@dataclass(frozen=True)
class Nudge(Filter):
    """Every member moves by shift where a frame has observations."""

    shift: float = 0.5

    def analyse(self, X, HX, y, taper, rng, client=None):
        return X + self.shift, float(X.shape[0])


class ToyCore(DenseCore):
    """The dense core under another name."""


def depth_term(a, cfg):
    """A reward of minus the layer index (deeper is worth less)."""
    return -np.asarray(a.pos[..., 2], float)
'''


@pytest.fixture
def toys(tmp_path, monkeypatch) -> Path:
    """The toy additions as a module ``toy_recipes`` on the path (this process's and a child's)."""
    folder = tmp_path / "toys"
    folder.mkdir()
    (folder / "toy_recipes.py").write_text(TOYS)
    monkeypatch.syspath_prepend(str(folder))
    return folder


def cli(toys: Path, table_line: str, *args) -> subprocess.CompletedProcess:
    """``auvplan ARGS`` in a child process whose tables got ``table_line`` before the command line was built."""
    code = f"import auvplan.choices as choices\nimport auvplan.env.rewards as rewards\nimport auvplan.ocean.ingest as ingest\n{table_line}\n" \
           "from auvplan.cli import main\nmain()"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(toys), str(Path(__file__).parents[1]), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True, env=env, timeout=300)


@pytest.fixture
def mission(tmp_path) -> tuple[Path, Path]:
    """A small field.nc and a scenario of two AUVs on it."""
    field, path = tmp_path / "field.nc", tmp_path / "scenario.yaml"
    make_field().to_netcdf(field)
    path.write_text(yaml.safe_dump({"name": "toy", "fleet": {"starts": [[112.8, 17.5, 3], [112.8, 18.2, 4]], "heading_deg": 0.0}}))
    return field, path


def test_a_planner_is_its_module_and_one_line_of_choices(toys, mission, tmp_path, monkeypatch):
    line = 'choices.PLANNERS["straight"] = "toy_recipes:StraightPlanner"'
    field, path = mission
    done = cli(toys, line, "plan", "--field", field, "--scenario", path, "--planner", "straight", "-o", tmp_path / "p.nc")
    assert done.returncode == 0, done.stderr
    with xr.open_dataset(tmp_path / "p.nc") as paths:
        assert paths.attrs["planner"] == "straight" and (paths.action.values[:, 1:] == 40).all()
    import toy_recipes

    from auvplan import planners

    monkeypatch.setitem(planners.BASELINES, "straight", toy_recipes.StraightPlanner)  # what the line does when the package loads
    paths = auvplan.plan(xr.open_dataset(field), scenario([[112.8, 17.5, 3]]), planner="straight")
    assert (paths.action.values[:, 1:] == 40).all()


def test_a_filter_is_its_class_and_one_line_of_choices(toys, tmp_path, monkeypatch):
    line = 'choices.FILTERS["nudge"] = "toy_recipes:Nudge"'
    done = cli(toys, line, "assimilate", "--prior", tmp_path / "missing.nc", "--obs", tmp_path / "o.nc", "--method", "nudge",
               "-o", tmp_path / "a.nc")
    assert done.returncode == 2 and "missing.nc" in done.stderr and "--method" not in done.stderr  # the name is accepted
    refused = cli(toys, line, "assimilate", "--prior", tmp_path / "missing.nc", "--obs", tmp_path / "o.nc", "--method", "nudge",
                  "--inflation", "2", "-o", tmp_path / "a.nc")
    assert refused.returncode == 2 and "inflation: not a parameter of filter 'nudge'" in refused.stderr
    import toy_recipes

    from auvplan.da import methods

    monkeypatch.setitem(methods.FILTERS, "nudge", toy_recipes.Nudge)
    assert methods.make_filter("nudge", shift=0.2) == toy_recipes.Nudge(shift=0.2) and methods.name_of(toy_recipes.Nudge()) == "nudge"


def test_an_agent_core_is_its_module_and_one_line_of_choices(toys, mission, tmp_path):
    line = 'choices.CORES["toy"] = ("T-D3QN", "#000000", "toy_recipes:ToyCore")'
    field, path = mission
    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump({"episodes": 4, "n_envs": 2, "batch_size": 4, "learning_starts": 4, "checkpoint_every": 4,
                                      "network": {"global_channels": [2], "global_pool": [[1, 2, 2]], "global_features": 8,
                                                  "local_channels": [4], "local_features": 8, "hidden": 8, "fc": 8}}))
    done = cli(toys, line, "train", "--field", field, "--scenario", path, "--config", config, "--agent", "toy", "--device", "cpu",
               "-o", tmp_path / "run")
    assert done.returncode == 0, done.stderr
    assert yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())["network"]["core"] == "toy"


def test_a_reward_term_is_its_function_and_one_line_of_the_table(toys, mission, tmp_path, monkeypatch):
    line = 'import toy_recipes\nrewards.TERMS["r_depth"] = rewards.Term(toy_recipes.depth_term, "minus the layer")'
    field, path = mission
    done = cli(toys, line, "plan", "--field", field, "--scenario", path, "--planner", "greedy", "-o", tmp_path / "p.nc")
    assert done.returncode == 0, done.stderr
    with xr.open_dataset(tmp_path / "p.nc") as paths:
        assert "r_depth" in paths and paths.r_depth.attrs["long_name"].startswith("minus the layer")
        np.testing.assert_allclose(paths.r_depth.values[:, 1:], -(paths.layer.values[:, 1:] - 1))
    import toy_recipes

    monkeypatch.setitem(rewards.TERMS, "r_depth", rewards.Term(toy_recipes.depth_term, "minus the layer"))
    env = FleetEnv(make_field(), scenario([[112.8, 17.5, 3]]))
    env.reset()
    preview = env.candidate_rewards()[0, 0, 40]
    _, reward, *_, info = env.step(np.array([[40]]))
    assert reward[0, 0] == preview and info["r_depth"][0, 0] == -env.pos[0, 0, 2] != 0  # in the step, and in the planners' preview


def test_an_input_format_is_one_line_of_the_name_tables(toys, tmp_path):
    source = xr.open_dataset(cmems_like(tmp_path / "cmems.nc"), decode_cf=False).rename(thetao="my_temp")
    source.my_temp.attrs.pop("standard_name")
    source.to_netcdf(tmp_path / "mine.nc")
    refused = cli(toys, "", "prep", tmp_path / "mine.nc", "-o", tmp_path / "f0.nc", "--frames", "3", "--interval", "12h")
    assert refused.returncode == 2 and not (tmp_path / "f0.nc").exists()
    line = 'ingest.COMMON_NAMES["temp"] = (*ingest.COMMON_NAMES["temp"], "my_temp")'
    done = cli(toys, line, "prep", tmp_path / "mine.nc", "-o", tmp_path / "f.nc", "--frames", "3", "--interval", "12h")
    assert done.returncode == 0, done.stderr
    reference = cli(toys, "", "prep", tmp_path / "cmems.nc", "-o", tmp_path / "reference.nc", "--frames", "3", "--interval", "12h")
    assert reference.returncode == 0, reference.stderr
    with xr.open_dataset(tmp_path / "f.nc") as field, xr.open_dataset(tmp_path / "reference.nc") as expected:
        np.testing.assert_array_equal(field.temp.values, expected.temp.values)  # read as the CMEMS name is


def test_the_recipes_tables_are_the_ones_the_package_reads():
    """The tables the recipes name are the registries, so what the CLI offers, the API makes and benchmarks loop over agree."""
    from auvplan.agents.cores import CORES
    from auvplan.da.methods import FILTERS
    from auvplan.planners import BASELINES

    assert list(BASELINES) == list(choices.PLANNERS) and list(FILTERS) == list(choices.FILTERS) and list(CORES) == list(choices.CORES)
    assert rewards.FACTOR in rewards.TERMS and set(rewards.weights(scenario([[112.8, 17.5, 3]]).rewards)) == set(rewards.TERMS) - {rewards.FACTOR}
