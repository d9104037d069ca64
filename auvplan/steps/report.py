"""``auvplan report DIRS… -o REPORT_DIR``: figures and the paper's tables from pipeline outputs.

Reads, recursively under each folder: training runs (``train_log.csv`` with ``run.json``),
paths files (CF trajectories from ``auvplan plan``, with their ``.metrics.json``), analyses
(``auvplan assimilate`` output, whose ``compare`` attribute scores every path set) and one
field.nc. Writes PNG figures and ``report.md``: the paper's Tables 3, 5 and 7 filled with our
numbers as mean ± 95 % confidence interval over seeds, beside the paper's own "best 3 of N"
reading computed from ours, and the paper's values.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import re
import tempfile
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.agents.cores import paper_names
from auvplan.contracts import ANALYSIS_FORMAT, FIELD_FORMAT, FORECAST_SOURCE, PATHS_FORMATS, paths_upgraded, scored_paths
from auvplan.errors import InputError, OutputError, brief
from auvplan.loaders import load_field, open_paths, paths_meta
from auvplan.planners import BASELINES as PLANNERS
from auvplan.planners.metrics import METRICS
from auvplan.plot import figures
from auvplan.stats import cycle_summary, mean_ci, paired_gains
from auvplan.version import package_version

log = logging.getLogger(__name__)

BASELINE_ORDER = ("info-greedy", "greedy", "lawnmower", "random")
# the paper's experiments are in the South China Sea (112–117° E, 15–20° N); its rows are compared only with runs there
PAPER_REGION = {"lon": (99.0, 125.0), "lat": (0.0, 26.0)}
FORECAST_LABEL = " [obs of the forecast]"  # a path set planned without --truth: its temp_obs sampled the forecast field


def planner_order() -> tuple[str, ...]:
    """Learned agents in the order of the core table, then the baselines (any planner of the planners table included)."""
    return paper_names() + tuple(p for p in PLANNERS if p not in BASELINE_ORDER) + BASELINE_ORDER
# the paper's Table 3 (no currents, 5 AUVs): RMSE of the three best strategies, °C
PAPER_TABLE3 = {"GE-D3QN": (0.4718, 0.4697, 0.4659), "LE-D3QN": (0.4851, 0.4883, 0.4792), "RE-D3QN": (0.5043, 0.5067, 0.4983),
                "D3QN": (0.5341, 0.5409, 0.5315), "random": (0.5793, 0.5835, 0.5864)}
# Table 5 (currents, 5 AUVs): reward, length km, speed km/h, time h, reward/h, computation s
PAPER_TABLE5 = {"GE-D3QN": (416, 909, 7.51, 121.1, 3.44, 0.85), "LE-D3QN": (378, 943, 7.69, 122.6, 3.08, 0.90),
                "RE-D3QN": (362, 954, 7.88, 121.1, 2.99, 0.84), "D3QN": (341, 950, 7.76, 122.5, 2.78, 0.80)}
# Table 7: RMSE °C by environment and fleet size (3, 5, 7 AUVs, random)
PAPER_TABLE7 = {"no currents": (0.5324, 0.4939, 0.4883, 0.5841), "currents": (0.5431, 0.5103, 0.4924, 0.5845),
                "currents + obstacles": (0.5632, 0.5318, 0.5161, 0.6043)}


def _fmt(mean: float, half: float, digits: int = 4) -> str:
    if np.isnan(mean):
        return "—"
    return f"{mean:.{digits}f}" if np.isnan(half) else f"{mean:.{digits}f} ± {half:.{digits}f}"


def environment(meta: dict) -> str:
    """Table 7's environment of a path set."""
    if meta.get("obstacles"):
        return "currents + obstacles"
    return "currents" if meta.get("currents") else "no currents"


