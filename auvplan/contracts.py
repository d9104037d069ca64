"""Names, dimensions, units and format versions of the files passed between steps.

``validate_*`` functions list exactly what is missing or wrong, so a later step can reject a
file with one clear message instead of failing deep inside.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.errors import ConfigError, InputError, brief
from auvplan.parallel import compute

CONVENTIONS = "CF-1.8"  # of field.nc, paths.nc, analysis.nc and synth's files
FIELD_FORMAT = "field/1"
FIELD_VARIABLES = {
    "temp": ("time", "depth", "lat", "lon"),
    "temp_rg": ("time", "depth", "lat", "lon"),
    "dtemp": ("gtime", "depth", "lat", "lon"),
    "dtemp_rg": ("gtime", "depth", "lat", "lon"),
    "mask": ("depth", "lat", "lon"),
    "temp_rg_quantiles": ("quantile",),
    "temp_rg_references": ("quantile",),
    "dtemp_rg_quantiles": ("quantile",),
    "dtemp_rg_references": ("quantile",),
}
FIELD_CURRENTS = {"u": ("time", "depth", "lat", "lon"), "v": ("time", "depth", "lat", "lon")}
# written by ``prep --ensemble``, read by the info reward (auvplan.env.info)
FIELD_INFO = {"info_anomaly": ("time", "depth", "lat", "lon", "mode"), "info_gain": ("time", "depth", "lat", "lon")}
INFO_ATTRIBUTES = ("localization_km", "localization_m", "obs_error", "members")  # and "taper" (tables of the tapered r_info)

SYNTH_FILES = ("forecast.nc", "currents.nc", "truth.nc", "ensemble.nc")
TWINS_FILE = "twins.nc"  # synth --twins: members held out of ensemble.nc, in its layout

# Plausible sea water temperatures, °C: sea ice forms near −1.9 °C, the warmest open seas stay
# below about 35 °C. Values outside are almost always a decoding problem (packed integers
# without scale_factor, kelvin without units, a fill value that is not declared); a user who
# knows better widens the range with --temp-range.
TEMP_RANGE = (-5.0, 45.0)
# an observation error (standard deviation, °C) a filter may assume: below, the analysis' inverse of R overflows
# (letkf's SVD fails at 1e-300); above, no sample tells anything
OBS_ERROR_RANGE = (1e-3, 100.0)
JITTER_MAX = 10.0  # pf/lpf regularisation noise, in prior spreads: beyond, the analysis is the noise

# CF attributes of the coordinates of every file auvplan writes (on a grid and along trajectories alike)
CF_COORDINATES = {
    "lon": {"standard_name": "longitude", "units": "degrees_east", "axis": "X"},
    "lat": {"standard_name": "latitude", "units": "degrees_north", "axis": "Y"},
    "depth": {"standard_name": "depth", "units": "m", "positive": "down", "axis": "Z"},
    "time": {"standard_name": "time", "axis": "T"},
}

# paths/2: CF trajectories on dims (trajectory, obs); paths/1, written before auvplan used CF's names, had (auv, step)
PATHS_FORMAT = "paths/2"
PATHS_FORMATS = ("paths/1", PATHS_FORMAT)  # what readers accept
PATHS_DIMS = ("trajectory", "obs")
PATHS_COORDINATES = {"lon": "degrees_east", "lat": "degrees_north", "depth": "m"}
# what a file's auvplan_format says it is, by the part before the version (for messages: "a paths file (paths/2)")
FORMAT_KINDS = {"field": "a planning field from auvplan prep", "paths": "a paths file from auvplan plan",
                "analysis": "an analysis from auvplan assimilate"}
# a paths file's attribute obs_source when its temp_obs were sampled from the forecast field (plan without --truth)
FORECAST_SOURCE = "forecast field"

ANALYSIS_FORMAT = "analysis/1"  # analysis.nc of assimilate (docs/formats.md); its attribute compare: a JSON list of ScoredPaths


@dataclass(frozen=True)
class ScoredPaths:
    """One scored path set: an entry of analysis.nc's ``compare`` attribute (the first is the analysis's own path set).

    What the paths file says of itself (:func:`auvplan.loaders.paths_meta`) and the scores; RMSEs are of the
    ensemble mean against the truth over the water of every frame (per layer, averaged over layers), °C.
    """

    paths: str  # the paths file's name
    score_prior: float | None  # the prior mean's RMSE; None without a truth
    score: float | None  # the analysis mean's RMSE; None without a truth
    planner: str
    scenario: str
    n_auv: int
    seed: int = 0  # the plan's seed (paths attribute run_seed)
    currents: bool = False
    obstacles: int = 0  # obstacle shapes in the scenario
    reward: str = "gradient"  # the sampling reward the planner was trained or run on
    n_obs: int | None = None  # the samples assimilated (None in analyses written before it was recorded)
    obs_source: str = "truth"  # what the paths file's temp_obs sampled: the truth, or FORECAST_SOURCE (plan without --truth)
    samples_sha256: str | None = None  # Observations.digest() of the samples: the same path set, however its files are named
    twin_scores: tuple[float, ...] | None = None  # the analysis RMSE against each twin truth (assimilate --twins)

    def to_json(self) -> dict:
        """The record as ``compare`` stores it (``twin_scores`` only where there are some)."""
        record = dataclasses.asdict(self)
        if self.twin_scores is None:
            del record["twin_scores"]
        else:
            record["twin_scores"] = list(self.twin_scores)
        return record


def set_names(records: list[ScoredPaths]) -> list[str]:
    """What the table's rows and analysis.nc's ``planner`` coordinate call each path set (:class:`ScoredPaths` records): its
    planner, with the file's name where two sets share a planner (and its place in the list where they share that too)."""
    from collections import Counter

    planners = Counter(record.planner for record in records)
    names = [f"{r.planner} ({r.paths})" if planners[r.planner] > 1 else r.planner for r in records]
    counts = Counter(names)
    return [f"{name} #{i + 1}" if counts[name] > 1 else name for i, name in enumerate(names)]


