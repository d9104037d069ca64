"""auvplan assimilate on the synthetic ocean: the analysis beats the prior, more AUVs do better."""


import json
from dataclasses import replace

import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from auvplan import loaders
from auvplan.cli import app
from auvplan.contracts import scored_paths
from auvplan.da.methods import LocalParticleFilter, ParticleFilter, make_filter
from auvplan.da.observe import ObsModel
from auvplan.da.window import Settings
from auvplan.errors import ConfigError, InputError
from auvplan.steps import assimilate, plan
from tests.conftest import EXAMPLES, paths_v1


@pytest.fixture(scope="module")
def fleets(scs_files, tmp_path_factory):
    """Random paths of 7 AUVs sampled from the truth, and their first 3 and 5 as their own files."""
    folder = tmp_path_factory.mktemp("paths")
    seven = folder / "random7.nc"
    plan.run(scs_files["field"], EXAMPLES / "fleet7.yaml", seven, planner="random", truth=scs_files["truth"], seed=2)
    files = {7: seven}
    for k in (3, 5):
        files[k] = folder / f"random{k}.nc"
        xr.open_dataset(seven).isel(trajectory=slice(0, k)).to_netcdf(files[k])
    return files


@pytest.mark.parametrize("method", ["lpf", "letkf"])
def test_the_analysis_beats_the_prior(tmp_path, scs_files, fleets, method):
    settings = Settings(make_filter(method))
    scored = assimilate.run(scs_files["ensemble"], fleets[5], tmp_path / "a.nc", truth_path=scs_files["truth"], settings=settings)
    result = scored[0]
    assert result.record.score < result.record.score_prior
    analysis = xr.open_dataset(tmp_path / "a.nc")
    assert {
        "temp_mean",
        "temp_spread",
        "temp_prior_mean",
        "rmse_prior",
        "rmse_analysis",
        "ess",
        "obs_value",
        "obs_prior_mean",
        "obs_analysis_mean",
    } <= set(analysis.variables)
    assert analysis.attrs["score_analysis_degC"] == pytest.approx(result.record.score)
    assert analysis.ess.dims == ("time",) and analysis.obs_value.size == 5 * 21
    # the analysis moves towards the observations
    misfit = lambda name: np.nanmean(np.abs(analysis[name] - analysis.obs_value))  # noqa: E731
    assert misfit("obs_analysis_mean") < misfit("obs_prior_mean")


def test_more_auvs_do_better(tmp_path, scs_files, fleets):
    letkf = Settings(make_filter("letkf"))
    scored = assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", truth_path=scs_files["truth"], settings=letkf,
                            compare=[fleets[5], fleets[7]])
    scores = [s.record.score for s in scored]
    assert scores[0] > scores[1] > scores[2]
    assert len({s.record.score_prior for s in scored}) == 1  # the same prior and truth for all


def test_same_seed_same_file_and_propagation_matters(tmp_path, scs_files, fleets):
    for name in ("a.nc", "b.nc"):
        assimilate.run(scs_files["ensemble"], fleets[5], tmp_path / name, truth_path=scs_files["truth"], settings=Settings(), seed=4)
    xr.testing.assert_identical(xr.open_dataset(tmp_path / "a.nc").drop_attrs(), xr.open_dataset(tmp_path / "b.nc").drop_attrs())
    still = assimilate.run(
        scs_files["ensemble"], fleets[5], tmp_path / "c.nc", truth_path=scs_files["truth"], settings=Settings(propagation=False), seed=4
    )
    moved = xr.open_dataset(tmp_path / "a.nc")
    assert not np.allclose(xr.open_dataset(tmp_path / "c.nc").temp_mean, moved.temp_mean, equal_nan=True)
    assert still[0].record.score < still[0].record.score_prior


def test_a_single_forecast_is_perturbed_into_members(tmp_path, scs_files, fleets):
    scored = assimilate.run(
        scs_files["forecast"], fleets[5], tmp_path / "a.nc", truth_path=scs_files["truth"], settings=Settings(make_filter("letkf")), members=12
    )
    analysis = xr.open_dataset(tmp_path / "a.nc")
    assert analysis.attrs["members"] == 12 and scored[0].record.score < scored[0].record.score_prior


