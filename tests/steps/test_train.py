"""auvplan train end to end: files, exact resume, signals, checkpoints and their errors."""

import csv
import json
import os
import signal
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest
import torch
import yaml
from typer.testing import CliRunner

from auvplan.agents import checkpoint
from auvplan.cli import app
from auvplan.errors import ConfigError, InputError, OutputError
from auvplan.schema import plain
from auvplan.steps import train
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config


@pytest.fixture
def inputs(tmp_path):
    field = tmp_path / "field.nc"
    east_is_better_field().to_netcdf(field)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    config = tmp_path / "train.yaml"
    config.write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=12, checkpoint_every=4)))))
    return field, scenario, config


def read_log(run_dir):
    with open(run_dir / train.LOG) as handle:
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(handle)]


def test_run_writes_checkpoint_log_and_config(tmp_path, inputs):
    field, scenario, config = inputs
    result = train.run(field, scenario, tmp_path / "run", config_path=config, agent="lstm", episodes=6, seed=1, device="cpu")
    assert result.episodes == 6 and result.stopped_by is None
    rows = read_log(tmp_path / "run")
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5, 6]  # 6 is not a multiple of n_envs=4: the last round plays 2
    payload = torch.load(result.checkpoint, weights_only=True)  # plain types and state_dicts only
    assert payload["format"] == checkpoint.FORMAT and payload["agent"] == "LE-D3QN"
    assert payload["model_kwargs"]["network"]["core"] == "lstm" and payload["n_auv"] == 2
    assert payload["trainer"]["counters"]["episodes"] == 6
    assert yaml.safe_load((tmp_path / "run" / train.CONFIG).read_text())["network"]["core"] == "lstm"
    record = checkpoint.load(result.checkpoint).record  # the typed record of the same file
    assert (record.agent, record.core, record.n_auv, record.seed, record.episodes) == ("LE-D3QN", "lstm", 2, 1, 6)
    assert record.config.network.core == "lstm" and record.scenario.n_auv == 2 and record.sampling == "gradient"
    assert record.precision == record.config.precision and record.masked == record.config.action_mask
    net = checkpoint.load(result.checkpoint).network()
    assert sum(p.numel() for p in net.parameters()) > 0


def test_interrupted_and_resumed_run_equals_an_uninterrupted_one(tmp_path, inputs):
    field, scenario, config = inputs
    straight = train.run(field, scenario, tmp_path / "straight", config_path=config, seed=3, device="cpu")
    train.run(field, scenario, tmp_path / "split", config_path=config, episodes=4, seed=3, device="cpu")
    with pytest.raises(OutputError, match="--resume"):
        train.run(field, scenario, tmp_path / "split", config_path=config, seed=3, device="cpu")
    resumed = train.run(field, scenario, tmp_path / "split", episodes=12, resume=True, device="cpu")  # the total
    assert straight.episodes == resumed.episodes == 12
    assert read_log(tmp_path / "straight") == read_log(tmp_path / "split")
    a, b = (torch.load(r.checkpoint, weights_only=True)["trainer"] for r in (straight, resumed))
    for which in ("online", "target"):
        for name in a[which]:
            assert torch.equal(a[which][name], b[which][name]), name
    assert a["counters"]["updates"] == b["counters"]["updates"] > 0


def test_sigint_saves_a_checkpoint_and_resume_finishes_the_same(tmp_path, inputs):
    field, scenario, config = inputs

    def interrupt_after_first_round(trainer, rows):
        if trainer.episodes == 4:
            os.kill(os.getpid(), signal.SIGINT)

    stopped = train.run(field, scenario, tmp_path / "run", config_path=config, seed=3, device="cpu", on_round=interrupt_after_first_round)
    assert stopped.stopped_by == signal.SIGINT and stopped.episodes == 4
    assert torch.load(stopped.checkpoint, weights_only=True)["trainer"]["counters"]["episodes"] == 4
    train.run(field, scenario, tmp_path / "run", resume=True, device="cpu")
    straight = train.run(field, scenario, tmp_path / "straight", config_path=config, seed=3, device="cpu")
    assert read_log(tmp_path / "run") == read_log(straight.run_dir)


def checkpoint_tensors(result) -> dict[str, torch.Tensor]:
    """Every tensor of a run's checkpoint.pt (weights, optimiser state, replay), by its path in the file."""
    out = {}

    def walk(value, key):
        if isinstance(value, torch.Tensor):
            out[key] = value
        elif isinstance(value, dict):
            for k, v in value.items():
                walk(v, f"{key}.{k}")
        elif isinstance(value, list | tuple):
            for i, v in enumerate(value):
                walk(v, f"{key}[{i}]")

    walk(torch.load(result.checkpoint, weights_only=True)["trainer"], "trainer")
    return out


