"""The Python API gives what the CLI writes: prepare → field.nc, plan → paths.nc, assimilate → analysis.nc, on the tiny ocean."""

import json
import subprocess
import sys
from dataclasses import asdict

import numpy as np
import pytest
import xarray as xr
import yaml
from typer.testing import CliRunner

import auvplan
from auvplan.cli import app
from auvplan.env import Scenario
from auvplan.errors import ConfigError, InputError, OutputError
from auvplan.schema import plain
from auvplan.steps import assimilate, plan, prep, train
from tests.agents.conftest import tiny_config
from tests.conftest import DATA, TINY

SCENARIO = {"fleet": {"starts": [[113.0, 17.0, 3], [114.0, 18.0, 2]]}}  # 2 AUVs inside the tiny ocean (8 layers)


def cli(*args) -> None:
    result = CliRunner().invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output


@pytest.fixture(scope="module")
def chain(tiny_ocean_dir, tmp_path_factory):
    """The CLI's files on the tiny ocean: field.nc, random and learned paths, their analysis; and the inputs."""
    folder = tmp_path_factory.mktemp("chain")
    files = {name: tiny_ocean_dir / f"{name}.nc" for name in ("forecast", "currents", "truth", "ensemble")}
    files |= {name: folder / f"{name}.nc" for name in ("field", "random", "learned", "analysis")}
    files |= {"scenario": folder / "scenario.yaml", "config": folder / "train.yaml", "run": folder / "run"}
    files["scenario"].write_text(yaml.safe_dump(SCENARIO))
    files["config"].write_text(yaml.safe_dump(plain(asdict(tiny_config(episodes=4)))))
    cli("prep", files["forecast"], "--currents", files["currents"], "-o", files["field"])
    train.run(files["field"], files["scenario"], files["run"], config_path=files["config"], device="cpu")
    for name, how in (("random", ("--planner", "random", "--seed", 2)), ("learned", ("--checkpoint", files["run"]))):
        cli("plan", "--field", files["field"], "--scenario", files["scenario"], "--truth", files["truth"], *how, "-o", files[name])
    cli("assimilate", "--prior", files["ensemble"], "--obs", files["random"], "--compare", files["learned"], "--truth", files["truth"],
        "--seed", 1, "-o", files["analysis"])
    return files


def opened(path, **chunks) -> xr.Dataset:
    """A file opened as a user would: read into memory (and closed), or lazily in dask blocks of ``chunks``."""
    return xr.open_dataset(path).chunk(chunks) if chunks else xr.load_dataset(path)


def assert_same(api: xr.Dataset, written: xr.Dataset, api_only: tuple[str, ...] = ()) -> None:
    """``api`` holds what the file holds: variables, dims, values (in the file's type) and attributes, but what
    only a file has (:func:`file_attrs`) and the ``api_only`` attributes."""
    assert set(api.variables) == set(written.variables)
    for name, var in written.variables.items():
        assert api[name].dims == var.dims, name
        np.testing.assert_array_equal(np.asarray(api[name].values).astype(var.dtype), var.values, err_msg=name)
        assert_same_attrs({k: v for k, v in api[name].attrs.items() if k != "coordinates"}, var.attrs)  # (coordinates: decoded on reading)
    assert_same_attrs(file_attrs(api.attrs, api_only), file_attrs(written.attrs))
    assert set(api_only) <= set(api.attrs)


def file_attrs(attrs: dict, drop: tuple[str, ...] = ()) -> dict:
    """``attrs`` without what only a file has: input hashes, command-line options, the history line (time, command)."""
    return {k: v for k, v in attrs.items() if not k.startswith("input_") and k not in ("history", "auvplan_options", *drop)}