def compare_json(records: list[ScoredPaths]) -> str:
    """analysis.nc's ``compare`` attribute of ``records``."""
    return json.dumps([record.to_json() for record in records])


SCORED_FIELDS = {"paths": str, "planner": str, "scenario": str, "n_auv": int}  # what every compare entry has


def scored_paths(entries: object, path: str | Path) -> list[ScoredPaths]:
    """The records of a decoded ``compare`` attribute of ``path``; anything else is one :class:`InputError`.

    Keys that the record does not know (from a later auvplan) are ignored; missing optional ones take their defaults.
    """
    known = {f.name for f in dataclasses.fields(ScoredPaths)}

    def valid(entry) -> bool:
        scores = [entry.get(k) for k in ("score_prior", "score")] + list(entry.get("twin_scores") or [])
        return (all(isinstance(entry.get(k), t) for k, t in SCORED_FIELDS.items())
                and all(x is None or (isinstance(x, int | float) and not isinstance(x, bool)) for x in scores))

    if not isinstance(entries, list) or not all(isinstance(e, dict) and valid(e) for e in entries):
        raise InputError(f"{path}: its compare attribute is not a list of scored path sets (each with paths, scenario, n_auv, planner, score)")
    return [ScoredPaths(**{k: v for k, v in e.items() if k in known} | ({"twin_scores": tuple(e["twin_scores"])} if e.get("twin_scores") else {}))
            for e in entries]


def format_kind(tag: object) -> str | None:
    """What an ``auvplan_format`` attribute (e.g. ``"paths/2"``) says a file is (:data:`FORMAT_KINDS`), or None."""
    return FORMAT_KINDS.get(str(tag).split("/")[0]) if tag is not None else None


