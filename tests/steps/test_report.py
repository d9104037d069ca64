from auvplan.steps.report import _rank, base_name, collect, labelled, table3, twins_table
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
