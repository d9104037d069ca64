"""The whole pipeline on a tiny configuration, through the CLI: synth → prep → train → plan →
assimilate → report, as `make demo` runs it (and as users will)."""

import json
from dataclasses import asdict

import pytest
import yaml
from typer.testing import CliRunner

from auvplan.schema import plain
from tests.agents.conftest import tiny_config

runner = CliRunner()


def cli(*args):
    result = runner.invoke(app_, [str(a) for a in args])
    assert result.exit_code == 0, result.output
    return result.output


from auvplan.cli import app as app_  # noqa: E402


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    root = tmp_path_factory.mktemp("pipeline")
    cli("synth", root / "ocean", "--resolution", "0.5", "--layers", "8", "--members", "6", "--seed", "1")
    cli("prep", root / "ocean" / "forecast.nc", "--currents", root / "ocean" / "currents.nc", "-o", root / "field.nc")
    scenario = root / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"name": "tiny", "currents": True,
                                        "fleet": {"heading_deg": 180.0, "starts": [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]}}))
    config = root / "train.yaml"
    config.write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=8, n_envs=4)))))
    compare = []
    for seed in (0, 1):
        run = root / "runs" / f"gru-{seed}"
        cli("train", "--field", root / "field.nc", "--scenario", scenario, "--config", config, "--seed", seed, "--device", "cpu", "-o", run)
        for how, value in (("--checkpoint", run / "checkpoint.pt"), ("--planner", "random")):
            name = root / "paths" / f"{'learned' if how == '--checkpoint' else 'random'}-{seed}.nc"
            name.parent.mkdir(exist_ok=True)
            cli(
                "plan",
                "--field",
                root / "field.nc",
                "--scenario",
                scenario,
                how,
                value,
                "--seed",
                seed,
                "--truth",
                root / "ocean" / "truth.nc",
                "-o",
                name,
            )
            compare.append(name)
    cli("assimilate", "--prior", root / "ocean" / "ensemble.nc", "--truth", root / "ocean" / "truth.nc", "--method", "letkf",
        "--obs", compare[1], *[arg for path in (compare[0], compare[2], compare[3]) for arg in ("--compare", path)], "-o", root / "analysis.nc")
    output = cli("report", root, "-o", root / "report")
    return root, output


def test_the_report_has_every_figure_and_table(pipeline):
    root, output = pipeline
    assert "report.md" in output
    names = {p.name for p in (root / "report").glob("*.png")}
    assert {"rewards_tiny.png", "field.png", "paths_tiny.png", "paths3d_tiny.png", "rmse_by_planner.png", "rmse_by_fleet.png"} <= names
    report = (root / "report" / "report.md").read_text()
    for heading in ("Table 3", "Table 5", "Table 7"):
        assert heading in report
    assert "| tiny | GE-D3QN (gradient) (n=2) |" in report  # two seeds, one row, mean ± CI; learned planners carry their reward
    assert "| GE-D3QN (gradient) | " in report and " ± " in report
    assert "0.4718, 0.4697, 0.4659" in report  # the paper's numbers beside ours
    analysis = json.loads(__import__("xarray").open_dataset(root / "analysis.nc").attrs["compare"])
    assert [entry["planner"] for entry in analysis] == ["random", "GE-D3QN", "GE-D3QN", "random"]
    assert {entry["seed"] for entry in analysis} == {0, 1}


def test_report_needs_something_to_report(tmp_path):
    result = runner.invoke(app_, ["report", str(tmp_path), "-o", str(tmp_path / "r")])
    assert result.exit_code == 2 and "no training runs, paths, analyses or cycles" in result.output