def test_the_cli_prints_the_comparison(tmp_path, scs_files, fleets):
    result = CliRunner().invoke(
        app,
        [
            "assimilate",
            "--prior",
            str(scs_files["ensemble"]),
            "--obs",
            str(fleets[3]),
            "--truth",
            str(scs_files["truth"]),
            "--compare",
            str(fleets[7]),
            "--method",
            "letkf",
            "-o",
            str(tmp_path / "a.nc"),
        ],
    )
    assert result.exit_code == 0, result.output
    assert "random3.nc" in result.output and "random7.nc" in result.output and "vs first" in result.output


def test_forecast_sampled_paths_scored_against_a_truth_are_warned_of(tmp_path, scs_files, caplog):
    forecast_paths = tmp_path / "forecast-sampled.nc"
    plan.run(scs_files["field"], EXAMPLES / "fleet3.yaml", forecast_paths, planner="random", seed=2)  # no truth: the forecast's values
    with caplog.at_level("WARNING", logger="auvplan.loaders"):
        assimilate.run(scs_files["ensemble"], forecast_paths, tmp_path / "a.nc", members=8, settings=Settings(make_filter("letkf")))
        assert not caplog.records  # no truth: nothing is scored, nothing to warn of
        assimilate.run(scs_files["ensemble"], forecast_paths, tmp_path / "b.nc", truth_path=scs_files["truth"], members=8,
                       settings=Settings(make_filter("letkf")))
    assert len(caplog.records) == 1 and "forecast-sampled.nc: its temp_obs sampled the forecast field" in caplog.text


def test_bad_inputs(tmp_path, scs_files, fleets):
    bare = tmp_path / "bare.nc"
    xr.open_dataset(fleets[3]).drop_vars("temp_obs").to_netcdf(bare)
    with pytest.raises(InputError, match="give --truth"):
        assimilate.run(scs_files["ensemble"], bare, tmp_path / "a.nc")
    with pytest.raises(InputError, match="not a valid paths file"):
        assimilate.run(scs_files["ensemble"], scs_files["truth"], tmp_path / "a.nc")
    with pytest.raises(InputError, match="has 8 members"):
        assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", members=50)
    with pytest.raises(ConfigError, match=r"unknown filter 'enkf' \(known: lpf, pf, letkf\)"):
        make_filter("enkf")
    result = CliRunner().invoke(app, ["assimilate", "--prior", str(tmp_path / "none.nc"), "--obs", str(fleets[3]), "-o", str(tmp_path / "a.nc")])
    assert result.exit_code == 2 and "no such file" in result.output
    assert not (tmp_path / "a.nc").exists()
    # samples are taken from the truth with noise when the paths carry no temp_obs
    scored = assimilate.run(scs_files["ensemble"], bare, tmp_path / "b.nc", truth_path=scs_files["truth"], settings=Settings(make_filter("letkf")))
    assert scored[0].observations.value.size == 3 * 21
    expected = {"planner": "random", "scenario": "fleet7", "n_auv": 3, "seed": 2, "currents": True, "obstacles": 0, "reward": "gradient",
                "obs_source": "truth"}
    assert {key: getattr(scored[0].record, key) for key in expected} == expected and scored[0].record.n_obs == 3 * 21


def test_a_paths_file_of_the_old_layout_assimilates_as_the_new(tmp_path, scs_files, fleets):
    old = tmp_path / "old.nc"
    paths_v1(xr.open_dataset(fleets[3])).to_netcdf(old)
    assert dict(xr.open_dataset(old).sizes) == {"auv": 3, "step": 21}
    assert dict(loaders.open_paths(old).sizes) == {"trajectory": 3, "obs": 21}
    letkf = Settings(make_filter("letkf"))
    new_scored, old_scored = (assimilate.run(scs_files["ensemble"], p, tmp_path / f"{p.stem}-a.nc", truth_path=scs_files["truth"], settings=letkf)[0]
                              for p in (fleets[3], old))
    assert replace(old_scored.record, paths="") == replace(new_scored.record, paths="") and old_scored.record.n_auv == 3
    np.testing.assert_array_equal(old_scored.observations.value, new_scored.observations.value)
    assert old_scored.record.score == new_scored.record.score


