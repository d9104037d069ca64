"""info-rollout: the policy-improvement rollout of info-greedy (auvplan/planners/info_rollout.py)."""

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.env import FleetEnv
from auvplan.errors import ConfigError
from auvplan.planners import rollout
from auvplan.planners.info_greedy import INFO_ONLY, InfoGreedyPlanner, cells_of, information_only, serial_ensembles
from auvplan.planners.info_rollout import FREE, InfoRolloutPlanner, sequential_scores
from tests.env.conftest import make_field, scenario, with_ensemble

STARTS = [[112.6, 17.4, 4], [112.6, 18.2, 5], [112.7, 18.6, 3]]


def fleet(steps: int = 6, **overrides):
    return scenario(STARTS, currents=True, steps=steps, **overrides)


@pytest.fixture(scope="module")
def info_field():
    return with_ensemble(make_field(u=0.15, v=-0.05), n_members=8)


def test_sequential_scores_with_nothing_imposed_are_info_greedys(info_field):
    env = FleetEnv(info_field, fleet())
    env.reset()
    env.score_info = True
    env.step(np.full((1, 3), 40))
    before = env.memory.count
    scores, actions = sequential_scores(env, np.full((1, 3), FREE))
    expected = env.candidate_rewards(INFO_ONLY, sequential=True, cfg=information_only(env.scenario.rewards))
    np.testing.assert_allclose(scores, expected, rtol=1e-12, atol=1e-12)
    assert (actions == expected.argmax(axis=-1)).all() and env.memory.count == before


def test_an_imposed_move_conditions_the_auvs_after_it(info_field):
    env = FleetEnv(info_field, scenario([STARTS[0], STARTS[0], STARTS[2]], currents=True, steps=6))  # AUVs 0 and 1 side by side
    env.reset()
    free_scores, free = sequential_scores(env, np.full((1, 3), FREE))
    m = free[0, 1]
    scores, actions = sequential_scores(env, np.array([[m, FREE, FREE]]))  # AUV 0 takes the move AUV 1 would have taken
    assert actions[0, 0] == m
    np.testing.assert_array_equal(scores[0, 0], free_scores[0, 0])  # AUV 0 is conditioned on the past alone either way
    cfg = information_only(env.scenario.rewards)
    rest = env.candidate_rewards({"gradient": 0.0, "info": 0.0}, cfg=cfg)[0, 1, m]  # AUV 1's score without the information term
    assert 0 <= scores[0, 1, m] - rest < free_scores[0, 1, m] - rest  # the same water sampled just before is worth less
    assert actions[0, 1] == scores[0, 1].argmax()


def test_full_horizon_rollout_earns_at_least_info_greedys_information(info_field):
    env = FleetEnv(info_field, fleet(steps=5))
    greedy = np.nansum(rollout(env, InfoGreedyPlanner(score="reward")).track["r_info"])  # the rollout's base policy
    improved = rollout(env, InfoRolloutPlanner(horizon=4, candidates=3, score="reward"))  # the guarantee is on the score it rolls out
    assert improved.planner == "info-rollout"
    assert np.nansum(improved.track["r_info"]) >= greedy * (1 - 1e-9)


def test_one_candidate_is_info_greedy(info_field):
    env = FleetEnv(info_field, fleet(steps=4))
    greedy = rollout(env, InfoGreedyPlanner(score="reward")).track["action"]
    assert (rollout(env, InfoRolloutPlanner(horizon=2, candidates=1)).track["action"] == greedy).all()


@pytest.mark.parametrize(("options", "message"), [
    ({"candidates": 0}, r"--candidates: must be an integer 1 … 81, got 0"),
    ({"candidates": 82}, r"--candidates: must be an integer 1 … 81, got 82"),
    ({"horizon": -1}, r"--horizon: must be an integer ≥ 0, got -1"),
    ({"horizon": 2.5}, r"--horizon: must be an integer ≥ 0, got 2.5"),
])
def test_bad_options_are_refused(options, message):
    with pytest.raises(ConfigError, match=message):
        InfoRolloutPlanner(**options)