@dataclass
class Collection:
    """Everything found under the report's folders."""

    runs: list[dict] = field(default_factory=list)  # agent, scenario, seed, rewards
    paths: list[tuple[Path, dict, dict]] = field(default_factory=list)  # path, meta, fleet metrics
    scores: list[dict] = field(default_factory=list)  # one per path set per analysis: planner, scenario, n_auv, seed, score, …
    cycles: list[tuple[Path, list[CycleWindow]]] = field(default_factory=list)  # each cycles.csv of auvplan cycle, its rows
    analyses: list[Path] = field(default_factory=list)  # each analysis.nc: its increment map
    notes: list[str] = field(default_factory=list)  # what the report left out or chose, and why (logged, and in report.md)
    in_paper_region: list[bool] = field(default_factory=list)  # per paths file and analysis: inside PAPER_REGION
    field: Path | None = None

    @property
    def paper_comparable(self) -> bool:
        """Whether the paper's rows belong beside ours: some of our files lie in its region (or none says where it lies)."""
        return not self.in_paper_region or any(self.in_paper_region)


@dataclass
class CycleWindow:
    """One row of a cycles.csv (``auvplan cycle``): a window of one strategy and seed, RMSE in °C."""

    cycle: int
    strategy: str
    seed: int | None
    rmse_forecast: float
    rmse_analysis: float


def collect(folders: list[Path]) -> Collection:
    """Scan ``folders`` (or single files, e.g. a field.nc) for runs, paths, analyses and a field."""

    found, fields, planned_on = Collection(), [], []
    for folder in map(Path, folders):
        if not folder.exists():
            raise InputError(f"{folder}: no such folder or file")
        netcdf = [folder] if folder.is_file() else sorted(folder.rglob("*.nc"))
        logs = [] if folder.is_file() else sorted(folder.rglob("train_log.csv"))
        found.runs += [_run_of(log) for log in logs]
        found.cycles += [(path, _cycle_rows(path)) for path in ([] if folder.is_file() else sorted(folder.rglob("cycles.csv")))]
        for nc in netcdf:
            if (kind := files.special_kind(nc)) is not None:  # opening a FIFO would wait for ever
                raise InputError(f"{nc}: is {kind}, not a regular file; move it out of the folder")
            try:
                with xr.open_dataset(nc) as ds:
                    attrs, kind = dict(ds.attrs), ds.attrs.get("auvplan_format", ds.attrs.get("featureType"))
                    meta = paths_meta(paths_upgraded(ds), nc) if kind in PATHS_FORMATS else None
                    region = _region_of(ds)
            except (OSError, ValueError):
                continue
            if kind in PATHS_FORMATS:
                metrics_file = nc.with_suffix(".metrics.json")
                fleet = _fleet_metrics(metrics_file) if metrics_file.exists() else {}
                found.paths.append((nc, meta | {"planner": labelled(meta)}, fleet))
                planned_on.append(attrs.get("input_field_sha256"))
            elif kind == ANALYSIS_FORMAT and "compare" in attrs:
                found.analyses.append(nc)
                found.scores += [entry | {"analysis": nc.name, "planner": scored_label(entry)} for entry in _compare_of(nc, attrs["compare"])]
            elif kind == FIELD_FORMAT:
                fields.append(nc)
            if kind in (*PATHS_FORMATS, ANALYSIS_FORMAT) and region is not None:
                found.in_paper_region.append(region)
    if not (found.runs or found.paths or found.scores or found.cycles):
        raise InputError(f"{', '.join(map(str, folders))}: no training runs, paths, analyses or cycles found")
    found.scores = _counted_once(found.scores, found.notes)
    found.field = _chosen_field(fields, planned_on, found)
    if any(s["planner"].endswith(FORECAST_LABEL) for s in found.scores):
        found.notes.append(f"path sets planned without --truth (their temp_obs sample the forecast, not the truth) are rows of their own, "
                           f"labelled '{FORECAST_LABEL.strip()}'")
    if not found.paper_comparable:
        found.notes.append(f"the paper's values (South China Sea, {_box(PAPER_REGION)}) are left out: these runs lie outside its region")
    return found


def _box(region: dict) -> str:
    return f"{region['lon'][0]:g}–{region['lon'][1]:g}° E, {region['lat'][0]:g}–{region['lat'][1]:g}° N"


def _region_of(ds: xr.Dataset) -> bool | None:
    """Whether a paths file's or an analysis's mean position lies in :data:`PAPER_REGION` (None: it has no positions)."""
    try:
        lon, lat = float(np.nanmean(ds["lon"].values)) % 360.0, float(np.nanmean(ds["lat"].values))
    except (KeyError, TypeError, ValueError):
        return None
    if not (np.isfinite(lon) and np.isfinite(lat)):
        return None
    return PAPER_REGION["lon"][0] <= lon <= PAPER_REGION["lon"][1] and PAPER_REGION["lat"][0] <= lat <= PAPER_REGION["lat"][1]