def field_problems(ds: xr.Dataset) -> list[str]:
    """Everything that keeps ``ds`` from being a valid field.nc (empty list if valid)."""
    problems = []
    if ds.attrs.get("auvplan_format") != FIELD_FORMAT:
        problems.append(f"attribute auvplan_format is {brief(ds.attrs.get('auvplan_format'))}, expected {FIELD_FORMAT!r}")
    expected = dict(FIELD_VARIABLES)
    if "u" in ds or "v" in ds:
        expected.update(FIELD_CURRENTS)
    if any(name in ds for name in FIELD_INFO):
        expected.update(FIELD_INFO)
        if "info_gain" in ds:
            attrs = ds["info_gain"].attrs
            if "taper" not in attrs:
                problems.append("variable 'info_gain' was made by an older auvplan (a box, before the tapered r_info): "
                                "prep the field again with --ensemble")
            problems += [f"variable 'info_gain' lacks attribute '{a}'" for a in INFO_ATTRIBUTES if a not in attrs]
        if "mode" in ds.dims and ds.sizes["mode"] < 1:
            problems.append("dimension 'mode' is empty")
    for name, dims in expected.items():
        if name not in ds:
            problems.append(f"variable '{name}' is missing")
        elif tuple(ds[name].dims) != dims:
            problems.append(f"variable '{name}' has dims {tuple(ds[name].dims)}, expected {dims}")
    for coord in ("lon", "lat", "depth"):
        if coord in ds.coords and ds[coord].dims != (coord,):
            problems.append(f"coordinate '{coord}' has dims {ds[coord].dims}, expected ('{coord}',) (a regular grid)")
        elif coord in ds.coords and not bool((ds[coord].diff(coord) > 0).all()):
            problems.append(f"coordinate '{coord}' is not ascending")
    if {"time", "gtime"} <= set(ds.sizes) and ds.sizes["gtime"] != ds.sizes["time"] - 1:
        problems.append(f"gtime has {ds.sizes['gtime']} frames, expected time - 1 = {ds.sizes['time'] - 1}")
    return problems


def field_value_problems(ds: xr.Dataset) -> list[str]:
    """Non-finite values in the water cells (``mask`` = 1) of a loaded field.nc (empty list if none).

    prep never writes them; a hand-edited or foreign file may hold them, and one NaN or inf in a
    water cell turns rewards, observations and metrics into NaN.
    """
    if "mask" not in ds:
        return []
    water = ds["mask"].values.astype(bool)
    problems = []
    for name in ("temp", "temp_rg", "dtemp", "dtemp_rg", "u", "v"):
        if name in ds and ds[name].dims[1:] == ds["mask"].dims:
            bad = int((~np.isfinite(ds[name].values[:, water])).sum())
            if bad:
                problems.append(f"variable '{name}' has {bad} non-finite values in water cells (mask = 1)")
    return problems


def check_temperature_range(values, valid: tuple[float, float], what: str, option: str) -> None:
    """Raise an :class:`InputError` naming ``what`` if a finite-or-infinite temperature (°C; NaN
    ignored; numpy or dask) lies outside ``valid``; ``option`` is the option that widens it."""
    lo, hi = (float(compute(f(values))) for f in (np.nanmin, np.nanmax))
    if lo < valid[0] or hi > valid[1]:
        raise InputError(f"{what}: temperatures {lo:.4g} … {hi:.4g} °C lie outside the plausible {valid[0]:g} … {valid[1]:g} °C "
                         f"(packed integers without scale_factor? kelvin without units?); if they are right, pass {option} LO,HI")


def range_problem(valid: tuple[float, float]) -> str | None:
    """What is wrong with a (lowest, highest) temperature range, or None: two finite numbers, lowest below highest."""
    if len(valid) == 2 and np.all(np.isfinite(valid)) and valid[0] < valid[1]:
        return None
    return f"must be LO,HI with LO < HI (°C), got {','.join(map(str, valid))}"


def check_range_option(valid: tuple[float, float], option: str = "--temp-range") -> None:
    """Raise a :class:`ConfigError` naming ``option`` for a bad range (:func:`range_problem`)."""
    if (problem := range_problem(valid)) is not None:
        raise ConfigError(f"{option} {problem}")