def test_a_horizon_past_the_window_is_refused(info_field):
    env = FleetEnv(info_field, fleet(steps=4))
    env.reset()
    InfoRolloutPlanner(horizon=3).reset(env)  # the 3 moves after the first fill the window
    with pytest.raises(ConfigError, match=r"--horizon: 4 moves after the first go past the window's 4 moves \(at most 3\)"):
        InfoRolloutPlanner(horizon=4).reset(env)


def test_needs_the_ensemble_tables():
    env = FleetEnv(make_field(), fleet())
    with pytest.raises(ConfigError, match="info-rollout needs a field prepped with --ensemble"):
        InfoRolloutPlanner().reset(env)


def test_runs_from_the_command_line_and_refuses_bad_options(tmp_path, info_field):
    field, out = tmp_path / "field.nc", tmp_path / "paths.nc"
    info_field.to_netcdf(field)
    yaml = tmp_path / "fleet.yaml"
    yaml.write_text("currents: true\nsteps: 4\nfleet:\n  starts: " + str(STARTS) + "\n")
    base = ["plan", "--field", field, "--scenario", yaml, "--planner", "info-rollout", "-o", out]
    bad = CliRunner().invoke(app, [str(a) for a in base + ["--candidates", "0"]])
    assert bad.exit_code == 2 and "--candidates: must be an integer 1 … 81, got 0" in bad.output and not out.exists()
    past = CliRunner().invoke(app, [str(a) for a in base + ["--horizon", "4"]])
    assert past.exit_code == 2 and "go past the window" in past.output and not out.exists()
    other = CliRunner().invoke(app, [str(a) for a in ["plan", "--field", field, "--scenario", yaml, "--planner", "greedy", "-o", out,
                                                      "--horizon", "2"]])
    assert other.exit_code == 2 and "--horizon: not an option of --planner greedy" in other.output and not out.exists()
    result = CliRunner().invoke(app, [str(a) for a in base + ["--horizon", "2", "--candidates", "3"]])
    assert result.exit_code == 0, result.output
    with xr.open_dataset(out) as paths:
        assert paths.attrs["planner"] == "info-rollout" and paths.sizes["obs"] == 5 and np.isfinite(paths.r_info[:, 1:]).all()


def serial_information(env: FleetEnv, actions: np.ndarray) -> float:
    """The summed variance drop (°C², serial update on the field's EOF tables) of the samples of ``actions`` ``(n_auv, steps + 1)``."""
    env.reset()
    state, total = serial_ensembles(env)[0], 0.0
    for moves in actions.T[1:]:
        env.step(moves[None])
        total += sum(state.assimilate(cell, env.t) for cell in cells_of(env, env.pos)[0])
    return total


def test_the_default_serial_score_earns_at_least_the_base_policy_s_exact_information(info_field):
    env = FleetEnv(info_field, fleet(steps=5))
    base = rollout(env, InfoGreedyPlanner(score="reward")).track["action"]  # the rollout's base policy
    improved = rollout(env, InfoRolloutPlanner(horizon=4, candidates=3)).track["action"]  # the whole window, scored serially
    assert serial_information(env, improved) >= serial_information(env, base) * (1 - 1e-9)
    assert (improved != base).any()  # it did change the plan


def test_the_serial_score_is_checked(info_field):
    env = FleetEnv(info_field, fleet(steps=3))
    with pytest.raises(ConfigError, match=r"--score: must be one of reward, serial, got 'exact'"):
        InfoRolloutPlanner(score="exact")
    with pytest.raises(ConfigError, match="score 'serial' plans one environment"):
        InfoRolloutPlanner(horizon=1, score="serial").reset(env.resized(2))


@pytest.fixture(scope="module")
def policy(info_field, tmp_path_factory):
    """An untrained GE-D3QN (masked) for the 3-AUV fleet on ``info_field``: any network is a policy to roll out."""
    from auvplan.agents import checkpoint
    from auvplan.agents.trainer import Trainer
    from tests.agents.conftest import tiny_config

    trainer = Trainer(FleetEnv(info_field, fleet(steps=5)), tiny_config(action_mask=True), seed=2)
    return checkpoint.save(tmp_path_factory.mktemp("run") / "best.pt", {
        "model_kwargs": trainer.online.kwargs, "n_auv": 3, "config": {"action_mask": True},
        "trainer": {"online": trainer.online.state_dict()}})