def _counted_once(scores: list[dict], notes: list[str]) -> list[dict]:
    """``scores`` with each path set counted once: the same samples (``samples_sha256``; in analyses from before it, the same
    paths file name, planner, scenario, fleet and seed) with the same score, found in several analyses, is one entry."""
    kept, seen = [], {}
    for entry in scores:
        identity = entry.get("samples_sha256") or (entry.get("paths"), entry["planner"], entry["scenario"], entry["n_auv"], entry.get("seed"))
        key = (identity, entry["score"])
        if key in seen:
            notes.append(f"{entry.get('paths')} ({entry['planner']}) is in {seen[key]} and {entry['analysis']}: counted once")
            continue
        seen[key] = entry["analysis"]
        kept.append(entry)
    return kept


def _chosen_field(fields: list[Path], planned_on: list[str | None], found: Collection) -> Path | None:
    """The field of the path maps and the field figure: the one most paths files were planned on (their
    ``input_field_sha256``), else the first found; a note says which (of several) or that there was none."""
    if not fields:
        if found.paths:
            found.notes.append("no field.nc found under the folders: the field figure (field.png) and the path maps (paths_*.png, "
                               "paths3d_*.png) are left out; give the field the paths were planned on (its folder, or the file)")
        return None
    if len(fields) == 1:
        return fields[0]
    hashes = {path: files.sha256(path) for path in fields}
    chosen = max(fields, key=lambda path: sum(h == hashes[path] for h in planned_on))  # (ties: the first found)
    why = "the one most paths files were planned on" if any(h == hashes[chosen] for h in planned_on) else "the first found"
    found.notes.append(f"{len(fields)} fields found ({', '.join(str(f) for f in fields)}): the figures use {chosen}, {why}")
    return chosen


