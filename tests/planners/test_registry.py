"""Adding a planner is one class and one line of :data:`auvplan.choices.PLANNERS`: the CLI, plan, cycle and the API find it
through :data:`auvplan.planners.BASELINES` and the one factory, :func:`auvplan.planners.choose`."""

import numpy as np
import pytest
from typer.testing import CliRunner

from auvplan import planners
from auvplan.cli import app
from auvplan.env import FleetEnv
from auvplan.errors import ConfigError
from auvplan.planners import choose, rollout
from tests.env.conftest import make_field, scenario


class StraightPlanner:
    """A toy planner: every AUV keeps its heading and depth (action 40: no pitch, no turn)."""

    name = "straight"
    sampling = "info"  # claims to optimise r_info, so it needs the ensemble tables

    def __init__(self, seed: int | None = None):
        self.seed = seed

    def reset(self, env: FleetEnv) -> None:
        return None

    def act(self, env: FleetEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        return np.full((env.n_envs, env.n_auv), 40)


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(planners.BASELINES, "straight", StraightPlanner)


def test_a_registered_planner_is_made_by_name_and_rolls_out(registered):
    env = FleetEnv(make_field(), scenario([[113.0, 18.0, 3], [113.5, 18.5, 4]]))
    choice = choose("straight", None)
    assert choice.needs_ensemble(env.scenario) and choice.sampling_of(env.scenario) == "info"
    chosen = choice.build(env, seed=3)
    assert isinstance(chosen, StraightPlanner) and chosen.seed == 3
    track = rollout(env, chosen).track
    assert (track["action"][:, 1:] == 40).all()


def test_an_unregistered_planner_is_refused_naming_the_known_ones():
    with pytest.raises(ConfigError, match=r"planner: unknown planner 'straight' \(known: random, lawnmower, greedy, info-greedy, info-rollout\)"):
        choose("straight", None)


def test_the_command_line_offers_the_tables_names_and_refuses_others(registered, tmp_path):
    result = CliRunner().invoke(app, ["plan", "--field", str(tmp_path / "missing.nc"), "--scenario", "s.yaml", "--planner", "greedy",
                                      "-o", str(tmp_path / "p.nc")])
    assert result.exit_code == 2 and "--planner" not in result.output  # accepted by name; refused only for the missing field
    refused = CliRunner().invoke(app, ["plan", "--field", "f.nc", "--scenario", "s.yaml", "--planner", "straight", "-o", str(tmp_path / "q.nc")])
    # the CLI's names are the built-in table's (tests/test_choices.py); one registered at run time is for the Python API
    built_in = ", ".join(repr(name) for name in planners.BASELINES if name != "straight")
    assert refused.exit_code == 2 and f"'straight' is not one of {built_in}." in refused.output


def test_a_name_or_a_checkpoint_and_both_only_for_a_planner_that_improves_a_policy():
    with pytest.raises(ConfigError, match=r"^give --planner or --checkpoint \(both for --planner info-rollout"):
        choose(None, None)
    with pytest.raises(ConfigError, match=r"^--checkpoint: --planner greedy does not take a policy; .*only info-rollout takes both"):
        choose("greedy", "run/checkpoint.pt")
    with pytest.raises(ConfigError, match="^--base: not an option of --planner info-rollout$"):
        choose("info-rollout", None, base=object())


def test_a_planner_declares_what_it_needs():
    gradient, info = scenario([[113.0, 18.0, 3]]), scenario([[113.0, 18.0, 3]], rewards={"sampling": "0.5 gradient + 0.5 info"})
    assert not choose("greedy", None).needs_ensemble(gradient) and choose("greedy", None).needs_ensemble(info)
    assert choose("info-greedy", None).needs_ensemble(gradient) and choose("info-greedy", None).sampling_of(gradient) == "info"
    assert choose("random", None).sampling_of(info) == "0.5 gradient + 0.5 info"
