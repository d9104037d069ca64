"""``auvplan assimilate``: prior ensemble + AUV samples (+ truth) → analysis.nc, scored."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.contracts import (
    ANALYSIS_FORMAT,
    CF_COORDINATES,
    CONVENTIONS,
    TEMP_RANGE,
    ScoredPaths,
    check_range_option,
    compare_json,
    format_kind,
    set_names,
)
from auvplan.da.window import CycleResult, Observations, Settings, layer_rmse, layer_spread, rmse_over_spread, run_window, score
from auvplan.errors import ConfigError
from auvplan.geo import wrap_longitude
from auvplan.loaders import load_prior, observations_from, truth_from, truth_on
from auvplan.obs_readers import Samples, kind_of, open_observations
from auvplan.ocean import ingest
from auvplan.schema import validated
from auvplan.stats import gain_percent


@dataclass
class Scored:
    """One assimilated path set: its window's result, the samples assimilated and its record in analysis.nc's ``compare``."""

    paths: Path
    result: CycleResult
    observations: Observations
    record: ScoredPaths


@dataclass(frozen=True)
class Options:
    """What an assimilation of path sets is, apart from its data (as DAPPER's ``HiddenMarkovModel`` holds a twin experiment).

    ``settings`` (the filter and the window), ``members`` of the prior to use (None: all), ``seed`` of every
    random draw (each path set meets the same numbers), ``twins`` (> 0: also score every path set against that
    many twin truths, :func:`twin_scores`) and the plausible range of the samples, °C.
    """

    settings: Settings = field(default_factory=Settings)
    members: int | None = None
    seed: int = 0
    twins: int = 0
    temp_range: tuple[float, float] = TEMP_RANGE

    def provenance(self, members: int, chunks: dict | None) -> dict:
        """The options recorded in analysis.nc's provenance, with the ``members`` used and the prior's ``chunks``."""
        return self.settings.options() | {"members": members, "seed": self.seed, "chunks": chunks, "twins": self.twins}


def run(
    prior_path: Path, obs_path: Path, output: Path, *, truth_path: Path | None = None, settings: Settings | None = None,
    members: int | None = None, seed: int = 0, compare: list[Path] | tuple = (), overwrite: bool = False, on_frame=None,
    chunks: dict | None = None, client=None, temp_range: tuple[float, float] = TEMP_RANGE, twins: int = 0, twin_truths: Path | None = None,
) -> list[Scored]:
    """Assimilate ``obs_path`` (and each ``compare`` path set) into the prior; write ``output``.

    ``chunks`` reads the prior lazily in dask blocks (see :func:`load_prior`); a ``distributed``
    ``client`` runs the local analyses and the propagation on its workers. Neither changes the result.
    ``on_frame(done, total)`` is called after each frame analysed: ``done`` of the ``total`` frames of every path set.
    Observations outside ``temp_range`` (°C) are refused. ``output`` may be none of the inputs. ``twins`` > 0 also
    scores every path set against that many twin truths (:func:`twin_scores`; no truth needed), kept in ``compare``:
    members of ``twin_truths`` (a twins.nc of ``auvplan synth --twins``, held out of the prior) or, without it, of the prior.
    """
    options = Options(settings or Settings(), members, seed, twins, temp_range)
    validated(options.settings, "assimilate options")
    check_range_option(temp_range)
    output = Path(output)
    inputs = {"prior": Path(prior_path), "obs": Path(obs_path)} | ({"truth": Path(truth_path)} if truth_path else {}) | (
        {"twin_truths": Path(twin_truths)} if twin_truths else {})
    sources = [Path(obs_path), *map(Path, compare)]
    check_roles(Path(prior_path), sources)
    with files.claim([output], inputs | {f"compare[{i}]": p for i, p in enumerate(sources[1:])}, overwrite):
        prior = load_prior(prior_path, members, np.random.default_rng(seed), chunks, temp_range)
        held_out = held_out_truths(prior, twin_truths, twins, temp_range) if twin_truths is not None else None
        if held_out is None:
            check_twins(twins, prior.sizes["member"], prior_path)
        check_twins_world(twins, truth_path)
        truth = truth_on(prior, truth_path, temp_range) if truth_path is not None else None
        with ingest.read_errors(prior_path):  # (a prior read in --chunks is read as the filter reaches its frames)
            dataset, scored = assimilated(prior, truth, [(str(path), open_observations(path)) for path in sources], options, on_frame,
                                          client, held_out)
        dataset.attrs.update(files.provenance("assimilate", options.provenance(prior.sizes["member"], chunks), inputs))
        files.write_netcdf(dataset, output)  # (in the encoding analysis_dataset gave it)
        return scored


def assimilated(prior: xr.Dataset, truth: xr.DataArray | None, path_sets: list[tuple[str, xr.Dataset]], options: Options,
                on_frame=None, client=None, twin_truths: list[xr.DataArray] | None = None) -> tuple[xr.Dataset, list[Scored]]:
    """analysis.nc (without provenance) and the scored path sets: each path set assimilated and scored against the
    truth, then with ``options.twins`` against each twin truth (the one function behind the step and ``auvplan.assimilate``).

    Parameters
    ----------
    prior
        ``temp(member, time, depth, lat, lon)`` (and ``u``, ``v``), as :func:`~auvplan.loaders.prior_from` gives it.
    truth
        The truth at the prior's frames (:func:`~auvplan.loaders.truth_from`), or None: no scores against it.
    path_sets
        (name in messages, opened paths dataset) of each path set; the analysis is the first's,
        ``attrs["compare"]`` the records (:class:`~auvplan.contracts.ScoredPaths`) of all.
    on_frame
        ``on_frame(done, total)`` after each frame analysed: ``done`` of the ``total`` frames of every analysis.
    client
        A ``dask.distributed`` client for the local analyses and the propagation.
    twin_truths
        Held-out twin truths at the prior's frames (:func:`held_out_truths`); None: the prior's own members.
    """
    runs = 1 + options.twins  # the analyses made: one per path set against the truth, and one per set and twin
    dataset, scored = analyse(prior, truth, path_sets, options, _share(on_frame, 0, runs), client)
    if options.twins:
        for item, rmse in zip(scored, twin_scores(prior, path_sets, options, on_frame, client, twin_truths)):
            item.record = replace(item.record, twin_scores=tuple(rmse))
        dataset = with_comparison(dataset, scored)
    return dataset, scored


def analyse(prior: xr.Dataset, truth: xr.DataArray | None, path_sets: list[tuple[str, xr.Dataset]], options: Options,
            on_frame=None, client=None) -> tuple[xr.Dataset, list[Scored]]:
    """Assimilate each path set into the prior and score it against ``truth`` (:func:`assimilated` without the twins); every
    path set is read and checked before any is assimilated."""
    scored, frames, sampled = [], prior.sizes["time"], []
    for source, paths in path_sets:
        window_rng = np.random.default_rng(options.seed)  # every path set meets the same random numbers
        obs, meta = observations_from(paths, source, truth, options.settings.sensor, window_rng, options.temp_range, prior)
        sampled.append((source, replace(obs, lon=wrap_longitude(obs.lon, prior.lon.values)), meta, window_rng))  # (the prior's lon)
    for n, (source, obs, meta, window_rng) in enumerate(sampled):
        progress = None if on_frame is None else lambda k, n=n: on_frame(n * frames + k + 1, len(path_sets) * frames)
        result = run_window(prior, obs, options.settings, window_rng, progress, client=client)
        scores = (score(result.prior_mean, truth.values), score(result.mean, truth.values)) if truth is not None else (None, None)
        record = ScoredPaths(Path(source).name, *scores, **meta, n_obs=int(obs.value.size), samples_sha256=obs.digest())
        scored.append(Scored(Path(source), result, obs, record))
    dataset = analysis_dataset(prior, scored[0], truth, options.settings)
    return with_comparison(dataset, scored), scored


def check_roles(prior: Path, path_sets: list[Path]) -> None:
    """Refuse, by the files' ``auvplan_format`` tags, a paths file given as the prior and a file of another format given as a
    path set (the first as ``--obs``, the others as ``--compare``), asking whether ``--prior`` and ``--obs`` were swapped."""
    kinds = {path: format_kind(_format_tag(path)) for path in (prior, *path_sets)}
    paths_kind = format_kind("paths")
    if kinds[prior] == paths_kind:
        swapped = kinds[path_sets[0]] != paths_kind
        raise ConfigError(f"--prior {prior}: is {kinds[prior]} ({_format_tag(prior)}), not an ensemble or forecast"
                          + (f"; did you swap --prior and --obs? (--obs {path_sets[0]} is not a paths file)" if swapped else ""))
    for flag, path in zip(("--obs", *["--compare"] * (len(path_sets) - 1)), path_sets):
        if kinds[path] is not None and kinds[path] != paths_kind:
            raise ConfigError(f"{flag} {path}: is {kinds[path]} ({_format_tag(path)}), not a paths file from auvplan plan")


def _format_tag(path: Path) -> str | None:
    """The ``auvplan_format`` attribute of a NetCDF file, or None (none, or a file the loaders will refuse with their own message)."""
    try:
        with xr.open_dataset(path, decode_cf=False) as ds:
            tag = ds.attrs.get("auvplan_format")
    except Exception:  # noqa: BLE001 - missing, not NetCDF, damaged: the loader that reads it says so
        return None
    return None if tag is None else str(tag)


def with_comparison(dataset: xr.Dataset, scored: list[Scored]) -> xr.Dataset:
    """``dataset`` with every path set's scores as variables on a ``planner`` dimension (:func:`set_names` its coordinate):
    ``paths_file``, ``n_auv``, ``run_seed``, ``score_prior``, ``score_analysis`` (°C, NaN without a truth) and, with twins,
    ``twin_score (planner, twin)``; and the records as JSON in ``attrs["compare"]`` (provenance)."""
    records = [item.record for item in scored]

    def scores(key: str) -> np.ndarray:
        return np.array([np.nan if getattr(r, key) is None else getattr(r, key) for r in records], np.float64)

    data = {
        "paths_file": ("planner", np.array([r.paths for r in records], dtype=object), {"long_name": "paths file of the set"}),
        "n_auv": ("planner", np.array([r.n_auv for r in records], np.int32), {"long_name": "fleet size", "units": "1"}),
        "run_seed": ("planner", np.array([r.seed for r in records], np.int32), {"long_name": "seed the paths were planned with"}),
        "score_prior": ("planner", scores("score_prior"), {"units": "degC", "long_name": "RMSE of the prior mean against the truth"}),
        "score_analysis": ("planner", scores("score"), {"units": "degC", "long_name": "RMSE of the analysis mean against the truth"}),
    }
    if records[0].twin_scores is not None:
        data["twin_score"] = (("planner", "twin"), np.array([r.twin_scores for r in records], np.float64),
                              {"units": "degC", "long_name": "RMSE of the analysis mean against twin truth j"})
    planner = ("planner", np.array(set_names(records), dtype=object), {"long_name": "path set (its planner; its file where two share one)"})
    out = dataset.drop_vars([name for name in data if name in dataset]).assign_coords(planner=planner).assign(data)
    out.attrs["compare"] = compare_json(records)
    return out


def check_twins(twins: int, members: int, prior_path) -> None:
    """``twins`` must name members of the prior, each leaving a prior of at least 2: one line naming ``--twins`` otherwise."""
    if twins < 0 or twins > members or (twins and members < 3):
        raise ConfigError.naming(f"{{twins}}: must be 0 … {members if members >= 3 else 0} with the {members} members of {prior_path} "
                                 f"(each twin's prior is the other members), got {twins}", twins=("--twins", "twins"))


def held_out_truths(prior: xr.Dataset, path: Path, twins: int, temp_range: tuple[float, float] = TEMP_RANGE) -> list[xr.DataArray]:
    """The first ``twins`` members of ``path`` (twins.nc: members held out of the prior), each a truth at the prior's frames
    (:func:`~auvplan.loaders.truth_from`'s checks); fewer members than asked is one line naming ``--twins``."""
    ds = ingest.open_dataset(path)
    if "member" not in ds.dims or not 1 <= twins <= ds.sizes["member"]:
        raise ConfigError(f"--twins: must be 1 … {ds.sizes.get('member', 0)} with the held-out members of {path} (--twin-truths), got {twins}")
    return [truth_from(prior, ds.isel(member=j, drop=True), path, temp_range) for j in range(twins)]


def check_twins_world(twins: int, truth_path) -> None:
    """Twins are members taken as truths (an identical twin); refuse them beside a truth that says it is not one
    (``nature = "fraternal"``, auvplan synth --nature fraternal): their scores would judge another world."""
    if twins and truth_path is not None and ingest.open_dataset(truth_path).attrs.get("nature") == "fraternal":
        raise ConfigError(f"--twins: the truth {truth_path} is a fraternal nature run, not a member of the ensemble, so twin truths "
                          "(members) would score the identical world instead; score against --truth alone, or give the twins an ocean "
                          "of auvplan synth --nature identical")


def twin_scores(prior: xr.Dataset, path_sets: list[tuple[str, xr.Dataset]], options: Options, on_frame=None, client=None,
                twin_truths: list[xr.DataArray] | None = None) -> list[list[float]]:
    """Each path set's analysis RMSE (°C) against ``twins`` twin truths, each set's samples taken again from the twin at
    the same places and times (by the settings' sensor) — a perfect-model twin experiment of each plan, which needs no
    truth. With ``twin_truths`` (held out of the prior, :func:`held_out_truths`) twin ``j`` is the truth and the whole
    prior its prior: no planner saw it. Without, member ``j`` of the prior is the truth and the other members its prior;
    planners that read the prior's ensemble tables saw member ``j`` among the others (experiments/twins.py ``--own-fields``
    measures what that is worth). ``on_frame`` as in :func:`assimilated`, over all the twins."""
    if any(isinstance(paths, Samples) or kind_of(paths) is not None for _, paths in path_sets):
        raise ConfigError("--twins: takes auvplan's own paths files (a twin resamples their positions); a file from the sea has its own values")
    resampled = [(source, paths.drop_vars("temp_obs", errors="ignore")) for source, paths in path_sets]
    scores = np.empty((len(path_sets), options.twins))
    for j in range(options.twins):
        if twin_truths is not None:
            truth, twin_prior = twin_truths[j], prior
        else:
            truth, twin_prior = prior["temp"].isel(member=j, drop=True), prior.drop_isel(member=j)
        _, scored = analyse(twin_prior, truth, resampled, options, _share(on_frame, j + 1, options.twins + 1), client)
        scores[:, j] = [item.record.score for item in scored]
    return scores.tolist()


def _share(on_frame, part: int, parts: int):
    """``on_frame`` for part ``part`` of ``parts`` equal runs of analyses (None passes through)."""
    if on_frame is None:
        return None
    return lambda done, total: on_frame(part * total + done, parts * total)


def analysis_dataset(prior: xr.Dataset, scored: Scored, truth: xr.DataArray | None, settings: Settings) -> xr.Dataset:
    """analysis.nc (see docs/formats.md)."""
    result, obs = scored.result, scored.observations
    cube = ("time", "depth", "lat", "lon")
    coords = {d: (d, prior[d].values, CF_COORDINATES[d]) for d in cube}
    # the observations' positions: units (and positive) but no standard_name, so that CF readers (cf_xarray's
    # ds.cf["latitude"], …) find one latitude, longitude, depth and time in the file, the grid's
    where = {name: {k: v for k, v in CF_COORDINATES[name].items() if k not in ("axis", "standard_name")} | {"long_name": f"{name} of the observation"}
             for name in ("time", "lon", "lat", "depth")}
    kind = str(prior["temp"].attrs.get("standard_name", "sea_water_temperature"))
    data = {
        "temp_mean": (cube, result.mean, {"units": "degC", "standard_name": kind, "long_name": f"analysis ensemble mean {kind.replace('_', ' ')}"}),
        "temp_spread": (cube, result.spread, {"units": "degC", "long_name": "analysis ensemble standard deviation"}),
        "temp_prior_mean": (cube, result.prior_mean, {"units": "degC", "long_name": "prior ensemble mean (no observations)"}),
        "ess": (("time",), result.ess, {"units": "1", "long_name": "effective sample size (lpf: mean over the points observations reach)"}),
        "obs_time": (("obs",), obs.time, where["time"]), "obs_lon": (("obs",), obs.lon, where["lon"]),
        "obs_lat": (("obs",), obs.lat, where["lat"]), "obs_depth": (("obs",), obs.depth, where["depth"]),
        "obs_value": (("obs",), obs.value, {"units": "degC", "long_name": "observed temperature"}),
        "obs_prior_mean": (("obs",), result.obs_background, {"units": "degC", "long_name": "background mean at the observation"}),
        "obs_analysis_mean": (("obs",), result.obs_analysis, {"units": "degC", "long_name": "analysis mean at the observation"}),
    }
    attrs = {"Conventions": CONVENTIONS, "title": "ensemble analysis (auvplan assimilate)", "auvplan_format": ANALYSIS_FORMAT,
             "method": settings.options()["method"], "members": prior.sizes["member"], "n_obs": int(obs.value.size)}
    spreads = {"prior": prior["temp"].astype(np.float64).std("member", ddof=1).transpose(*cube).values, "analysis": result.spread}
    for name, spread in spreads.items():
        data[f"spread_{name}"] = (("time", "depth"), layer_spread(spread),
                                  {"units": "degC", "long_name": f"{name} ensemble spread (root mean variance) over the water of a frame and layer"})
    if truth is not None:
        for name, mean in (("prior", result.prior_mean), ("analysis", result.mean)):
            data[f"rmse_{name}"] = (("time", "depth"), layer_rmse(mean, truth.values),
                                    {"units": "degC", "long_name": f"RMSE of the {name} mean against the truth, over the water of a frame and layer"})
            attrs[f"rmse_over_spread_{name}"] = rmse_over_spread(mean, spreads[name], truth.values)
        record = scored.record
        attrs |= {"score_prior_degC": record.score_prior, "score_analysis_degC": record.score,
                  "improvement_percent": gain_percent(record.score, record.score_prior)}
    # float32, one chunk per frame, uncompressed: written at memory speed, read a frame at a time
    frame = {"dtype": "float32", "chunksizes": (1, *result.mean.shape[1:])}
    coords["obs"] = ("obs", np.arange(obs.value.size, dtype=np.int32), {"long_name": "observation number (the path set's valid samples in order)"})
    return files.with_encoding(xr.Dataset(data, coords=coords, attrs=attrs), dict.fromkeys(("temp_mean", "temp_spread", "temp_prior_mean"), frame))
