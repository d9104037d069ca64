import json

import numpy as np
import xarray as xr

from auvplan.files import sha256
from auvplan.planners.metrics import METRICS
from auvplan.steps.report import (
    Collection,
    _rank,
    base_name,
    collect,
    fleet_column,
    labelled,
    make_figures,
    table3,
    table5,
    table7,
    twins_table,
)
from tests.conftest import paths_v1
from tests.test_contracts import make_paths


def test_learned_planners_are_labelled_with_their_reward():
    assert labelled({"planner": "GE-D3QN", "reward": "info"}) == "GE-D3QN (info)"
    assert labelled({"planner": "GE-D3QN"}) == "GE-D3QN (gradient)"  # paths from before the reward was recorded
    assert labelled({"planner": "info-greedy", "reward": "info"}) == "info-greedy"
    assert base_name("GE-D3QN (info)") == "GE-D3QN" and _rank("GE-D3QN (info)") == _rank("GE-D3QN") < _rank("info-greedy")
    assert _rank("info-greedy") < _rank("random") and _rank("info-rollout") < _rank("random")  # random last, whatever the table adds


def test_table3_keeps_the_paper_column_for_gradient_agents_only():
    scores = [{"scenario": "s", "n_auv": 5, "planner": p, "score": v, "seed": 0}
              for p, v in (("GE-D3QN (gradient)", 0.45), ("GE-D3QN (info)", 0.44), ("random", 0.48))]
    rows = {line.split(" | ")[0].strip("| "): line for line in table3(scores).splitlines() if line.startswith("| ")}
    assert "0.4718" in rows["GE-D3QN (gradient)"] and "0.4718" not in rows["GE-D3QN (info)"]


def test_paths_files_of_both_layouts_are_collected(tmp_path):
    new = make_paths(n_auv=3).assign_attrs(auvplan_format="paths/2", planner="greedy", scenario="s")
    new.to_netcdf(tmp_path / "new.nc")
    paths_v1(new).to_netcdf(tmp_path / "old.nc")
    found = collect([tmp_path])
    assert sorted((p.name, meta["n_auv"], meta["planner"]) for p, meta, _ in found.paths) == [("new.nc", 3, "greedy"), ("old.nc", 3, "greedy")]


def test_table3_compares_a_scenario_without_random_paths_with_those_of_its_fleet_and_environment():
    entry = {"n_auv": 5, "seed": 0, "currents": True, "obstacles": False, "analysis": "analysis.nc"}
    scores = [entry | {"scenario": "table4-currents", "planner": "random", "score": 0.50},
              entry | {"scenario": "table4-info", "planner": "info-greedy", "score": 0.45},
              entry | {"scenario": "table4-info", "planner": "GE-D3QN (info)", "score": 0.40, "analysis": "other.nc"},
              entry | {"scenario": "obstacles", "planner": "greedy", "score": 0.45, "obstacles": True}]
    text = table3(scores)
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| ")}
    assert "**table4-info** (5 AUVs; analysis RMSE, °C; vs the random paths of table4-currents)" in text
    assert "+10.0 %" in rows["info-greedy"] and "+20.0 %" in rows["GE-D3QN (info)"]  # random of the analyses of the block
    assert rows["greedy"].split(" | ")[3] == "—"  # another environment: no reference


def test_twin_scores_are_compared_with_the_random_paths_of_their_analysis_paired_by_twin():
    entry = {"n_auv": 5, "seed": 0, "analysis": "analysis.nc", "scenario": "s"}
    scores = [entry | {"planner": "random", "score": 0.50, "twin_scores": [0.50, 0.40]},
              entry | {"planner": "info-greedy", "score": 0.45, "twin_scores": [0.45, 0.40]},
              entry | {"planner": "greedy", "score": 0.45, "analysis": "other.nc"}]  # scored against the truth only
    text = twins_table(scores)
    rows = {line.split(" | ")[0].strip("| "): line for line in text.splitlines() if line.startswith("| ")}
    assert "mean over 2 twin truths" in text and "greedy" not in rows
    assert rows["info-greedy"].split(" | ")[2:5] == ["0.4250", "+5.0 ± 63.5 %", "0.4500 |"]  # gains 10 % and 0 %, paired
    assert twins_table([entry | {"planner": "random", "score": 0.5}]) == ""  # no twins: no section


def analysis_file(path, entries, lon=(112.0, 113.0), lat=(17.0, 18.0)):
    """A minimal analysis.nc as report reads it: its format, region and compare entries."""
    base = {"scenario": "s", "n_auv": 5, "seed": 0, "currents": False, "obstacles": 0, "obs_source": "truth", "score_prior": 0.6}
    xr.Dataset(coords={"lon": list(lon), "lat": list(lat)},
               attrs={"auvplan_format": "analysis/1", "compare": json.dumps([base | e for e in entries])}).to_netcdf(path)
    return path