def test_a_run_beside_busy_processes_writes_the_same_checkpoint(tmp_path, inputs):
    """The same seed and threads give the same run whatever else the cores do (two threads: split reductions)."""
    field, _, config = inputs
    scenario = tmp_path / "short.yaml"  # 5 moves an episode: two threads wait for the busy cores at every operation
    scenario.write_text(yaml.safe_dump({"steps": 5, "fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    kwargs = dict(config_path=config, episodes=8, seed=5, device="cpu", threads=2)
    quiet = train.run(field, scenario, tmp_path / "quiet", **kwargs)
    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])]  # one per core would make the test slow, not stricter
    try:
        loaded = train.run(field, scenario, tmp_path / "busy", **kwargs)
    finally:
        for process in busy:
            process.kill()
            process.wait()
    a, b = checkpoint_tensors(quiet), checkpoint_tensors(loaded)
    assert a.keys() == b.keys() and any(".online." in key for key in a)
    assert [key for key in a if not torch.equal(a[key], b[key])] == []
    assert read_log(quiet.run_dir) == read_log(loaded.run_dir) and quiet.gradient_steps == loaded.gradient_steps > 0
    assert json.loads((loaded.run_dir / train.RUN).read_text())["threads"] == 2


def test_threads_are_chosen_recorded_and_kept_on_resume(tmp_path, inputs, monkeypatch):
    field, scenario, config = inputs
    monkeypatch.setattr("auvplan.agents.runs.free_cores", lambda: (8, 5.2))  # 8 cores at load 5.2: 3 left
    train.run(field, scenario, tmp_path / "run", config_path=config, episodes=4, device="cpu")
    assert json.loads((tmp_path / "run" / train.RUN).read_text())["threads"] == 3
    assert yaml.safe_load((tmp_path / "run" / train.CONFIG).read_text())["threads"] == 3
    monkeypatch.setattr("auvplan.agents.runs.free_cores", lambda: (8, 0.0))
    before = torch.get_num_threads()
    resumed = train.run(field, scenario, tmp_path / "run", episodes=8, resume=True, device="cpu")
    assert checkpoint.load(resumed.checkpoint).record.config.threads == 3  # the run's own threads, not a new choice
    assert torch.get_num_threads() == before  # the process's setting is restored after the run


def test_resume_checks_the_inputs(tmp_path, inputs):
    field, scenario, config = inputs
    train.run(field, scenario, tmp_path / "run", config_path=config, episodes=4, device="cpu")
    with pytest.raises(ConfigError, match="trains 'gru'"):
        train.run(field, scenario, tmp_path / "run", agent="rnn", resume=True)
    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({"fleet": {"starts": [[113.0, 18.0, 5], [113.5, 18.0, 5]]}}))
    with pytest.raises(InputError, match="another scenario"):
        train.run(field, other, tmp_path / "run", resume=True)
    with pytest.raises(InputError, match="no such checkpoint"):
        train.run(field, scenario, tmp_path / "nothing", resume=True)


def test_checkpoint_of_another_grid_or_fleet_is_refused(tmp_path, inputs):
    field, scenario, config = inputs
    result = train.run(field, scenario, tmp_path / "run", config_path=config, episodes=4, device="cpu")
    loaded = checkpoint.load(result.checkpoint)
    with pytest.raises(InputError, match="trained on a field of shape"):
        loaded.check_compatible((3, 10, 20, 31), 2)
    with pytest.raises(InputError, match="trained for 2 AUVs"):
        loaded.check_compatible(loaded.record.model_kwargs.global_shape, 5)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign"])
def test_corrupt_checkpoint_is_a_clear_error(tmp_path, inputs, damage):
    field, scenario, config = inputs
    result = train.run(field, scenario, tmp_path / "run", config_path=config, episodes=4, device="cpu")
    data = result.checkpoint.read_bytes()
    if damage == "truncate":
        result.checkpoint.write_bytes(data[: len(data) // 2])
    elif damage == "garbage":
        result.checkpoint.write_bytes(b"not a checkpoint at all")
    else:
        torch.save({"weights": torch.zeros(2)}, result.checkpoint)
    runner = CliRunner()
    args = ["train", "--field", str(field), "--scenario", str(scenario), "-o", str(tmp_path / "run"), "--resume"]
    outcome = runner.invoke(app, args)
    assert outcome.exit_code == 2, outcome.output
    assert "checkpoint" in outcome.output and "Traceback" not in outcome.output


@pytest.mark.parametrize(
    "text, message",
    [("batch_sise: 32\n", "batch_sise: unknown key"), ("gamma: high\n", "gamma: expected float"),
     ("network: {core: transformer}\n", "network.core: must be one of"), ("network: {hidden: 1.5}\n", "network.hidden: expected int"),
     ("update_every: 0\n", "update_every: must be at least 1"), ("batch_reuse: 0\n", "batch_reuse: must be at least 1"),
     ("precision: float16\n", "precision: must be one of"), ("network: {global_downsample: avg}\n", "network.global_downsample: must be one of")],
)
def test_bad_training_config(tmp_path, inputs, text, message):
    field, scenario, _ = inputs
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    outcome = CliRunner().invoke(app, ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(bad), "-o", str(tmp_path / "r")])
    assert outcome.exit_code == 2 and message in outcome.output and "bad.yaml" in outcome.output
    assert not (tmp_path / "r" / train.CHECKPOINT).exists()


def test_cli_trains_each_agent(tmp_path, inputs):
    field, scenario, config = inputs
    for agent in ("gru", "lstm", "rnn", "none"):
        outcome = CliRunner().invoke(app, ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(config),
                                           "--agent", agent, "--episodes", "4", "-o", str(tmp_path / agent), "--device", "cpu"])
        assert outcome.exit_code == 0, outcome.output
        assert checkpoint.load(tmp_path / agent / train.CHECKPOINT).record.core == agent


