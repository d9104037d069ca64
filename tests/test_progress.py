"""Monitoring (issue #26, item 4): plain progress lines outside a terminal, and TensorBoard scalars of a training run."""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.schema import plain
from auvplan.steps import plan as plan_step
from tests.agents.conftest import TINY_SCENARIO, east_is_better_field, tiny_config

ROOT = Path(__file__).parents[1]
STARTS = [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]
runner = CliRunner()
TENTHS_ONLY = {"AUVPLAN_PROGRESS_SECONDS": "3600"}  # lines at each tenth only, however loaded the machine


def invoke(*args, env=None):
    return runner.invoke(app, [str(a) for a in args], env=env)


def lines_of(text: str, what: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith(f"{what}: ")]


def test_a_batch_job_log_gets_progress_lines_with_counts_and_an_eta(tmp_path):
    done = subprocess.run([sys.executable, "-m", "auvplan", "synth", str(tmp_path / "ocean"), "--resolution", "0.5", "--layers", "4",
                           "--members", "2", "--hours", "24"], cwd=ROOT, env=os.environ | {"PYTHONPATH": str(ROOT)} | TENTHS_ONLY,
                          capture_output=True, text=True, check=False)  # stderr a pipe, as in a batch job
    assert done.returncode == 0, done.stderr
    lines = lines_of(done.stderr, "synthetic ocean")
    assert lines[0].startswith("synthetic ocean: 1/8 stages (12 %), ") and "elapsed, ETA " in lines[0] and lines[0].endswith("· truth")
    assert lines[-1].startswith("synthetic ocean: done, 8/8 stages (100 %), ") and "ETA" not in lines[-1]
    assert len(lines) == 8 and "\x1b" not in done.stderr  # one line a stage (a tenth each, or more), no terminal codes
    assert "synthetic ocean in" in done.stdout  # the summary stays on stdout


def test_prep_prints_a_line_every_interval_and_assimilate_counts_frames(tiny_ocean_dir, tmp_path):
    field = tmp_path / "field.nc"
    result = invoke("prep", tiny_ocean_dir / "forecast.nc", "-o", field, env={"AUVPLAN_PROGRESS_SECONDS": "0.001"})
    assert result.exit_code == 0, result.output
    lines = lines_of(result.stderr, "preparing forecast.nc")
    assert len(lines) >= 2 and re.fullmatch(r"preparing forecast.nc: 0/6 stages \(0 %\), \d+:\d\d:\d\d elapsed( · reading)?", lines[0]), lines
    assert lines[-1].startswith("preparing forecast.nc: done, ")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"fleet": {"heading_deg": 180.0, "starts": STARTS}}))
    plan_step.run(field, scenario, tmp_path / "paths.nc", planner="random")
    result = invoke("assimilate", "--prior", tiny_ocean_dir / "ensemble.nc", "--obs", tmp_path / "paths.nc", "--compare", tmp_path / "paths.nc",
                    "--truth", tiny_ocean_dir / "truth.nc", "-o", tmp_path / "analysis.nc", env=TENTHS_ONLY)
    assert result.exit_code == 0, result.output
    lines = lines_of(result.stderr, "assimilating 2 path sets (lpf)")
    counted = [line for line in lines if "/42 frames" in line]
    assert counted == lines
    assert re.fullmatch(r"assimilating 2 path sets \(lpf\): \d+/42 frames \(\d+ %\), \d:\d\d:\d\d elapsed, ETA \d:\d\d:\d\d", counted[0]), lines
    assert lines[-1].startswith("assimilating 2 path sets (lpf): done, 42/42 frames (100 %)")
    assert len(counted) >= 10  # every tenth of the total


@pytest.fixture
def task(tmp_path) -> Path:
    east_is_better_field().to_netcdf(tmp_path / "field.nc")
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({"fleet": {"starts": TINY_SCENARIO["starts"], **TINY_SCENARIO["fleet"]}}))
    (tmp_path / "train.yaml").write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=8, eval_every=4, eval_episodes=2)))))
    return tmp_path


def train(task: Path, *extra):
    return invoke("train", "--field", task / "field.nc", "--scenario", task / "scenario.yaml", "--config", task / "train.yaml",
                  "-o", task / "run", "--device", "cpu", *extra, env=TENTHS_ONLY)


def test_training_prints_progress_lines_and_writes_tensorboard_scalars(task):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    result = train(task, "--tensorboard", task / "board")
    assert result.exit_code == 0, result.output
    lines = lines_of(result.stderr, "training")
    assert lines[0].startswith("training: 4/8 episodes (50 %), ") and "· episode 4 · fleet reward" in lines[0]
    assert lines[-1].startswith("training: done, 8/8 episodes (100 %)")
    events = EventAccumulator(str(task / "board"))
    events.Reload()
    tags = set(events.Tags()["scalars"])
    assert tags == {"episode/fleet_reward", "episode/reward_per_auv", "eval/fleet_reward", "train/loss", "train/epsilon",
                    "train/gradient_steps", "throughput/env_steps_per_s"}
    assert [e.step for e in events.Scalars("episode/fleet_reward")] == list(range(1, 9))
    assert [e.step for e in events.Scalars("eval/fleet_reward")] == [4, 8]
    logged = [float(row.split(",")[1]) for row in (task / "run" / "train_log.csv").read_text().splitlines()[1:]]
    assert [e.value for e in events.Scalars("episode/fleet_reward")] == pytest.approx(logged)