def test_no_propagation_analyses_frames_independently(tmp_path, scs_files, fleets):
    rng = np.random.default_rng(0)
    prior = loaders.load_prior(scs_files["ensemble"], None, rng)
    obs, _ = loaders.load_observations(fleets[3], None, ObsModel(0.1), rng)
    first = obs.frames(prior.time.values) == 0
    only_first = type(obs)(*(getattr(obs, f)[first] for f in ("time", "depth", "lat", "lon", "value")))
    from auvplan.da.window import run_window

    still = run_window(prior, only_first, Settings(propagation=False), np.random.default_rng(0))
    moved = run_window(prior, only_first, Settings(propagation=True), np.random.default_rng(0))
    change = lambda r: np.nanmax(np.abs(r.mean - r.prior_mean), axis=(1, 2, 3))  # noqa: E731
    assert change(still)[0] > 0.1 and np.all(change(still)[1:] < 1e-10)  # (means of the same members: rounding only)
    assert np.all(change(moved)[1:4] > 0)


@pytest.mark.parametrize("shift, message", [({"lon": 20.0}, "outside the prior's lon range"), ({"days": 30}, "outside the prior's window"),
                                             ({"depth": 9000.0}, "outside the prior's depth range")])
def test_samples_outside_the_domain_or_window(tmp_path, scs_files, fleets, shift, message):
    paths = xr.open_dataset(fleets[3]).load()
    if "lon" in shift:
        paths = paths.assign_coords(lon=paths.lon + shift["lon"])
    if "days" in shift:
        paths = paths.assign_coords(time=paths.time + np.timedelta64(shift["days"], "D"))
    if "depth" in shift:
        paths = paths.assign_coords(depth=paths.depth * 0 + shift["depth"])
    bad = tmp_path / "bad.nc"
    paths.to_netcdf(bad)
    with pytest.raises(InputError, match=message):
        assimilate.run(scs_files["ensemble"], bad, tmp_path / "a.nc", truth_path=scs_files["truth"])
    assert not (tmp_path / "a.nc").exists()


def test_truth_on_another_grid_and_too_few_members(tmp_path, scs_files, fleets):
    other = tmp_path / "truth.nc"
    xr.open_dataset(scs_files["truth"]).isel(lat=slice(0, 20)).to_netcdf(other)
    with pytest.raises(InputError, match="lat grid"):
        assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", truth_path=other)
    with pytest.raises(ConfigError, match="at least 2"):
        assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", members=1)
    for bad, key in ((LocalParticleFilter(obs_error=float("nan")), "obs_error"), (LocalParticleFilter(obs_error=0.0), "obs_error"),
                     (ParticleFilter(resampling="lottery"), "resampling")):
        with pytest.raises(ConfigError, match=f"^assimilate options: {key}: "):
            assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", settings=Settings(bad))


@pytest.mark.parametrize("method", ["lpf", "letkf"])
def test_dask_prior_on_a_cluster_gives_the_in_memory_analysis(tmp_path, scs_files, fleets, method, dask_client):
    settings = Settings(make_filter(method))
    here = assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", truth_path=scs_files["truth"], settings=settings)[0]
    there = assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "b.nc", truth_path=scs_files["truth"], settings=settings,
                           chunks={"member": 3, "lat": 16}, client=dask_client)[0]
    for name in ("mean", "spread", "prior_mean", "ess", "obs_analysis"):
        np.testing.assert_array_equal(getattr(there.result, name), getattr(here.result, name), err_msg=name)