def test_cli_threads_option(tmp_path, inputs):
    field, scenario, config = inputs
    base = ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(config), "--episodes", "4", "--device", "cpu"]
    outcome = CliRunner().invoke(app, [*base, "--threads", "2", "-o", str(tmp_path / "run")])
    assert outcome.exit_code == 0, outcome.output
    assert json.loads((tmp_path / "run" / train.RUN).read_text())["threads"] == 2
    outcome = CliRunner().invoke(app, [*base, "--threads", "0", "-o", str(tmp_path / "zero")])
    assert outcome.exit_code == 2 and "--threads" in outcome.output and not (tmp_path / "zero").exists()


def test_no_run_folder_is_left_by_bad_input(tmp_path, inputs):
    field, scenario, _ = inputs
    bad = tmp_path / "bad.yaml"
    for text in ("learning_rate: -1\n", "target_update_every: 0\n", "network: {hidden: 0}\n", "batch_reuse: 0\n"):
        bad.write_text(text)
        outcome = CliRunner().invoke(
            app, ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(bad), "-o", str(tmp_path / "r")]
        )
        assert outcome.exit_code == 2, outcome.output
    outcome = CliRunner().invoke(app, ["train", "--field", str(field), "--scenario", str(scenario), "--device", "tpu", "-o", str(tmp_path / "r")])
    assert outcome.exit_code == 2 and "--device" in outcome.output
    assert not (tmp_path / "r").exists()


def test_bf16_where_unsupported_is_refused_before_training(tmp_path, inputs, monkeypatch):
    field, scenario, _ = inputs
    monkeypatch.setattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", lambda: False)
    bad = tmp_path / "bf16.yaml"
    bad.write_text("precision: bfloat16\n")
    outcome = CliRunner().invoke(app, ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(bad), "--device", "cpu",
                                       "-o", str(tmp_path / "r")])
    assert outcome.exit_code == 2 and "precision: bfloat16 is not supported" in outcome.output and outcome.output.count("error") == 1
    assert not (tmp_path / "r").exists()


def test_schedule_evaluations_and_best_policy(tmp_path, inputs):
    field, scenario, _ = inputs
    config = tmp_path / "sched.yaml"
    schedule = tiny_config(episodes=12, update_every=5, batch_reuse=2, eval_every=4, action_mask=True, n_step=2)
    config.write_text(yaml.safe_dump(plain(asdict(schedule))))
    outcome = CliRunner().invoke(app, ["train", "--field", str(field), "--scenario", str(scenario), "--config", str(config), "--device", "cpu",
                                       "-o", str(tmp_path / "run")])
    assert outcome.exit_code == 0, outcome.output
    rows = read_log(tmp_path / "run")
    # 4 envs × 20 moves = 80 environment steps per round: 16 minibatches × 2 reuses, from the round the replay holds 16 sequences
    steps = [int(r["gradient_steps"]) for r in rows]
    assert steps[3] == 0 and steps[7] == 32 and steps[11] == 64
    evals = [float(r["eval_reward"]) for r in rows]
    assert all(np.isfinite(evals[i]) == (i in (3, 7, 11)) for i in range(12))
    assert "64 gradient steps" in outcome.output and "best.pt" in outcome.output
    best = checkpoint.load(tmp_path / "run" / train.BEST)
    assert set(best.trainer) == {"online", "episode", "eval_reward"}  # a policy, not a resumable state
    assert best.trainer["eval_reward"] == max(evals[i] for i in (3, 7, 11))
    assert torch.load(tmp_path / "run" / train.BEST, weights_only=True)["format"] == checkpoint.FORMAT