def assert_same_attrs(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key, value in a.items():  # (values may be arrays: flag_values)
        np.testing.assert_array_equal(np.asarray(value), np.asarray(b[key]), err_msg=key)


def test_import_auvplan_is_light():
    code = ("import sys, auvplan; light = set(sys.modules); import auvplan.cli; cli = set(sys.modules); auvplan.prepare; "
            "print([m in light for m in ('numpy', 'xarray', 'torch')], [m in cli for m in ('xarray', 'torch')], 'torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["[False,", "False,", "False]", "[False,", "False]", "False"]
    assert {"prepare", "plan", "assimilate", "synth"} <= set(dir(auvplan))
    with pytest.raises(AttributeError, match="no attribute 'prep'"):
        auvplan.prep  # noqa: B018


def test_synth_is_what_the_files_hold(tiny_ocean_dir):
    ocean = auvplan.synth(**asdict(TINY))
    for name, ds in ocean.items():
        written = xr.load_dataset(tiny_ocean_dir / f"{name}.nc")
        assert_same_attrs(file_attrs(ds.attrs), file_attrs(written.attrs))
        assert set(ds.data_vars) == set(written.data_vars), name
        for var in ds.data_vars:  # the files round truth, ensemble and currents to 0.001
            np.testing.assert_allclose(written[var].values, ds[var].values, atol=1e-3, err_msg=f"{name}: {var}")


def test_prepare_gives_field_nc(chain):
    field = auvplan.prepare(opened(chain["forecast"]), opened(chain["currents"]))
    assert_same(field, xr.load_dataset(chain["field"]))


def test_a_lazy_forecast_gives_a_lazy_field_of_the_same_values(chain):
    eager = auvplan.prepare(opened(chain["forecast"]), opened(chain["currents"]))
    lazy = auvplan.prepare(opened(chain["forecast"], time=1, lat=6), opened(chain["currents"], time=1))
    assert lazy.temp.chunks is not None and lazy.u.chunks is not None  # nothing computed but the mask and the tables
    xr.testing.assert_identical(lazy.compute().drop_attrs(), eager.drop_attrs())


def test_undecoded_times_are_decoded_and_the_input_is_left_as_it_is(tmp_path):
    forecast = xr.open_dataset(DATA / "glorys_na_2012.nc", decode_times=False)
    before = forecast.copy(deep=True)
    field = auvplan.prepare(forecast)
    xr.testing.assert_identical(forecast, before)  # (its time's valid_min/valid_max are dropped on a copy)
    prep.run(DATA / "glorys_na_2012.nc", tmp_path / "field.nc")
    assert_same(field, xr.load_dataset(tmp_path / "field.nc"))


@pytest.mark.parametrize("planner", ["random", "learned"])
@pytest.mark.parametrize("given", ["path", "mapping", "object"])
def test_plan_gives_paths_nc(chain, planner, given):
    scenario = {"path": chain["scenario"], "mapping": SCENARIO, "object": Scenario.from_yaml(chain["scenario"])}[given]
    how = {"planner": "random", "seed": 2} if planner == "random" else {"checkpoint": chain["run"]}
    paths = auvplan.plan(opened(chain["field"]), scenario, truth=opened(chain["truth"]), **how)
    written = xr.load_dataset(chain[planner])
    if given == "mapping":  # the scenario's source (here "scenario") is part of its JSON
        paths.attrs["scenario_json"] = written.attrs["scenario_json"]
    metric_variables = [name for name in paths.data_vars if name.startswith(("metric_", "fleet_"))]
    assert_same(paths.drop_vars(metric_variables), written, api_only=("metrics_json",))
    metrics = json.loads(paths.attrs["metrics_json"])
    expected = json.loads(chain[planner].with_suffix(".metrics.json").read_text())["metrics"]
    assert paths.metric_reward.dims == ("trajectory",) and paths.metric_travel_length_km.attrs["units"] == "km"
    np.testing.assert_array_equal(paths.metric_reward.values, [expected[f"auv_{i}"]["reward"] for i in range(paths.sizes["trajectory"])])
    assert float(paths.fleet_travel_length_km) == expected["fleet"]["travel_length_km"]
    for table in (metrics, expected):
        for row in table.values():
            row.pop("computation_time_s")
    assert metrics == expected


def test_a_lazy_field_and_truth_give_the_same_paths(chain):
    eager = auvplan.plan(opened(chain["field"]), SCENARIO, planner="greedy", truth=opened(chain["truth"]))
    lazy = auvplan.plan(opened(chain["field"], time=1), SCENARIO, planner="greedy", truth=opened(chain["truth"], time=1, lat=4))
    timed = ["metric_computation_time_s", "fleet_computation_time_s"]  # the planner's time differs from run to run
    xr.testing.assert_identical(lazy.drop_attrs().drop_vars(timed), eager.drop_attrs().drop_vars(timed))


def test_assimilate_gives_analysis_nc(chain):
    analysis = auvplan.assimilate(opened(chain["ensemble"]), opened(chain["random"]), truth=opened(chain["truth"]),
                                  compare=[opened(chain["learned"])], seed=1)
    written = xr.load_dataset(chain["analysis"])
    assert_same(analysis, written)
    assert [s["paths"] for s in json.loads(analysis.attrs["compare"])] == ["random.nc", "learned.nc"]
    learned = json.loads(analysis.attrs["compare"])[1]["planner"]
    assert list(analysis.planner.values) == ["random", learned] and list(analysis.paths_file.values) == ["random.nc", "learned.nc"]
    np.testing.assert_array_equal(analysis.score_analysis.values, [s["score"] for s in json.loads(analysis.attrs["compare"])])
    assert analysis.score_analysis.sel(planner="random") == analysis.attrs["score_analysis_degC"]
    np.testing.assert_array_equal(analysis.obs.values, np.arange(analysis.sizes["obs"]))


def test_twins_from_a_lazy_prior_in_python_are_the_command_line_s(chain, tmp_path):
    api = auvplan.assimilate(opened(chain["ensemble"], time=1), opened(chain["random"]), compare=[opened(chain["learned"])], method="letkf",
                             twins=2)
    out = tmp_path / "twins.nc"
    cli("assimilate", "--prior", chain["ensemble"], "--obs", chain["random"], "--compare", chain["learned"], "--method", "letkf",
        "--twins", 2, "-o", out)
    ours = [entry["twin_scores"] for entry in json.loads(api.attrs["compare"])]
    assert len(ours) == 2 and all(len(scores) == 2 for scores in ours)
    np.testing.assert_array_equal(api.twin_score.transpose("planner", "twin").values, ours)
    np.testing.assert_allclose(ours, [entry["twin_scores"] for entry in json.loads(xr.load_dataset(out).attrs["compare"])], rtol=1e-12)


def test_held_out_twins_in_python_are_the_command_line_s(chain, tmp_path):
    ensemble = xr.load_dataset(chain["ensemble"])
    ensemble.isel(member=slice(1, None)).to_netcdf(tmp_path / "prior.nc")
    ensemble.isel(member=[0]).to_netcdf(tmp_path / "twins.nc")
    api = auvplan.assimilate(opened(tmp_path / "prior.nc"), opened(chain["random"]), method="letkf", twins=1,
                             twin_truths=opened(tmp_path / "twins.nc"), sensor={"noise": 0.05})
    cli("assimilate", "--prior", tmp_path / "prior.nc", "--obs", chain["random"], "--method", "letkf", "--twins", 1,
        "--twin-truths", tmp_path / "twins.nc", "--sensor-noise", 0.05, "-o", tmp_path / "a.nc")
    ours, theirs = (json.loads(ds.attrs["compare"])[0]["twin_scores"] for ds in (api, xr.load_dataset(tmp_path / "a.nc")))
    assert len(ours) == 1 and ours == pytest.approx(theirs, rel=1e-12)


def test_a_lazy_prior_and_truth_give_the_same_analysis(chain):
    eager = auvplan.assimilate(opened(chain["ensemble"]), opened(chain["random"]), truth=opened(chain["truth"]), method="letkf")
    lazy = auvplan.assimilate(opened(chain["ensemble"], time=1), opened(chain["random"]), truth=opened(chain["truth"], time=2),
                              method="letkf")
    xr.testing.assert_identical(lazy.drop_attrs(), eager.drop_attrs())
    assert lazy.attrs["score_analysis_degC"] == eager.attrs["score_analysis_degC"]


def test_the_chain_in_memory_improves_on_the_prior():
    ocean = auvplan.synth(**asdict(TINY))
    field = auvplan.prepare(ocean["forecast"], ocean["currents"])
    paths = auvplan.plan(field, SCENARIO, planner="greedy", truth=ocean["truth"])
    analysis = auvplan.assimilate(ocean["ensemble"], paths, truth=ocean["truth"], method="letkf")
    assert analysis.attrs["score_analysis_degC"] < analysis.attrs["score_prior_degC"]
    assert json.loads(analysis.attrs["compare"])[0]["paths"] == "paths"  # named by its role: no file behind it


def refusals(chain, tmp_path):
    """(the CLI step's call, the API's call) pairs that must fail alike."""
    bare = tmp_path / "bare.nc"
    xr.load_dataset(chain["random"]).drop_vars("temp_obs").to_netcdf(bare)
    late = tmp_path / "late.nc"
    xr.load_dataset(chain["truth"]).assign_coords(time=lambda d: d.time + np.timedelta64(365, "D")).to_netcdf(late)
    salt = tmp_path / "salt.nc"
    xr.load_dataset(chain["forecast"]).rename(t="salinity").to_netcdf(salt)
    out = tmp_path / "out.nc"
    return {
        "no temperature": (lambda: prep.run(salt, out), lambda: auvplan.prepare(opened(salt))),
        "no planner": (lambda: plan.run(chain["field"], chain["scenario"], out),
                       lambda: auvplan.plan(opened(chain["field"]), chain["scenario"])),
        "truth too late": (lambda: plan.run(chain["field"], chain["scenario"], out, planner="random", truth=late),
                           lambda: auvplan.plan(opened(chain["field"]), chain["scenario"], planner="random", truth=opened(late))),
        "no temp_obs, no truth": (lambda: assimilate.run(chain["ensemble"], bare, out),
                                  lambda: auvplan.assimilate(opened(chain["ensemble"]), opened(bare))),
        "one member": (lambda: assimilate.run(chain["ensemble"], chain["random"], out, members=1),
                       lambda: auvplan.assimilate(opened(chain["ensemble"]), opened(chain["random"]), members=1)),
    }


@pytest.mark.parametrize("case", ["no temperature", "no planner", "truth too late", "no temp_obs, no truth", "one member"])
def test_bad_input_fails_as_in_the_cli(chain, tmp_path, case):
    step, api = refusals(chain, tmp_path)[case]
    with pytest.raises((InputError, ConfigError)) as expected:
        step()
    with pytest.raises(type(expected.value)) as got:
        api()
    # the same line (a dataset opened from a file is named by it), naming the API's arguments where it names options
    assert str(got.value) == (expected.value.python or str(expected.value))


def test_errors_name_the_api_s_arguments_not_the_command_line_s_flags(chain, tmp_path):
    field = opened(chain["field"])
    with pytest.raises(ConfigError, match=r"^give planner= or checkpoint= \(both for planner='info-rollout': the rollout"):
        auvplan.plan(field, SCENARIO)
    with pytest.raises(ConfigError, match=r"^planner='info-greedy' needs a field prepped with prepare\(\.\.\., ensemble=\.\.\.\)$"):
        auvplan.plan(field, SCENARIO, planner="info-greedy")
    with pytest.raises(ConfigError, match=r"^planner_options\['horizon'\]: not an option of planner='greedy'$"):
        auvplan.plan(field, SCENARIO, planner="greedy", planner_options={"horizon": 2})
    (tmp_path / "taken.nc").write_text("")
    with pytest.raises(OutputError, match=r"taken.nc: already exists; pass overwrite=True to replace it$"):
        auvplan.save(field, tmp_path / "taken.nc")
    with pytest.raises(ConfigError, match=r"^twins: must be 0 … 3"):
        auvplan.assimilate(opened(chain["ensemble"]), opened(chain["random"]), twins=5)
    cli_spelled = CliRunner().invoke(app, ["plan", "--field", str(chain["field"]), "--scenario", str(chain["scenario"]), "-o",
                                           str(tmp_path / "p.nc")])
    assert cli_spelled.exit_code == 2 and "give --planner or --checkpoint" in cli_spelled.output  # the command line keeps its flags


def test_bad_options_and_objects_are_one_line_errors(chain):
    field = opened(chain["field"])
    with pytest.raises(ConfigError, match="^prepare: frames: must be at least 2, got 1$"):
        auvplan.prepare(opened(chain["forecast"]), frames=1)
    with pytest.raises(ConfigError, match="^prepare: colour: unknown key"):
        auvplan.prepare(opened(chain["forecast"]), colour="blue")
    with pytest.raises(ConfigError, match="ensemble= builds its tables in memory"):
        auvplan.prepare(opened(chain["forecast"], time=1), ensemble=opened(chain["ensemble"]))
    with pytest.raises(ConfigError, match="^scenario: expected a Scenario"):
        auvplan.plan(field, 42, planner="random")
    with pytest.raises(ConfigError, match="^scenario: fleet.starts"):
        auvplan.plan(field, {"fleet": {"starts": [[0.0, 0.0, 1]]}}, planner="random")
    with pytest.raises(ConfigError, match="planner: unknown planner 'clever'"):
        auvplan.plan(field, SCENARIO, planner="clever")
    with pytest.raises(ConfigError, match="^assimilate: inflation: not a parameter of filter 'lpf'"):
        auvplan.assimilate(opened(chain["ensemble"]), opened(chain["random"]), inflation=1.1)
    with pytest.raises(InputError, match="^paths: expected an xarray.Dataset, got PosixPath"):
        auvplan.assimilate(opened(chain["ensemble"]), chain["random"])


def test_dir_of_auvplan_is_its_public_api():
    assert dir(auvplan) == sorted(auvplan.__all__) == ["__version__", "assimilate", "ensemble", "plan", "prepare", "save", "synth"]
    assert all(callable(getattr(auvplan, name)) for name in auvplan.__all__ if name != "__version__")
    assert "TYPE_CHECKING" not in dir(auvplan) and "annotations" not in dir(auvplan)