def test_the_cli_runs_on_a_local_cluster(tmp_path, scs_files, fleets):
    out = tmp_path / "a.nc"
    result = CliRunner().invoke(app, ["assimilate", "--prior", str(scs_files["ensemble"]), "--obs", str(fleets[3]), "-o", str(out),
                                      "--truth", str(scs_files["truth"]), "--workers", "2", "--chunks", "member=4"])
    assert result.exit_code == 0, result.output
    assert any(line.startswith("│ random ") for line in result.stdout.splitlines()) and out.exists()  # the row of its planner
    bad = CliRunner().invoke(app, ["assimilate", "--prior", str(scs_files["ensemble"]), "--obs", str(fleets[3]), "-o", str(tmp_path / "c.nc"),
                                   "--chunks", "time=1"])
    assert bad.exit_code == 2 and "'time' cannot be chunked" in bad.output and len(bad.output.strip().splitlines()) == 1


def test_a_single_frame_ensemble_assimilates_every_sample_at_its_time(tmp_path, scs_files, fleets):
    snapshot = tmp_path / "snapshot.nc"
    xr.open_dataset(scs_files["ensemble"]).isel(time=[4]).to_netcdf(snapshot)
    still = Settings(make_filter("letkf"), propagation=False)
    scored = assimilate.run(snapshot, fleets[5], tmp_path / "a.nc", truth_path=scs_files["truth"], settings=still)
    analysis = xr.open_dataset(tmp_path / "a.nc")
    assert analysis.sizes["time"] == 1 and analysis.obs_value.size == 5 * 21
    misfit = lambda name: np.nanmean(np.abs(analysis[name] - analysis.obs_value))  # noqa: E731
    assert misfit("obs_analysis_mean") < misfit("obs_prior_mean")
    carried = assimilate.run(snapshot, fleets[5], tmp_path / "b.nc", truth_path=scs_files["truth"], settings=Settings(make_filter("letkf")))
    np.testing.assert_array_equal(carried[0].result.mean, scored[0].result.mean)  # one frame: nothing to carry


def test_twins_score_each_plan_against_each_member_with_the_others_as_its_prior(tmp_path, scs_files, fleets):
    letkf = Settings(make_filter("letkf"))
    scored = assimilate.run(scs_files["ensemble"], fleets[3], tmp_path / "a.nc", compare=[fleets[7]], twins=3, settings=letkf)
    assert [len(s.record.twin_scores) for s in scored] == [3, 3] and scored[0].record.score is None  # no truth needed
    # twin 1 by hand: member 1 is the truth, the other 7 members the prior, the 3 AUVs' samples taken from member 1
    with xr.open_dataset(scs_files["ensemble"]) as ensemble:
        ensemble.isel(member=1, drop=True).to_netcdf(tmp_path / "truth1.nc")
        ensemble.drop_isel(member=1).to_netcdf(tmp_path / "prior1.nc")
    with xr.open_dataset(fleets[3]) as paths:
        paths.drop_vars("temp_obs").to_netcdf(tmp_path / "bare.nc")
    by_hand = assimilate.run(tmp_path / "prior1.nc", tmp_path / "bare.nc", tmp_path / "b.nc", truth_path=tmp_path / "truth1.nc", settings=letkf)
    assert scored[0].record.twin_scores[1] == pytest.approx(by_hand[0].record.score, rel=1e-12)
    assert np.mean(scored[1].record.twin_scores) < np.mean(scored[0].record.twin_scores)  # 7 AUVs do better than 3 against every twin's truth
    with xr.open_dataset(tmp_path / "a.nc") as analysis:
        assert [tuple(entry["twin_scores"]) for entry in json.loads(analysis.attrs["compare"])] == [s.record.twin_scores for s in scored]
        assert scored_paths(json.loads(analysis.attrs["compare"]), "a.nc") == [s.record for s in scored]  # the record, written and read back


def test_twins_are_members_of_the_prior(tmp_path, scs_files, fleets):
    out = tmp_path / "a.nc"
    result = CliRunner().invoke(app, ["assimilate", "--prior", str(scs_files["ensemble"]), "--obs", str(fleets[3]), "--twins", "9", "-o", str(out)])
    assert result.exit_code == 2 and "--twins: must be 0 … 8 with the 8 members of" in result.output and not out.exists()
    assert len(result.output.strip().splitlines()) == 1


