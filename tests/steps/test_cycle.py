"""auvplan cycle with K = 2 on a tiny two-window ocean."""

import csv

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from auvplan.cli import app
from auvplan.da.observe import Sensor
from auvplan.da.window import Observations, Settings, no_observations, run_window
from auvplan.errors import ConfigError, InputError
from auvplan.loaders import load_prior, truth_on
from auvplan.ocean.synth import SynthConfig
from auvplan.stats import cycle_summary
from auvplan.steps import cycle
from auvplan.steps import report as report_step
from auvplan.steps import synth as synth_step

STARTS = [[116.5, 16.0, 3], [116.5, 17.0, 4], [116.5, 18.0, 3]]


@pytest.fixture(scope="module")
def two_windows(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cycle")
    synth_step.run(folder / "ocean", SynthConfig(seed=1, resolution=0.5, layers=6, members=6, hours=240.0))  # 0 … 160 m: every layer has spread
    scenario = folder / "fleet.yaml"
    scenario.write_text(yaml.safe_dump({"name": "tiny", "currents": True, "fleet": {"heading_deg": 180.0, "starts": STARTS}}))
    return folder, scenario


def test_two_cycles_from_the_cli(two_windows):
    folder, scenario = two_windows
    result = CliRunner().invoke(app, ["cycle", "--ocean", str(folder / "ocean"), "--scenario", str(scenario), "--planner", "greedy",
                                      "--method", "letkf", "--cycles", "2", "-o", str(folder / "out")])
    assert result.exit_code == 0, result.output
    with open(folder / "out" / "cycles.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["cycle"], r["strategy"], r["seed"]) for r in rows] == [("0", "random", "0"), ("1", "random", "0"), ("0", "greedy", "0"),
                                                                       ("1", "greedy", "0"), ("0", "no observations", ""),
                                                                       ("1", "no observations", "")]
    assert all(float(r["spread_forecast"]) > 0 for r in rows)
    printed = [line.split("│")[1:3] for line in result.stdout.splitlines() if line.startswith("│") and "window" not in line]
    assert [(w.strip(), s.strip()) for w, s in printed] == [("0", "random"), ("1", "random"), ("0", "greedy"), ("1", "greedy"),
                                                            ("0", "no observations"), ("1", "no observations")]  # as cycles.csv numbers them
    by = {(r["strategy"], r["cycle"]): (float(r["rmse_forecast"]), float(r["rmse_analysis"])) for r in rows}
    for strategy in ("greedy", "random"):
        assert by[(strategy, "0")][1] < by[(strategy, "0")][0]  # assimilating helps in the window
        assert by[(strategy, "0")][0] == pytest.approx(by[("no observations", "0")][0])  # the first forecast is the prior
        assert by[(strategy, "1")][0] != pytest.approx(by[("no observations", "1")][0])  # the analysis shaped the next forecast
    assert (folder / "out" / "cycles.png").stat().st_size > 0


def test_the_ocean_must_cover_the_cycles(two_windows):
    folder, scenario = two_windows
    with pytest.raises(InputError, match="--cycles 3 needs 61"):
        cycle.run(folder / "ocean", scenario, folder / "out3", cycles=3, planners=["random"])


def test_info_greedy_cycles_on_each_window_s_ensemble(two_windows):
    folder, scenario = two_windows
    rows = cycle.run(folder / "ocean", scenario, folder / "out-info", cycles=2, planners=["info-greedy"])
    mine = [r for r in rows if r.strategy == "info-greedy"]
    assert [(r.cycle, r.strategy) for r in mine] == [(0, "info-greedy"), (1, "info-greedy")]
    assert mine[0].rmse_analysis < mine[0].rmse_forecast  # the tables came from the window's members and the fleet sampled


def test_several_planners_and_seeds_share_the_truth_and_the_references(two_windows):
    folder, scenario = two_windows
    rows = cycle.run(folder / "ocean", scenario, folder / "out-many", cycles=2, planners=["lawnmower", "greedy"], seeds=[0, 1])
    assert [(r.strategy, r.seed) for r in rows if r.cycle == 0] == [("random", 0), ("lawnmower", 0), ("greedy", 0), ("random", 1),
                                                                    ("lawnmower", 1), ("greedy", 1), ("no observations", None)]
    first = {r.seed: r.rmse_forecast for r in rows if r.cycle == 0 and r.seed is not None}
    assert first[0] == first[1]  # window 0's forecast is the prior, whatever the seed
    table = {(row["strategy"], row["cycle"]): row for row in cycle_summary(rows)}
    lawn = [r for r in rows if r.strategy == "lawnmower" and r.cycle == 1]
    rand = {r.seed: r.rmse_analysis for r in rows if r.strategy == "random" and r.cycle == 1}
    expected = np.mean([100 * (rand[r.seed] - r.rmse_analysis) / rand[r.seed] for r in lawn])
    assert table[("lawnmower", 1)]["gain_over_random_percent"] == pytest.approx(expected) and table[("lawnmower", 1)]["seeds"] == 2
    assert np.isfinite(table[("greedy", 0)]["rmse_ci"]) and np.isnan(table[("random", 0)]["gain_over_random_percent"])
    assert (folder / "out-many" / "cycles_summary.csv").read_text().startswith("cycle,strategy,seeds,rmse_analysis")
    page = report_step.run([folder / "out-many"], folder / "report").read_text()  # auvplan report puts the loop on its page
    # the report reads cycles.csv back (RMSEs to 5 decimals): its figures are the summary of what the file holds
    gain = {(row["strategy"], row["cycle"]): row for row in cycle_summary(report_step._cycle_rows(folder / "out-many" / "cycles.csv"))}[
        ("lawnmower", 1)]
    assert "## The observe–assimilate cycle (out-many/cycles.csv)" in page and "![cycles](cycles.png)" in page
    assert f"| 1 | lawnmower | 2 | {gain['rmse_analysis']:.4f} ± {gain['rmse_ci']:.4f} | {gain['gain_over_random_percent']:.1f} ± " in page


@pytest.mark.parametrize("kwargs, message", [({"planners": []}, "at least one --planner"), ({"planners": ["greedy", "greedy"]}, "given twice"),
                                             ({"planners": ["greedy"], "seeds": [0, 0]}, "distinct")])
def test_bad_strategies_and_seeds_are_refused_before_anything_is_written(two_windows, kwargs, message):
    folder, scenario = two_windows
    with pytest.raises(ConfigError, match=message):
        cycle.run(folder / "ocean", scenario, folder / "refused", cycles=1, **kwargs)
    assert not (folder / "refused").exists()


def test_water_sampled_in_one_window_is_worth_less_in_the_next(two_windows):
    """Window 1's information tables come from its forecast members, which carry window 0's analysis: where the fleet
    sampled at the end of window 0, the first sample of window 1 reduces less error variance than in the free ensemble."""
    folder, _ = two_windows
    prior = load_prior(folder / "ocean" / "ensemble.nc", None, np.random.default_rng(0))
    truth = truth_on(prior, folder / "ocean" / "truth.nc")
    settings = Settings()
    first, second = cycle._window(prior, 0), cycle._window(prior, 1)
    lon, lat = np.full(6, 114.5), np.linspace(16.0, 18.5, 6)  # a north-south line of samples in the last frame of window 0
    when = np.full(6, first.time.values[-1])
    depth = np.full(6, float(prior.depth.values[1]))
    values = Sensor(noise=0.1).measure(cycle._window(truth, 0), when, depth, lat, lon, np.random.default_rng(1))
    analysis = run_window(first, Observations(when, depth, lat, lon, values), settings, np.random.default_rng(2))
    carried = run_window(second, no_observations(), settings, np.random.default_rng(3), initial_increment=analysis.final_increment,
                         keep_members=True)
    free = run_window(second, no_observations(), settings, np.random.default_rng(3), keep_members=True)
    gain = {name: cycle.window_field(result, second, settings).info_gain.isel(time=0, depth=1)
            for name, result in (("carried", carried), ("free", free))}
    near = {name: float(g.sel(lon=114.5, method="nearest").sel(lat=slice(16.0, 18.5)).mean()) for name, g in gain.items()}
    far = {name: float(g.sel(lon=112.5, method="nearest").sel(lat=slice(16.0, 18.5)).mean()) for name, g in gain.items()}
    assert near["carried"] < 0.8 * near["free"]  # the sampled water is worth less
    assert far["carried"] == pytest.approx(far["free"], rel=0.1)  # water 200 km away is not


def test_the_loop_on_dask_blocks_and_workers_equals_the_loop_in_memory(two_windows):
    folder, scenario = two_windows
    here = cycle.run(folder / "ocean", scenario, folder / "out-memory", cycles=2, planners=["lawnmower"], seeds=[0])
    base = ["cycle", "--ocean", str(folder / "ocean"), "--scenario", str(scenario), "--planner", "lawnmower", "--cycles", "2"]
    result = CliRunner().invoke(app, base + ["--workers", "2", "--chunks", "lat=4", "-o", str(folder / "out-dask")])
    assert result.exit_code == 0, result.output
    with open(folder / "out-dask" / "cycles.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["cycle"], r["strategy"]) for r in rows] == [(str(r.cycle), r.strategy) for r in here]
    for row, mine in zip(rows, here, strict=True):
        assert float(row["rmse_analysis"]) == pytest.approx(mine.rmse_analysis, abs=1e-5)  # cycles.csv keeps 5 decimals
        assert float(row["spread_forecast"]) == pytest.approx(mine.spread_forecast, abs=1e-5)


def test_a_learned_policy_is_fine_tuned_on_every_window(two_windows, tmp_path):
    from auvplan.files import write_netcdf
    from auvplan.steps import train

    folder, scenario = two_windows
    prior = load_prior(folder / "ocean" / "ensemble.nc", None, np.random.default_rng(0))
    members = cycle._window(prior, 0)
    write_netcdf(cycle.window_field(run_window(members, no_observations(), Settings(), np.random.default_rng(0)), members), tmp_path / "field.nc")
    config = tmp_path / "tiny.yaml"
    config.write_text(yaml.safe_dump({"episodes": 4, "n_envs": 2, "batch_size": 4, "learning_starts": 4, "eval_every": 2, "network": {
        "global_channels": [2, 4], "global_pool": [[1, 2, 2], [2, 2, 2]], "global_features": 8, "local_channels": [4], "local_features": 8,
        "hidden": 8, "fc": 8}}))
    train.run(tmp_path / "field.nc", scenario, tmp_path / "run", config_path=config, device="cpu")
    with pytest.raises(ConfigError, match="--train-minutes fine-tunes a --checkpoint's policy"):
        cycle.run(folder / "ocean", scenario, tmp_path / "refused", cycles=1, planners=["greedy"], train_minutes=1.0)
    rows = cycle.run(folder / "ocean", scenario, tmp_path / "out", cycles=2, checkpoints=[tmp_path / "run"], train_minutes=1e-4)
    tuned = [r for r in rows if r.strategy == "learned (fine-tuned)"]
    assert [r.cycle for r in tuned] == [0, 1] and all(r.rmse_analysis < r.rmse_forecast for r in tuned)
    result = CliRunner().invoke(app, ["cycle", "--ocean", str(folder / "ocean"), "--scenario", str(scenario), "--checkpoint",
                                      str(tmp_path / "run"), "--train-minutes", "-1", "-o", str(tmp_path / "cli")])
    assert result.exit_code == 2 and "--train-minutes" in result.output and not (tmp_path / "cli").exists()