def has_info(ds: xr.Dataset) -> bool:
    """Whether a field.nc carries the ensemble tables of the info reward."""
    return all(name in ds for name in FIELD_INFO)


def _validated(ds: xr.Dataset, problems: list[str], path: str | Path, what: str) -> xr.Dataset:
    if problems:
        raise InputError(f"{path}: not a valid {what} ({'; '.join(problems)})")
    return ds


def validate_field(ds: xr.Dataset, path: str | Path, values: bool = False) -> xr.Dataset:
    """Return ``ds`` if it is a valid field.nc, else raise one :class:`InputError` listing the problems;
    with ``values`` (a loaded ``ds``), also its water cells are checked (:func:`field_value_problems`)."""
    problems = field_problems(ds)
    return _validated(ds, problems + (field_value_problems(ds) if values and not problems else []), path, "field.nc")


def paths_problems(ds: xr.Dataset) -> list[str]:
    """CF DSG trajectory checks of a paths.nc (dims ``trajectory``, ``obs``): featureType, cf_role, coordinates, units, dims."""
    problems = []
    if ds.attrs.get("featureType") != "trajectory":
        problems.append(f"attribute featureType is {brief(ds.attrs.get('featureType'))}, expected 'trajectory'")
    roles = [name for name, var in ds.variables.items() if var.attrs.get("cf_role") == "trajectory_id"]
    if len(roles) != 1:
        problems.append(f"expected one variable with cf_role='trajectory_id', found {len(roles)}")
    elif ds[roles[0]].dims != PATHS_DIMS[:1]:
        problems.append(f"'{roles[0]}' has dims {ds[roles[0]].dims}, expected {PATHS_DIMS[:1]}")
    for name, units in PATHS_COORDINATES.items():
        if name not in ds:
            problems.append(f"coordinate '{name}' is missing")
        elif ds[name].attrs.get("units") != units:
            problems.append(f"'{name}' has units {brief(ds[name].attrs.get('units'))}, expected {units!r}")
        elif ds[name].dims != PATHS_DIMS:
            problems.append(f"'{name}' has dims {ds[name].dims}, expected {PATHS_DIMS}")
    if "depth" in ds and ds["depth"].attrs.get("positive") != "down":
        problems.append("'depth' must have positive='down'")
    if "time" not in ds or not np.issubdtype(ds["time"].dtype, np.datetime64):
        problems.append("'time' is missing or not a CF time")
    for name in ("time", "valid", "temp_obs"):
        if name in ds and ds[name].dims != PATHS_DIMS:
            problems.append(f"'{name}' has dims {ds[name].dims}, expected {PATHS_DIMS}")
    if "temp_obs" in ds and ds["temp_obs"].attrs.get("units") != "degC":
        problems.append("'temp_obs' must be in degC")
    problems += [f"'{name}' holds {ds[name].dtype} values, expected numbers" for name in (*PATHS_COORDINATES, "temp_obs", "valid")
                 if name in ds and ds[name].dtype.kind not in "biuf"]
    return problems


def paths_upgraded(ds: xr.Dataset) -> xr.Dataset:
    """A paths file in the paths/2 layout: one of paths/1 (dims ``auv``, ``step``, written before
    auvplan used CF's names) has its dims renamed to ``trajectory``, ``obs``; others are returned as they are."""
    if "auv" in ds.dims:
        ds = ds.swap_dims(auv="trajectory") if "trajectory" in ds.variables and ds["trajectory"].dims == ("auv",) else ds.rename(auv="trajectory")
    if "step" in ds.dims:
        ds = ds.rename(step="obs")
    return ds


def validate_paths(ds: xr.Dataset, path: str | Path) -> xr.Dataset:
    """Return ``ds`` if it is a valid paths file, else one :class:`InputError` listing the problems."""
    return _validated(ds, paths_problems(ds), path, "paths file")