def test_report_says_it_left_out_the_maps_without_a_field_and_which_field_it_used_of_several(tmp_path):
    make_paths().assign_attrs(auvplan_format="paths/2", planner="greedy", scenario="s").to_netcdf(tmp_path / "p.nc")
    found = collect([tmp_path])
    assert found.field is None and any("no field.nc found under the folders: the field figure (field.png) and the path maps" in n
                                       for n in found.notes)
    fields = tmp_path / "fields"
    fields.mkdir()
    for name, frames in (("a.nc", 2), ("b.nc", 3)):
        xr.Dataset({"t": ("time", np.arange(frames))}, attrs={"auvplan_format": "field/1"}).to_netcdf(fields / name)
    make_paths().assign_attrs(auvplan_format="paths/2", planner="greedy", scenario="s",
                              input_field_sha256=sha256(fields / "b.nc")).to_netcdf(tmp_path / "p.nc")
    found = collect([tmp_path])
    assert found.field == fields / "b.nc"
    assert [n for n in found.notes if "fields found" in n] == [
        f"2 fields found ({fields / 'a.nc'}, {fields / 'b.nc'}): the figures use {fields / 'b.nc'}, the one most paths files were planned on"]


def test_report_counts_a_path_set_once_and_labels_one_observing_the_forecast(tmp_path):
    same = {"paths": "p-rollout.nc", "planner": "info-rollout", "score": 0.4539, "samples_sha256": "ab"}
    analysis_file(tmp_path / "a1.nc", [same, {"paths": "p-random.nc", "planner": "random", "score": 0.5, "samples_sha256": "cd"}])
    analysis_file(tmp_path / "a2.nc", [same | {"paths": "renamed.nc"},
                                       {"paths": "p-r2.nc", "planner": "random", "score": 0.6, "obs_source": "forecast field"}])
    found = collect([tmp_path])
    assert sorted(s["planner"] for s in found.scores) == ["info-rollout", "random", "random [obs of the forecast]"]
    assert "renamed.nc (info-rollout) is in a1.nc and a2.nc: counted once" in found.notes
    rows = {line.split(" | ")[0].strip("| "): line for line in table3(found.scores).splitlines() if line.startswith("| ")}
    assert "(1)" in rows["info-rollout"] and "0.5000 (1)" in rows["random"] and "0.6000 (1)" in rows["random [obs of the forecast]"]


def test_the_paper_s_rows_are_left_out_for_runs_outside_its_region(tmp_path):
    north_atlantic = make_paths().assign(lon=lambda d: d.lon * 0 - 20.0, lat=lambda d: d.lat * 0 + 55.0)
    north_atlantic.assign_attrs(auvplan_format="paths/2", planner="greedy", scenario="na").to_netcdf(tmp_path / "p.nc")
    (tmp_path / "p.metrics.json").write_text(json.dumps({"planner": "greedy", "metrics": {"fleet": dict.fromkeys(METRICS, 1.0)}}))
    analysis_file(tmp_path / "a.nc", [{"paths": "p.nc", "planner": "GE-D3QN", "score": 0.45}], lon=(-21.0, -19.0), lat=(54.0, 56.0))
    found = collect([tmp_path])
    assert not found.paper_comparable and any("the paper's values (South China Sea" in n for n in found.notes)
    assert "paper, currents" not in table5(found.paths, found.paper_comparable)
    assert "paper, currents" in table5(found.paths)  # (in the SCS they stay)
    assert "0.4718" not in table3(found.scores, found.paper_comparable) and "0.4718" in table3(found.scores)


def test_the_fleet_size_figure_covers_table_7_s_planners(tmp_path):
    scores = [{"scenario": "s", "n_auv": 5, "seed": 0, "planner": p, "score": v, "analysis": "a.nc"}
              for p, v in (("greedy", 0.44), ("info-greedy", 0.43), ("random", 0.5))]
    made = make_figures(Collection(scores=scores), tmp_path)
    assert "rmse_by_fleet.png" not in {p.name for p in made}  # no learned planner: no bar, as Table 7 has none
    assert [fleet_column(s) for s in scores] == [None, None, "random"]
    assert "| no currents | — | — | — | 0.5000 |" in table7(scores)


def test_the_command_prints_its_notes_and_report_md_lists_them(tmp_path):
    from typer.testing import CliRunner

    from auvplan.cli import app

    runs = tmp_path / "runs"
    runs.mkdir()
    make_paths().assign_attrs(auvplan_format="paths/2", planner="greedy", scenario="s").to_netcdf(runs / "p.nc")
    result = CliRunner().invoke(app, ["report", str(runs), "-o", str(tmp_path / "report")])
    assert result.exit_code == 0, result.output
    assert "report: no field.nc found under the folders" in " ".join(result.stderr.split())
    text = (tmp_path / "report" / "report.md").read_text()
    assert "## Notes\n\n- no field.nc found under the folders" in text
    again = CliRunner().invoke(app, ["report", str(runs), "-o", str(tmp_path / "report")])
    assert again.exit_code == 2 and len(again.output.strip().splitlines()) == 1  # refused: its one line, no notes