def test_held_out_twins_score_each_plan_against_a_member_no_planner_saw(tmp_path, scs_files, fleets):
    letkf = Settings(make_filter("letkf"))
    with xr.open_dataset(scs_files["ensemble"]) as ensemble:  # members 0, 1 held out; the prior is the other 6
        ensemble.isel(member=[0, 1]).to_netcdf(tmp_path / "twins.nc")
        ensemble.isel(member=slice(2, None)).to_netcdf(tmp_path / "prior.nc")
        ensemble.isel(member=1, drop=True).to_netcdf(tmp_path / "truth1.nc")
    scored = assimilate.run(tmp_path / "prior.nc", fleets[3], tmp_path / "a.nc", twins=2, twin_truths=tmp_path / "twins.nc", settings=letkf)
    with xr.open_dataset(fleets[3]) as paths:
        paths.drop_vars("temp_obs").to_netcdf(tmp_path / "bare.nc")
    by_hand = assimilate.run(tmp_path / "prior.nc", tmp_path / "bare.nc", tmp_path / "b.nc", truth_path=tmp_path / "truth1.nc", settings=letkf)
    assert scored[0].record.twin_scores[1] == pytest.approx(by_hand[0].record.score, rel=1e-12)  # the whole prior against twin 1
    result = CliRunner().invoke(app, ["assimilate", "--prior", str(tmp_path / "prior.nc"), "--obs", str(fleets[3]), "--twins", "3",
                                      "--twin-truths", str(tmp_path / "twins.nc"), "-o", str(tmp_path / "c.nc")])
    assert result.exit_code == 2 and "held-out members" in result.output and not (tmp_path / "c.nc").exists()


@pytest.mark.parametrize("option, value", [("--sensor-bias", "50"), ("--position-error-m", "-1"), ("--sensor-noise", "nan"),
                                           ("--depth-error-m", "inf"), ("--rtps", "1.5")])
def test_a_wrong_sensor_or_inflation_is_one_line_and_nothing_is_written(tmp_path, scs_files, fleets, option, value):
    out = tmp_path / "a.nc"
    result = CliRunner().invoke(app, ["assimilate", "--prior", str(scs_files["ensemble"]), "--obs", str(fleets[3]), option, value, "-o", str(out)])
    assert result.exit_code == 2 and option in result.output and not out.exists()
    assert len(result.output.strip().splitlines()) == 1


def test_swapped_prior_and_obs_are_named_by_the_files_format_tags(tiny_ocean_dir, tmp_path):
    from tests.conftest import message_lines
    from tests.test_contracts import make_paths

    paths = tmp_path / "p-random.nc"
    make_paths().assign_attrs(auvplan_format="paths/2", planner="random").to_netcdf(paths)
    field = tmp_path / "field.nc"
    xr.Dataset(attrs={"auvplan_format": "field/1"}).to_netcdf(field)
    out = tmp_path / "analysis.nc"
    cases = {
        ("--prior", paths, "--obs", tiny_ocean_dir / "ensemble.nc"):
            f"error: --prior {paths}: is a paths file from auvplan plan (paths/2), not an ensemble or forecast; did you swap --prior and "
            f"--obs? (--obs {tiny_ocean_dir / 'ensemble.nc'} is not a paths file)",
        ("--prior", paths, "--obs", paths): f"error: --prior {paths}: is a paths file from auvplan plan (paths/2), not an ensemble or forecast",
        ("--prior", tiny_ocean_dir / "ensemble.nc", "--obs", field):
            f"error: --obs {field}: is a planning field from auvplan prep (field/1), not a paths file from auvplan plan",
        ("--prior", tiny_ocean_dir / "ensemble.nc", "--obs", paths, "--compare", field):
            f"error: --compare {field}: is a planning field from auvplan prep (field/1), not a paths file from auvplan plan",
    }
    for args, message in cases.items():
        result = CliRunner().invoke(app, ["assimilate", *map(str, args), "-o", str(out)])
        assert result.exit_code == 2 and message_lines(result.output) == [message], result.output
        assert not out.exists()