def test_tensorboard_without_its_package_is_refused_in_one_line_before_anything_is_written(task, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)  # import fails as when tensorboard is not installed
    result = train(task, "--tensorboard", task / "board")
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code == 2 and len(lines) == 1, result.output
    assert lines[0].startswith("error: --tensorboard:") and "pip install tensorboard" in lines[0]
    assert not (task / "run").exists() and not (task / "board").exists()


def test_a_command_cut_short_closes_without_an_eta_and_quiet_prints_nothing(capsys, monkeypatch):
    cli = importlib.import_module("auvplan.cli.app")
    monkeypatch.setenv("AUVPLAN_PROGRESS_SECONDS", "3600")
    with cli.progress("work", 10, "items") as bar:
        bar.update(completed=5, detail="half")  # then stopped, as train is by --max-minutes
    first, closing = capsys.readouterr().err.splitlines()
    assert re.fullmatch(r"work: 5/10 items \(50 %\), 0:00:\d\d elapsed, ETA 0:00:\d\d · half", first)
    assert re.fullmatch(r"work: done, 5/10 items \(50 %\), 0:00:\d\d elapsed · half", closing)
    with pytest.raises(RuntimeError), cli.progress("work", 10) as bar:
        bar.update(completed=9)
        raise RuntimeError("refused")
    assert [line for line in capsys.readouterr().err.splitlines() if "done" in line] == []  # no closing line after an error
    monkeypatch.setattr(cli.console, "quiet", True)
    with cli.progress("work", 10) as bar:
        bar.update(completed=10)
    assert capsys.readouterr().err == ""


def test_prep_with_an_ensemble_names_each_stage_and_its_summary_the_tables(tiny_ocean_dir, tmp_path):
    field = tmp_path / "field.nc"
    result = invoke("prep", tiny_ocean_dir / "forecast.nc", "-o", field, "--ensemble", tiny_ocean_dir / "ensemble.nc", "--frames", "5",
                    env=TENTHS_ONLY)
    assert result.exit_code == 0, result.output
    lines = lines_of(result.stderr, "preparing forecast.nc")
    stages = [line.rsplit(" · ", 1)[1] for line in lines[:-1]]
    assert stages == ["interpolate", "gradients", "rank-gauss", "currents", "information tables", "writing"], lines
    assert re.fullmatch(r"preparing forecast.nc: 1/7 stages \(14 %\), \d:\d\d:\d\d elapsed, ETA \d:\d\d:\d\d · interpolate", lines[0])
    assert lines[-1].startswith("preparing forecast.nc: done, 7/7 stages (100 %)")
    assert "information tables of 3 members" in result.stdout
    plain_run = invoke("prep", tiny_ocean_dir / "forecast.nc", "-o", tmp_path / "plain.nc", "--frames", "5", env=TENTHS_ONLY)
    assert "no information tables (prep with --ensemble" in plain_run.stdout
    assert "information tables" not in " ".join(lines_of(plain_run.stderr, "preparing forecast.nc"))


def test_verbose_prep_and_plan_say_more(tiny_ocean_dir, tmp_path):
    field = tmp_path / "field.nc"
    result = invoke("-v", "prep", tiny_ocean_dir / "forecast.nc", "-o", field, "--frames", "5", env=TENTHS_ONLY)
    assert result.exit_code == 0 and re.search(r"rank-gauss took \d+\.\d s", result.stderr), result.stderr
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"steps": 4, "fleet": {"heading_deg": 180.0, "starts": STARTS}}))
    quiet = invoke("plan", "--field", field, "--scenario", scenario, "--planner", "greedy", "-o", tmp_path / "p.nc", env=TENTHS_ONLY)
    assert quiet.exit_code == 0 and quiet.stderr == "", quiet.stderr  # a quick plan prints no progress lines
    loud = invoke("-v", "plan", "--field", field, "--scenario", scenario, "--planner", "greedy", "-o", tmp_path / "p.nc", "--overwrite",
                  env=TENTHS_ONLY)
    assert loud.exit_code == 0 and re.search(r"greedy: 3 AUVs × 4 steps on \S+, \d+\.\d\d s of planning", loud.stderr), loud.stderr


def test_info_rollout_reports_each_auv_of_each_step_in_a_log(tmp_path):
    from tests.env.conftest import make_field, with_ensemble
    from tests.planners.test_info_rollout import STARTS as ROLLOUT_STARTS

    field = tmp_path / "field.nc"
    with_ensemble(make_field(u=0.15, v=-0.05), n_members=8).to_netcdf(field)
    scenario = tmp_path / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"currents": True, "steps": 4, "fleet": {"starts": ROLLOUT_STARTS}}))
    result = invoke("plan", "--field", field, "--scenario", scenario, "--planner", "info-rollout", "--horizon", "1", "--candidates", "2",
                    "--score", "reward", "-o", tmp_path / "paths.nc", env={"AUVPLAN_PROGRESS_SECONDS": "0.0001"})
    assert result.exit_code == 0, result.output
    lines = lines_of(result.stderr, "planning (info-rollout)")
    counted = [line for line in lines if re.match(r"planning \(info-rollout\): \d+/12 moves", line)]
    counts = [int(re.match(r"planning \(info-rollout\): (\d+)/", line).group(1)) for line in counted]
    assert any(count % 3 for count in counts), lines  # lines between steps, after each AUV's move is chosen
    assert counts == sorted(counts) and any(line.endswith("· step 2/4, AUV 3/3") for line in counted), lines
    assert lines[-1].startswith("planning (info-rollout): done, 12/12 moves (100 %)") and "ETA" in counted[0]
