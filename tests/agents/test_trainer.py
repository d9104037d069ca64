import numpy as np
import pytest
import torch

from auvplan.agents.trainer import Trainer, auto_threads
from auvplan.env.kinematics import N_ACTIONS
from tests.agents.conftest import tiny_config, tiny_env


def test_same_seed_same_training():
    runs = []
    for _ in range(2):
        trainer = Trainer(tiny_env(), tiny_config(), seed=5)
        rows = [row for _ in range(4) for row in trainer.train_round()]
        runs.append((rows, trainer.online.state_dict()))
    assert [(r.fleet_reward, r.loss) for r in runs[0][0]] == [(r.fleet_reward, r.loss) for r in runs[1][0]]
    for name, tensor in runs[0][1].items():
        assert torch.equal(tensor, runs[1][1][name]), name
    other = Trainer(tiny_env(), tiny_config(), seed=6)
    assert [r.fleet_reward for r in other.train_round()] != [r.fleet_reward for r in runs[0][0][:4]]


def test_replay_holds_positions_not_fields():
    trainer = Trainer(tiny_env(), tiny_config(), seed=0)
    trainer.train_round()
    assert len(trainer.replay) == 4 * 2  # one sequence per env and AUV
    assert set(trainer.replay.data) == {"frames", "pos", "heading", "pitch", "actions", "rewards", "dones", "masks"}
    batch = trainer.batch_tensors(trainer.replay.sample(3))
    # 20 moves; the terminal 21st observation is left out (never bootstrapped from)
    assert batch["local"].shape == (3, 20, 3, 5, 5, 5) and batch["self"].shape == (3, 20, 7)
    assert batch["frames"].tolist()[0] == list(range(20))
    # the rebuilt first observation equals what the environment showed
    env = tiny_env(1)
    obs, _ = env.reset()
    torch.testing.assert_close(batch["local"][0, 0], torch.as_tensor(obs["local"][0, 0]))


def test_recurrent_state_is_carried_while_acting():
    trainer = Trainer(tiny_env(1), tiny_config(epsilon_initial=0.0, epsilon_final=0.0), seed=0)
    _, _, sequences = trainer.play_round()
    # replaying the stored episode through the network from a zero state gives the same greedy actions
    batch = trainer.batch_tensors(_as_batch(sequences))
    with torch.no_grad():
        features = trainer.online.encode_global(trainer.global_frames)[batch["frames"]]
        q, _ = trainer.online(features, batch["local"], batch["self"])
    np.testing.assert_array_equal(q.argmax(-1).numpy(), sequences["actions"])  # the 20 observations acted on


def _as_batch(sequences):
    from auvplan.agents.replay import SequenceBatch

    return SequenceBatch(**{k: np.array(v) for k, v in sequences.items()})


@pytest.mark.slow
def test_greedy_policy_beats_random_after_short_training():
    trainer = Trainer(tiny_env(8), tiny_config(episodes=240, n_envs=8, batch_size=32, learning_starts=32, epsilon_decay=0.98), seed=0)
    while trainer.episodes < 240:
        trainer.train_round()
    env = tiny_env(16)
    greedy = evaluate(trainer, env, greedy=True)
    random = evaluate(trainer, env, greedy=False)
    assert greedy > random + 50.0, (greedy, random)


def evaluate(trainer, env, greedy: bool) -> float:
    """Mean fleet reward over 16 episodes, acting greedily with the trained network or at random."""
    rng = np.random.default_rng(123)
    (obs, _), total, done = env.reset(seed=0), np.zeros(env.n_envs), False
    n = env.n_envs * env.n_auv
    features = trainer.online.encode_global(trainer.global_frames).detach()
    hidden = trainer.online.initial_hidden(n)
    while not done:
        with torch.no_grad():
            q, hidden = trainer.online.step(features, obs, hidden)
        actions = q.argmax(-1).numpy() if greedy else rng.integers(0, N_ACTIONS, n)
        obs, reward, terminated, _, _ = env.step(actions.reshape(env.n_envs, env.n_auv))
        done = terminated.all()
        total += reward.sum(axis=1)
    return float(total.mean())


def test_evaluations_leave_training_unchanged():
    runs = []
    for evaluate in (False, True):
        trainer = Trainer(tiny_env(), tiny_config(action_mask=True, update_every=40), seed=2)
        rows = [row for _ in range(3) for row in trainer.train_round(evaluate=evaluate)]
        runs.append((rows, trainer.online.state_dict()))
    assert [r.fleet_reward for r in runs[0][0]] == [r.fleet_reward for r in runs[1][0]]
    assert all(np.isnan(r.eval_reward) for r in runs[0][0]) and np.isfinite(runs[1][0][-1].eval_reward)
    for name, tensor in runs[0][1].items():
        assert torch.equal(tensor, runs[1][1][name]), name


def test_masked_acting_never_picks_a_blocked_move():
    trainer = Trainer(tiny_env(), tiny_config(action_mask=True, epsilon_initial=1.0, epsilon_final=1.0), seed=0)
    _, _, sequences = trainer.play_round()
    masks = np.unpackbits(sequences["masks"], axis=-1, count=N_ACTIONS).astype(bool)  # [N, T+1, A]
    taken = np.take_along_axis(masks[:, :-1], sequences["actions"][..., None].astype(int), axis=-1)
    assert taken.all() and not masks.all()  # some moves were blocked, none of them was taken