def learned_rollout(env, path, **options):
    from auvplan.planners.info_rollout import LearnedBase
    from auvplan.planners.learned import LearnedPlanner

    return InfoRolloutPlanner(base=LearnedBase(LearnedPlanner(path, env)), **options)


def test_one_candidate_of_a_learned_base_is_the_learned_policy(info_field, policy):
    from auvplan.planners.learned import LearnedPlanner

    env = FleetEnv(info_field, fleet(steps=5))
    alone = rollout(env, LearnedPlanner(policy, env)).track["action"]
    assert (rollout(env, learned_rollout(env, policy, horizon=2, candidates=1)).track["action"] == alone).all()


def test_full_horizon_rollout_earns_at_least_its_learned_base_s_information(info_field, policy):
    from auvplan.planners.learned import LearnedPlanner

    env = FleetEnv(info_field, fleet(steps=5))
    base = LearnedPlanner(policy, env)
    env.score_info = True
    alone = np.nansum(rollout(env, base).track["r_info"])
    improved = rollout(env, learned_rollout(env, policy, horizon=4, candidates=3, score="reward"))
    assert improved.planner == "learned + rollout"
    assert np.nansum(improved.track["r_info"]) > alone  # 3 candidates over the whole window find more than an untrained network


def test_plan_rolls_out_a_checkpoint_from_the_command_line(tmp_path, info_field, policy):
    field, out = tmp_path / "field.nc", tmp_path / "paths.nc"
    info_field.to_netcdf(field)
    yaml = tmp_path / "fleet.yaml"
    yaml.write_text("currents: true\nsteps: 5\nfleet:\n  starts: " + str(STARTS) + "\n")
    result = CliRunner().invoke(app, [str(a) for a in ["plan", "--field", field, "--scenario", yaml, "--planner", "info-rollout",
                                                       "--checkpoint", policy, "--candidates", "2", "--horizon", "1", "-o", out]])
    assert result.exit_code == 0, result.output
    from auvplan.planners.learned import describe

    with xr.open_dataset(out) as paths:  # named by the checkpoint's agent, scored on the information it rolled out
        _, agent, trained_on, _ = describe(policy)
        assert paths.attrs["planner"] == f"{agent} ({trained_on or 'gradient'}) + rollout" and paths.attrs["reward"] == "info"


def test_info_greedy_as_a_second_base_earns_at_least_either_base_s_information(info_field, policy):
    from auvplan.planners.learned import LearnedPlanner

    env = FleetEnv(info_field, fleet(steps=5))
    env.score_info = True
    learned = np.nansum(rollout(env, LearnedPlanner(policy, env)).track["r_info"])
    greedy = np.nansum(rollout(env, InfoGreedyPlanner(score="reward")).track["r_info"])
    joint = rollout(env, learned_rollout(env, policy, horizon=4, candidates=2, score="reward", with_info_greedy=True))
    assert np.nansum(joint.track["r_info"]) >= max(learned, greedy) * (1 - 1e-9)  # the whole window: never below either base


def test_info_greedy_as_a_second_base_needs_a_learned_one(tmp_path, info_field):
    with pytest.raises(ConfigError, match="--with-info-greedy: only with --checkpoint"):
        InfoRolloutPlanner(with_info_greedy=True)
    field = tmp_path / "field.nc"
    info_field.to_netcdf(field)
    yaml = tmp_path / "fleet.yaml"
    yaml.write_text("currents: true\nsteps: 5\nfleet:\n  starts: " + str(STARTS) + "\n")
    result = CliRunner().invoke(app, [str(a) for a in ["plan", "--field", field, "--scenario", yaml, "--planner", "info-greedy",
                                                       "--with-info-greedy", "-o", tmp_path / "paths.nc"]])
    assert result.exit_code == 2 and "--with-info-greedy: not an option of --planner info-greedy" in result.output
    assert not (tmp_path / "paths.nc").exists()