def _cycle_rows(path: Path) -> list[CycleWindow]:
    """The rows of a cycles.csv; one that is not auvplan cycle's is refused in one line."""
    try:
        return [CycleWindow(int(row["cycle"]), row["strategy"], int(row["seed"]) if row.get("seed") else None,
                            float(row["rmse_forecast"]), float(row["rmse_analysis"]))
                for row in csv.DictReader(io.StringIO(_side_text(path, "a cycles.csv", "strict"), newline=""))]
    except (KeyError, TypeError, ValueError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: not a cycles.csv of auvplan cycle ({brief(err)})") from None


def cycle_table(rows: list[CycleWindow]) -> str:
    """Per window and strategy: the analysis RMSE (mean ± 95 % CI over seeds) and the paired gain over random paths."""
    lines = ["| window | strategy | seeds | analysis RMSE (°C) | gain over random paths |", "|---|---|---|---|---|"]
    for row in cycle_summary(rows):
        gain = "—" if np.isnan(row["gain_over_random_percent"]) else _fmt(row["gain_over_random_percent"], row["gain_ci"], digits=1) + " %"
        lines.append(f"| {row['cycle']} | {row['strategy']} | {row['seeds']} | {_fmt(row['rmse_analysis'], row['rmse_ci'])} | {gain} |")
    return "\n".join(lines)


def _side_text(path: Path, what: str, errors: str = "replace") -> str:
    """The text of a side file the report reads (a run's log or run.json, a metrics file, a cycles.csv); one that is a
    folder, a FIFO or a device, or that cannot be read, is an :class:`InputError` (``errors``: of the UTF-8 decoding)."""
    kind = "a folder" if path.is_dir() else files.special_kind(path)
    if kind is not None:
        raise InputError(f"{path}: is {kind}, expected {what}; move it out of the folder")
    try:
        return path.read_bytes().decode("utf-8", errors)
    except OSError as err:
        raise InputError(f"{path}: cannot be read ({files.reason(err)})") from None


def _json(path: Path, text: str, what: str) -> object:
    """``text`` (read from ``path``) as JSON, or an :class:`InputError` naming the file and ``what`` it should hold."""
    try:
        return json.loads(text)
    except (json.JSONDecodeError, RecursionError):
        raise InputError(f"{path}: {what} is not JSON") from None


def _run_of(log: Path) -> dict:
    """A training run: its run.json (agent, scenario, seed) and the fleet reward of every episode of its log."""
    meta_path = log.parent / "run.json"
    meta = {"agent": log.parent.name, "scenario": "?", "seed": 0}
    if meta_path.exists():
        stored = _json(meta_path, _side_text(meta_path, "a run record"), "run.json")
        if not isinstance(stored, dict) or not all(isinstance(stored.get(k, ""), str) for k in ("agent", "scenario")) \
                or not isinstance(stored.get("seed", 0), int):
            raise InputError(f"{meta_path}: not a run record (expected an object with text agent and scenario and an integer seed)")
        meta |= stored
    return {**meta, "rewards": _rewards(log)}


def _rewards(log: Path) -> np.ndarray:
    """The ``fleet_reward`` column of a train_log.csv, as numbers (refused, naming the file and row, when it is not)."""
    try:
        reader = csv.DictReader(io.StringIO(_side_text(log, "a training log", "strict"), newline=""))
        if "fleet_reward" not in (reader.fieldnames or []):
            raise InputError(f"{log}: has no fleet_reward column; not a training log of auvplan")
        return np.array([_number(row["fleet_reward"], log, i) for i, row in enumerate(reader)], dtype=float)
    except (UnicodeDecodeError, csv.Error) as err:
        raise InputError(f"{log}: not a training log (not CSV text: {type(err).__name__})") from None


def _number(text, log: Path, row: int) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise InputError(f"{log}: row {row + 2}: fleet_reward is {brief(text)}, not a number") from None


def _fleet_metrics(path: Path) -> dict:
    """The fleet's metrics of a PATHS.metrics.json (numbers or null by metric name)."""
    data = _json(path, _side_text(path, "a metrics file"), "the metrics file")
    fleet = data.get("metrics", {}).get("fleet") if isinstance(data, dict) and isinstance(data.get("metrics"), dict) else None
    if not isinstance(fleet, dict) or not all(isinstance(fleet.get(key), int | float | None) for key in METRICS):
        raise InputError(f"{path}: not a metrics file of auvplan plan (expected metrics.fleet with {', '.join(METRICS)})")
    return {key: np.nan if fleet.get(key) is None else float(fleet[key]) for key in METRICS}


def _compare_of(path: Path, text: str) -> list[dict]:
    """The scored path sets of an analysis's ``compare`` attribute (:func:`~auvplan.contracts.scored_paths`), those with a score."""
    return [record.to_json() for record in scored_paths(_json(path, str(text), "its compare attribute"), path) if record.score is not None]


def scored_label(entry: dict) -> str:
    """:func:`labelled`, marked :data:`FORECAST_LABEL` for a path set whose samples were taken from the forecast (no --truth)."""
    return labelled(entry) + (FORECAST_LABEL if entry.get("obs_source") == FORECAST_SOURCE else "")


def labelled(meta: dict) -> str:
    """A learned planner's name with the sampling reward it was trained on, e.g. ``GE-D3QN (info)``."""
    planner = meta.get("planner", "unknown")
    return f"{planner} ({meta.get('reward') or 'gradient'})" if planner in paper_names() else planner


def base_name(planner: str) -> str:
    """The agent or baseline a label names (without the reward)."""
    return planner.split(" (")[0]


def table3(scores: list[dict], paper: bool = True) -> str:
    """Per scenario and fleet size: RMSE by planner, mean ± CI over seeds, best 3 of N, vs random, the
    paper's Table 3 (which is for 5 AUVs without currents; "—" without ``paper``: runs outside its region)."""
    paper_table = PAPER_TABLE3 if paper else {}
    blocks = []
    for scenario, n_auv in sorted({(s["scenario"], s["n_auv"]) for s in scores}):
        block = [s for s in scores if s["scenario"] == scenario and s["n_auv"] == n_auv]
        by_planner = defaultdict(list)
        for s in block:
            by_planner[s["planner"]].append(s["score"])
        random_mean, reference = _random_reference(scores, block)
        lines = [f"**{scenario}** ({n_auv} AUVs; analysis RMSE, °C{reference})", "",
                 "| planner | ours: mean ± 95% CI (n) | ours: best 3 of N | vs random (mean) | paper: best 3 | paper vs random |",
                 "|---|---|---|---|---|---|"]
        paper_random = np.mean(PAPER_TABLE3["random"])
        for planner in sorted(by_planner, key=_rank):
            values = np.sort(by_planner[planner])
            mean, half = mean_ci(values)
            best = ", ".join(f"{v:.4f}" for v in values[:3])
            versus = "—" if planner == "random" or np.isnan(random_mean) else f"{100 * (1 - mean / random_mean):+.1f} %"
            theirs = paper_table.get(planner if planner == "random" else planner.removesuffix(" (gradient)"))
            paper_text = ", ".join(f"{v:.4f}" for v in theirs) if theirs else "—"
            paper_versus = "—" if not theirs or planner == "random" else f"{100 * (1 - np.mean(theirs) / paper_random):+.1f} %"
            lines.append(f"| {planner} | {_fmt(mean, half)} ({values.size}) | {best} | {versus} | {paper_text} | {paper_versus} |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks) or "_No scored analysis found._"


def twins_table(scores: list[dict]) -> str:
    """Per analysis scored against twin truths (``assimilate --twins``): each planner's mean RMSE over the twins and its
    gain over the random paths of the same analysis (their mean per twin), ± 95 % CI paired by twin; '' when none was."""
    blocks = []
    for analysis in sorted({s["analysis"] for s in scores if s.get("twin_scores")}):
        block = [s for s in scores if s["analysis"] == analysis and s.get("twin_scores")]
        randoms = [s["twin_scores"] for s in block if s["planner"] == "random"]
        reference = np.mean(randoms, axis=0) if randoms else None
        lines = [f"**{analysis}** (analysis RMSE, °C, mean over {len(block[0]['twin_scores'])} twin truths: member j of the prior "
                 "in turn the truth, the others the prior, every plan's samples taken again from it)", "",
                 "| planner | scenario | twins: mean RMSE | twins: vs random (95 % CI) | against the truth |", "|---|---|---|---|---|"]
        for s in sorted(block, key=lambda s: _rank(s["planner"])):
            versus = "—" if reference is None or s["planner"] == "random" else "{:+.1f} ± {:.1f} %".format(*paired_gains(s["twin_scores"], reference))
            lines.append(f"| {s['planner']} | {s['scenario']} | {np.mean(s['twin_scores']):.4f} | {versus} | {s['score']:.4f} |")
        blocks.append("\n".join(lines))
    return "\n\n".join(blocks)


def _random_reference(scores: list[dict], block: list[dict]) -> tuple[float, str]:
    """The mean RMSE of the random path sets that a block of one scenario and fleet size is compared with, and a note
    naming them when they are not the block's own: without random paths of its own, those of the other scenarios with
    the same fleet size and environment in the same analyses (random moves do not depend on the reward)."""
    own = [s["score"] for s in block if s["planner"] == "random"]
    if own:
        return float(np.mean(own)), ""
    first, analyses = block[0], {b.get("analysis") for b in block}
    others = [s for s in scores if s["planner"] == "random" and s["n_auv"] == first["n_auv"] and environment(s) == environment(first)
              and s.get("analysis") in analyses]
    if not others:
        return np.nan, ""
    return float(np.mean([s["score"] for s in others])), f"; vs the random paths of {', '.join(sorted({s['scenario'] for s in others}))}"


def table5(paths: list[tuple[Path, dict, dict]], paper: bool = True) -> str:
    """Fleet path metrics by planner (mean ± CI over seeds) beside the paper's Table 5 (without ``paper``: alone)."""
    by_planner = defaultdict(list)
    for _, meta, fleet in paths:
        if fleet:
            by_planner[(meta["scenario"], meta["planner"])].append(fleet)
    if not by_planner:
        return "_No path metrics found._"
    header = "| scenario | planner | reward | length (km) | speed (km/h) | time (h) | reward / h | compute (s) |\n|---|---|---|---|---|---|---|---|"
    rows = []
    for (scenario, planner), fleets in sorted(by_planner.items(), key=lambda item: (item[0][0], _rank(item[0][1]))):
        cells = [_fmt(*mean_ci(f[key] for f in fleets), digits=2 if key != "computation_time_s" else 3) for key in METRICS]
        rows.append(f"| {scenario} | {planner} (n={len(fleets)}) | " + " | ".join(cells) + " |")
    theirs = [f"| paper, currents | {agent} | " + " | ".join(str(v) for v in values) + " |" for agent, values in PAPER_TABLE5.items()]
    return "\n".join([header, *rows, *(theirs if paper else [])])


def fleet_column(score: dict) -> int | str | None:
    """Table 7's column of a scored path set (and the bar of the fleet-size figure): its fleet size for a learned planner,
    ``"random"`` for random paths, None for the other planners (they are in neither)."""
    if score["planner"].endswith(FORECAST_LABEL):
        return None
    if score["planner"] == "random":
        return "random"
    return score["n_auv"] if base_name(score["planner"]) in paper_names() else None


def table7(scores: list[dict], paper: bool = True) -> str:
    """RMSE by environment × fleet size (learned planners, :func:`fleet_column`) and random, mean ± CI, beside the paper's
    Table 7 ("—" without ``paper``)."""
    cells = defaultdict(list)
    for s in scores:
        column = fleet_column(s)
        if column is not None:
            cells[(environment(s), column)].append(s["score"])
    if not cells:
        return "_No analysis of learned or random paths found._"
    lines = ["| environment | 3 AUVs | 5 AUVs | 7 AUVs | random | paper (3 / 5 / 7 / random) |", "|---|---|---|---|---|---|"]
    for env in PAPER_TABLE7:
        ours = [_fmt(*mean_ci(cells.get((env, column), []))) for column in (3, 5, 7, "random")]
        lines.append(f"| {env} | " + " | ".join(ours) + f" | {' / '.join(f'{v:.4f}' for v in PAPER_TABLE7[env]) if paper else '—'} |")
    return "\n".join(lines)


def make_figures(found: Collection, out: Path) -> list[Path]:
    """Every figure the collection supports."""
    made = []
    by_scenario = defaultdict(lambda: defaultdict(list))
    for run in found.runs:
        by_scenario[run["scenario"]][run["agent"]].append(run["rewards"])
    for scenario, curves in by_scenario.items():
        made.append(figures.reward_curves(curves, out / f"rewards_{_slug(scenario)}.png", title=f"Training reward: {scenario}"))
    if found.field is not None:
        field_ds = load_field(found.field)  # checked as every step checks it: an empty (all-fill) field is refused, not drawn
        made.append(figures.field_panels(field_ds, out / "field.png"))
        for scenario in sorted({meta["scenario"] for _, meta, _ in found.paths}):
            chosen = {}
            for path, meta, _ in sorted(found.paths, key=lambda item: item[1]["seed"]):
                if meta["scenario"] == scenario and meta["planner"] not in chosen:
                    chosen[meta["planner"]] = (path, meta)
            if not chosen:
                continue
            datasets = {p: open_paths(chosen[p][0]).load() for p in sorted(chosen, key=_rank)}
            scenario_json = json.loads(next(iter(datasets.values())).attrs.get("scenario_json", "{}"))
            made.append(figures.paths_plan(field_ds, datasets, scenario_json, out / f"paths_{_slug(scenario)}.png"))
            made.append(figures.paths_3d(datasets, out / f"paths3d_{_slug(scenario)}.png"))
    by_planner = defaultdict(list)
    by_fleet = defaultdict(list)
    fleet_sizes = [s["n_auv"] for s in found.scores]
    common = max(set(fleet_sizes), key=fleet_sizes.count) if fleet_sizes else None
    for s in found.scores:
        if s["n_auv"] == common:
            by_planner[s["planner"]].append(s["score"])
        if (column := fleet_column(s)) is not None:  # the planners of Table 7: learned ones by fleet size, and random
            by_fleet[f"{column} AUVs" if column != "random" else f"random {s['n_auv']}"].append(s["score"])
    if by_planner:
        ordered = {p: by_planner[p] for p in sorted(by_planner, key=_rank)}
        made.append(figures.rmse_bars(ordered, out / "rmse_by_planner.png", f"Analysis RMSE by planner ({common} AUVs)",
                                      {k: float(np.mean(v)) for k, v in PAPER_TABLE3.items()} if found.paper_comparable else None))
    if len(by_fleet) > 1:
        made.append(figures.rmse_bars(dict(sorted(by_fleet.items())), out / "rmse_by_fleet.png",
                                      "Analysis RMSE by fleet size (learned planners, as Table 7)"))
    for nc in found.analyses:
        with xr.open_dataset(nc) as analysis:
            made.append(figures.increment_map(analysis.load(), out / f"increment_{_slug(nc.stem)}.png"))
    for i, (_, rows) in enumerate(found.cycles):
        made.append(figures.cycle_rmse(rows, out / f"cycles{'' if len(found.cycles) == 1 else f'_{i + 1}'}.png"))
    return made


def _rank(planner: str) -> int:
    """Position of a planner in the tables (learned agents first, random last; unknown at the end)."""
    order, name = planner_order(), base_name(planner)
    return order.index(name) if name in order else len(order)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text).strip("-").lower()


def run(folders: list[Path], out: Path, *, overwrite: bool = False) -> Path:
    """Collect, draw, tabulate; return the path of report.md.

    An existing report is replaced only with ``overwrite``; the figures of the earlier report
    that this one does not draw are then removed (other files in the folder are left alone).
    Figures are drawn in a temporary folder inside ``out`` and moved in only when all are drawn.
    """
    found = collect(folders)
    out = Path(out)
    report = out / "report.md"
    files.refuse_inputs([report], {f"folders[{i}]": Path(f) for i, f in enumerate(folders)})
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder; the report folder must be a folder")
    if report.exists() and not overwrite:
        raise OutputError(f"{report}: already exists; pass --overwrite to replace the report")
    with files.output_folder(out, "report folder"):
        earlier = _figures_of(report)
        with tempfile.TemporaryDirectory(prefix=".report.", dir=out) as tmp:
            made = _drawn(found, Path(tmp))
            if not overwrite:
                files.refuse_existing([out / figure.name for figure in made])
            with files.transaction() as figures_and_report:  # report.md and its figures replaced together, or none
                for figure in made:
                    figures_and_report.stage(figure, out / figure.name)
                files.write_text(report, _markdown(found, made))
        for stale in earlier - {figure.name for figure in made}:
            (out / stale).unlink(missing_ok=True)
    for note in found.notes:  # once written (a refused report prints its one line only)
        log.warning("report: %s", note)
    return report


def _drawn(found: Collection, folder: Path) -> list[Path]:
    """:func:`make_figures` into ``folder``; a full disk or an unwritable folder is one :class:`OutputError`."""
    try:
        return make_figures(found, folder)
    except OSError as err:
        raise OutputError(f"{folder.parent}: cannot write the figures ({files.reason(err)})") from err


def _figures_of(report: Path) -> set[str]:
    """Names of the PNG figures a report.md links (plain names in its folder only)."""
    if not report.is_file():
        return set()
    names = re.findall(r"!\[[^\]]*\]\(([^)/\\]+\.png)\)", report.read_text(errors="replace"))
    return {name for name in names if not name.startswith(".")}


def _markdown(found: Collection, made: list[Path]) -> str:
    seeds = sorted({r["seed"] for r in found.runs})
    sections = [
        "# auvplan report", "",
        f"auvplan {package_version()}; {len(found.runs)} training runs (seeds {seeds or '—'}), {len(found.paths)} path sets, "
        f"{len(found.scores)} scored analyses. Means carry a 95 % confidence interval over seeds (Student t; none for n = 1). "
        "'best 3 of N' is the paper's reading: the three lowest RMSEs of all our runs.", "",
    ]
    if found.notes:
        sections += ["## Notes", "", *(f"- {note}" for note in found.notes), ""]
    paper = found.paper_comparable
    sections += [
        "## Table 3 — analysis RMSE by planner", "", table3(found.scores, paper), "",
        "## Table 5 — path metrics (fleet)", "", table5(found.paths, paper), "",
        "## Table 7 — analysis RMSE by environment and fleet size (learned planners)", "", table7(found.scores, paper), "",
    ]
    if twins := twins_table(found.scores):
        sections += ["## Analysis RMSE in expectation over twin truths", "", twins, ""]
    for path, rows in found.cycles:
        sections += [f"## The observe–assimilate cycle ({path.parent.name}/{path.name})", "", cycle_table(rows), ""]
    sections += ["## Figures", ""]
    sections += [f"![{figure.stem}]({figure.name})" for figure in made]
    return "\n".join(sections) + "\n"