def test_auto_precision_is_bfloat16_only_where_the_cpu_runs_it(monkeypatch):
    import pytest
    import torch

    from auvplan.agents import trainer as module
    from auvplan.errors import ConfigError

    cpu = torch.device("cpu")
    assert module.resolve_precision("auto", cpu) == ("bfloat16" if module.bf16_supported(cpu) else "float32")
    monkeypatch.setattr(module, "bf16_supported", lambda device: False)
    assert module.resolve_precision("auto", cpu) == "float32" and module.resolve_precision("float32", cpu) == "float32"
    with pytest.raises(ConfigError, match="precision: bfloat16 is not supported on this CPU"):
        module.resolve_precision("bfloat16", cpu)


def test_phase_timers_see_every_phase_and_change_nothing():
    from benchmarks.throughput import PhaseClock

    runs = []
    for clock in (None, PhaseClock()):
        trainer = Trainer(tiny_env(), tiny_config(action_mask=True, update_every=40), seed=3)
        trainer.clock = clock
        rows = [row for _ in range(3) for row in trainer.train_round(evaluate=True)]
        runs.append(([(r.fleet_reward, r.loss, r.eval_reward) for r in rows], trainer.online.state_dict()))
    assert runs[0][0] == runs[1][0]
    for name, tensor in runs[0][1].items():
        assert torch.equal(tensor, runs[1][1][name]), name
    assert set(clock.seconds) == {"env", "act", "replay", "update", "eval"} and min(clock.seconds.values()) > 0


def test_phase_clock_is_exclusive_and_eval_counts_whole():
    from benchmarks.throughput import PhaseClock

    ticks = iter(range(100))
    clock = PhaseClock(now=lambda: float(next(ticks)))
    with clock.phase("act"):  # 0
        with clock.phase("env"):  # 1 … 2: not act's
            pass
    with clock.phase("eval"):  # 4 … 5, inner phases not timed
        with clock.phase("env"):
            pass
    assert dict(clock.seconds) == {"act": 2.0, "env": 1.0, "eval": 1.0}


def test_the_planner_replays_the_evaluation_exactly(tmp_path):
    """An ε = 0 evaluation is the rollout `auvplan plan` makes with those weights (trainer: layer stacks made once;
    planner: stacked on the fly), so best.pt's score is the planner's reward."""
    from auvplan.agents import checkpoint
    from auvplan.planners import rollout
    from auvplan.planners.learned import LearnedPlanner

    trainer = Trainer(tiny_env(), tiny_config(action_mask=True), seed=1)
    for _ in range(2):
        trainer.train_round()
    score = trainer.evaluate()
    path = checkpoint.save(tmp_path / "best.pt", {"model_kwargs": trainer.online.kwargs, "n_auv": 2, "config": {"action_mask": True},
                                                  "trainer": {"online": trainer.online.state_dict()}})
    env = tiny_env(1)
    assert np.nansum(rollout(env, LearnedPlanner(path, env)).track["reward"]) == pytest.approx(score, abs=1e-9)


def test_fully_guided_exploration_plays_the_reward_s_one_step_greedy():
    trainer = Trainer(tiny_env(1), tiny_config(epsilon_initial=1.0, epsilon_final=1.0, guided_exploration=1.0), seed=0)
    _, _, sequences = trainer.play_round()
    env = tiny_env(1)
    env.reset(seed=trainer.env_seed)
    for step in range(env.steps):  # every move is the greedy of the training reward, AUVs in turn
        expected = env.candidate_rewards(sequential=True).argmax(axis=-1)
        np.testing.assert_array_equal(sequences["actions"][:, step], expected[0])
        env.step(expected)
    uniform = Trainer(tiny_env(1), tiny_config(epsilon_initial=1.0, epsilon_final=1.0), seed=0).play_round()[2]["actions"]
    assert not np.array_equal(uniform, sequences["actions"])


def test_guided_exploration_is_a_share_of_the_exploratory_moves():
    trainer = Trainer(tiny_env(4), tiny_config(epsilon_initial=1.0, epsilon_final=1.0, guided_exploration=0.5), seed=0)
    fleet, _, _ = trainer.play_round()
    guided = Trainer(tiny_env(4), tiny_config(epsilon_initial=1.0, epsilon_final=1.0, guided_exploration=1.0), seed=0).play_round()[0]
    uniform = Trainer(tiny_env(4), tiny_config(epsilon_initial=1.0, epsilon_final=1.0), seed=0).play_round()[0]
    assert np.mean(uniform) < np.mean(fleet) < np.mean(guided)  # half the moves greedy: between uniform and fully guided


@pytest.mark.parametrize("share", [-0.1, 1.5])
def test_guided_exploration_outside_zero_to_one_is_refused(share):
    from auvplan.errors import ConfigError

    with pytest.raises(ConfigError, match=r"guided_exploration: must be in \[0, 1\]"):
        tiny_config(guided_exploration=share)


@pytest.mark.parametrize(("cores", "load", "threads"), [(1, 0.0, 1), (2, 0.0, 1), (2, 5.0, 1), (8, 0.3, 8), (8, 5.2, 3), (8, 20.0, 1), (16, 3.6, 12)])
def test_auto_threads_are_one_on_two_cores_else_the_free_ones(cores, load, threads):
    assert auto_threads(cores, load) == threads
