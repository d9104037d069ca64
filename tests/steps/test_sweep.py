"""auvplan sweep: a 2 × 2 grid on a local Ray, equal to direct runs, resumed, refused, reported."""

import csv
import json
import logging
import sys
from dataclasses import asdict

import pytest
import torch
import yaml
from typer.testing import CliRunner

from auvplan.agents import runs
from auvplan.agents.trainer import torch_threads
from auvplan.cli import app
from auvplan.errors import ConfigError, InputError
from auvplan.schema import plain
from auvplan.steps import report, sweep, train
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config

EPISODES = 8  # two rounds of n_envs=4: the second round learns (learning_starts=16 sequences)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """field.nc, tiny.yaml (scenario), train.yaml (12 episodes, overridden by the sweep's 8) in one folder."""
    folder = tmp_path_factory.mktemp("sweep_inputs")
    east_is_better_field().to_netcdf(folder / "field.nc")
    (folder / "tiny.yaml").write_text(yaml.safe_dump({"fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    (folder / "train.yaml").write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=12, checkpoint_every=4)))))
    return folder


def write_sweep(inputs, name="sweep.yaml", **overrides):
    """A sweep YAML beside the inputs, with paths relative to it."""
    data = {"field": "field.nc", "scenarios": ["tiny.yaml"], "agents": ["gru", "lstm"], "seeds": [0, 1],
            "episodes": EPISODES, "config": "train.yaml", "device": "cpu", "cpus_per_run": 1} | overrides
    path = inputs / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray (2 CPUs) for the module: sweep.run uses a Ray that is already up and leaves it running."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    yield ray
    ray.shutdown()


@pytest.fixture(scope="module")
def ray_sweep(ray_local, inputs, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep_out")
    return out, sweep.run(write_sweep(inputs), out)


def read_log(run_dir):
    with open(run_dir / train.LOG) as handle:
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(handle)]


def weights(run_dir):
    return torch.load(run_dir / train.CHECKPOINT, weights_only=True)["trainer"]


def assert_same_run(a, b):
    assert read_log(a) == read_log(b)
    wa, wb = weights(a), weights(b)
    counters = [{k: v for k, v in w["counters"].items() if k != "wall_time"} for w in (wa, wb)]
    assert counters[0] == counters[1] and counters[0]["updates"] > 0
    for which in ("online", "target"):
        for name in wa[which]:
            assert torch.equal(wa[which][name], wb[which][name]), (which, name)


def test_ray_sweep_writes_a_run_dir_per_run_that_report_reads(ray_sweep, tmp_path):
    out, result = ray_sweep
    assert [r.name for r in result.runs] == ["tiny/gru-s0", "tiny/gru-s1", "tiny/lstm-s0", "tiny/lstm-s1"]
    assert {r.status for r in result.runs} == {"done"} and {r.episodes for r in result.runs} == {EPISODES}
    for r in result.runs:
        assert (out / r.run_dir / train.CHECKPOINT).is_file() and r.run_dir == f"tiny/runs/{r.agent}-s{r.seed}"
    ledger = json.loads((out / sweep.SWEEP_FILE).read_text())
    assert ledger["format"] == sweep.FORMAT and ledger["summary"]["done"] == 4 and ledger["executor"]["mode"] == "ray"
    assert ledger["inputs"]["field"]["sha256"] and "torch" in ledger["versions"] and "ray" in ledger["executor"]
    runs = report.collect([out]).runs
    assert sorted((r["agent"], r["seed"]) for r in runs) == [("GE-D3QN", 0), ("GE-D3QN", 1), ("LE-D3QN", 0), ("LE-D3QN", 1)]
    text = report.run([out / "tiny"], tmp_path / "report").read_text()
    assert "4 training runs (seeds [0, 1])" in text and "rewards_" in text


def direct_run(inputs, run_dir, *, agent: str, episodes: int, seed: int) -> None:
    """``auvplan train`` on the sweep's inputs, with one torch thread like the sweep's cpus_per_run (results depend on it)."""
    with torch_threads(1):
        train.run(inputs / "field.nc", inputs / "tiny.yaml", run_dir, config_path=inputs / "train.yaml", agent=agent, episodes=episodes,
                  seed=seed, device="cpu")


def test_a_sweep_run_equals_a_direct_train_run(ray_sweep, inputs, tmp_path):
    out, _ = ray_sweep
    direct_run(inputs, tmp_path / "direct", agent="lstm", episodes=EPISODES, seed=1)
    assert_same_run(out / "tiny/runs/lstm-s1", tmp_path / "direct")


def test_rerun_skips_finished_runs_and_leaves_them_alone(ray_sweep, inputs):
    out, _ = ray_sweep
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != sweep.SWEEP_FILE}
    outcome = CliRunner().invoke(app, ["sweep", str(write_sweep(inputs)), "-o", str(out)])
    assert outcome.exit_code == 0, outcome.output
    assert outcome.output.count("skipped") == 8  # a line per run as it is recorded, and the table
    runs = json.loads((out / sweep.SWEEP_FILE).read_text())["runs"]
    assert {r["status"] for r in runs} == {"skipped"} and {r["episodes"] for r in runs} == {EPISODES}
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_interrupted_runs_are_completed_locally_like_on_ray(ray_sweep, inputs, tmp_path):
    out, _ = ray_sweep
    direct_run(inputs, tmp_path / "tiny/runs/gru-s0", agent="gru", episodes=4, seed=0)  # stopped after 4 of 8 episodes
    # gru-s1: stopped before its first checkpoint
    (tmp_path / "tiny/runs/gru-s1").mkdir(parents=True)
    (tmp_path / "tiny/runs/gru-s1" / train.CONFIG).write_text("episodes: 8\n")
    (tmp_path / "tiny/runs/gru-s1" / ".checkpoint.pt.x1y2.tmp").write_bytes(b"")  # left by a kill mid-write
    result = sweep.run(write_sweep(inputs, agents=["gru"]), tmp_path, local=True)
    assert [(r.status, r.episodes) for r in result.runs] == [("resumed", EPISODES), ("done", EPISODES)]
    for seed in (0, 1):
        assert_same_run(tmp_path / f"tiny/runs/gru-s{seed}", out / f"tiny/runs/gru-s{seed}")


def test_failed_runs_do_not_stop_the_others_and_exit_2(inputs, tmp_path, monkeypatch):
    def fake_train(inputs, run_dir, options, *, resume, restart):
        if options.seed == 1:
            raise InputError(f"{run_dir}: something the user can fix")
        if options.seed == 2:
            raise ZeroDivisionError("a bug")
        return train.TrainResult(run_dir, options.episodes, run_dir / train.CHECKPOINT, None)

    monkeypatch.setattr(runs, "run", fake_train)  # what every sweep run calls
    (tmp_path / "tiny/runs/gru-s3").mkdir(parents=True)
    (tmp_path / "tiny/runs/gru-s3" / train.CHECKPOINT).write_bytes(b"not a checkpoint")
    (tmp_path / "tiny/runs/gru-s4").mkdir(parents=True)
    (tmp_path / "tiny/runs/gru-s4" / "notes.txt").write_text("mine")
    config = write_sweep(inputs, "failing.yaml", agents=["gru"], seeds=[0, 1, 2, 3, 4, 5])
    outcome = CliRunner().invoke(app, ["sweep", str(config), "-o", str(tmp_path), "--local"])
    assert outcome.exit_code == 2, outcome.output
    assert "4 of 6 runs failed" in outcome.output and "Traceback" not in outcome.output
    statuses = json.loads((tmp_path / sweep.SWEEP_FILE).read_text())["runs"]
    assert [r["status"] for r in statuses] == ["done", "failed", "failed", "failed", "failed", "done"]
    assert "something the user can fix" in statuses[1]["error"] and statuses[2]["error"] == "internal error: ZeroDivisionError: a bug"
    assert "not a readable checkpoint" in statuses[3]["error"] and "notes.txt" in statuses[4]["error"]
    assert (tmp_path / "tiny/runs/gru-s3" / train.CHECKPOINT).read_bytes() == b"not a checkpoint"


@pytest.mark.parametrize(
    "overrides, message",
    [({"agent": ["gru"]}, "agent: unknown key"), ({"agents": ["gru", "transformer"]}, "agents[1]: 'transformer' is not an agent"),
     ({"agents": []}, "agents: the grid needs at least one entry"), ({"seeds": [0, "one"]}, "seeds[1]: expected int"),
     ({"seeds": [1, 1]}, "seeds[1]: '1' appears twice"), ({"scenarios": ["missing.yaml"]}, "scenarios[0]: missing.yaml: no such file"),
     ({"episodes": 0}, "episodes: must be at least 1"), ({"device": "tpu"}, "device: must be one of"),
     ({"cpus_per_run": 0}, "cpus_per_run: must be positive"), ({"device": "cuda"}, "device: cuda on Ray needs gpus_per_run")],
)
def test_bad_sweep_config_is_one_line_and_exit_2(inputs, tmp_path, overrides, message):
    config = write_sweep(inputs, "bad.yaml", **overrides)
    outcome = CliRunner().invoke(app, ["sweep", str(config), "-o", str(tmp_path / "out")])
    assert outcome.exit_code == 2, outcome.output
    assert message in outcome.output and "bad.yaml" in outcome.output
    assert len(outcome.output.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_bad_options_and_missing_ray_are_one_line(inputs, tmp_path, monkeypatch):
    config = write_sweep(inputs)
    for args, message in ((["--local", "--address", "auto"], "choose one"), (["--local", "--workers", "2"], "--workers sizes a local Ray")):
        outcome = CliRunner().invoke(app, ["sweep", str(config), "-o", str(tmp_path / "out"), *args])
        assert outcome.exit_code == 2 and message in outcome.output, outcome.output
    monkeypatch.setitem(sys.modules, "ray", None)  # as if ray were not installed
    outcome = CliRunner().invoke(app, ["sweep", str(config), "-o", str(tmp_path / "out")])
    assert outcome.exit_code == 2 and "pip install 'auvplan[ray]'" in outcome.output, outcome.output
    assert not (tmp_path / "out").exists()


def test_a_run_larger_than_the_ray_cluster_is_refused(ray_local, inputs, tmp_path):
    with pytest.raises(ConfigError, match=r"cpus_per_run: 4 per run, but Ray has 2"):
        sweep.run(write_sweep(inputs, cpus_per_run=4), tmp_path)
