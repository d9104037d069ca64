"""The Python API: the pipeline's steps on xarray datasets, in memory.

Each function does what its command does (``auvplan synth``, ``prep``, ``plan``, ``assimilate``)
with the same checks, the same errors (:mod:`auvplan.errors`, one line each) and the same numbers,
but takes and returns :class:`xarray.Dataset` objects instead of files. A dataset may be lazy
(dask-backed, e.g. ``xr.open_dataset(path, chunks={"time": 1})``, ``xr.open_zarr``, an OPeNDAP
URL): it is read where a step needs its values, not before. Results carry the provenance
attributes of the files (options, versions) without input hashes, since there are no input files.

>>> import auvplan
>>> ocean = auvplan.synth(resolution=0.5, layers=8, members=3)          # doctest: +SKIP
>>> field = auvplan.prepare(ocean["forecast"], ocean["currents"])        # doctest: +SKIP
>>> paths = auvplan.plan(field, "examples/scenarios/table4.yaml", planner="greedy", truth=ocean["truth"])  # doctest: +SKIP
>>> analysis = auvplan.assimilate(ocean["ensemble"], paths, truth=ocean["truth"])  # doctest: +SKIP
>>> analysis.attrs["improvement_percent"]                                # doctest: +SKIP

Messages name a dataset by its file (``ds.encoding["source"]``) when it was opened from one, else
by its role (``"forecast"``, ``"prior"``, …).

The datasets returned carry the encoding of the command's file on their variables, so that
``ds.to_netcdf(path)`` writes the file the command writes (CF-1.8, float32 where it stores
float32); :func:`save` writes it as the command does (atomically, refusing an existing file
without ``overwrite``). A HYCOM subset is opened with ``xr.open_dataset(path, decode_times=False)``:
xarray cannot decode its ``tau`` ("hours since analysis"), auvplan decodes only its time.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.contracts import TEMP_RANGE, check_range_option
from auvplan.da.methods import make_filter
from auvplan.da.observe import Sensor
from auvplan.da.window import Settings
from auvplan.env import Scenario
from auvplan.errors import AuvplanError, ConfigError, InputError, brief
from auvplan.loaders import field_from, prior_from, truth_from
from auvplan.ocean import ingest
from auvplan.ocean.synth import SynthConfig
from auvplan.planners import choose
from auvplan.schema import check_number, from_dict, validated
from auvplan.steps import assimilate as assimilate_step
from auvplan.steps import ensemble as ensemble_step
from auvplan.steps import plan as plan_step
from auvplan.steps import prep as prep_step
from auvplan.steps import synth as synth_step

__all__ = ["assimilate", "ensemble", "plan", "prepare", "save", "synth"]


def _python_errors(function):
    """``function`` raising its errors as the API spells them: naming its arguments (``overwrite=True``), not the command
    line's flags (:meth:`~auvplan.errors.AuvplanError.in_python`)."""

    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        try:
            return function(*args, **kwargs)
        except AuvplanError as err:
            python = err.in_python()
            if python is err:
                raise
            raise python from None

    return wrapper


@_python_errors
def synth(**options) -> dict[str, xr.Dataset]:
    """The synthetic South China Sea of ``auvplan synth``, in memory.

    Parameters
    ----------
    **options
        Fields of :class:`~auvplan.ocean.synth.SynthConfig` (``seed``, ``resolution`` in degrees,
        ``hours``, ``layers``, ``members``, …); unknown keys and bad values are a ConfigError.

    Returns
    -------
    dict
        ``"forecast"`` (POM-like: ``t``, land −10), ``"currents"``, ``"truth"``, ``"ensemble"``: the
        datasets the files hold, as they are before writing (the files store truth, ensemble and
        currents as float32 rounded to 0.001, so a field prepared from them differs by that rounding).
    """
    layouts, _ = synth_step.simulated(from_dict(SynthConfig, options, "synth"))
    return {name.removesuffix(".nc"): ds for name, ds in layouts.items()}


@_python_errors
def prepare(forecast: xr.Dataset, currents: xr.Dataset | None = None, ensemble: xr.Dataset | None = None, **options) -> xr.Dataset:
    """The planning field of ``auvplan prep`` (what field.nc holds).

    Parameters
    ----------
    forecast
        3-D temperature forecast ``(time, depth, lat, lon)`` in any of the layouts ``prep`` reads
        (CF or POM/CMEMS/HYCOM names, packed, 0–360, descending latitude, …), with at least 2 frames.
    currents
        Eastward and northward velocity (m s-1) on any regular grid covering the forecast's
        region and frames; None: the forecast's own velocities, if it has any.
    ensemble
        Prior members (a member dimension) on the forecast's grid, over the field's frames: adds
        the info reward's tables. Built in memory, so not with a dask-backed forecast or currents.
    **options
        Fields of :class:`~auvplan.steps.prep.PrepOptions`: ``frames`` (21), ``interval`` ("6h"),
        ``time_method`` ("linear" or "cubic"), ``land_value`` (−10.0, None for none), ``n_quantiles``,
        ``temp_range`` ((−5, 45) °C), ``info`` (a mapping of :class:`~auvplan.env.info.InfoSettings`).

    Returns
    -------
    xarray.Dataset
        The field: ``temp``, ``temp_rg``, ``dtemp`` (``gtime``), ``dtemp_rg``, ``mask``, ``u``, ``v``
        (with currents), the RankGauss tables and, with an ensemble, ``info_anomaly`` and
        ``info_gain``; float64 in memory, float32 when written (the encoding of field.nc). When the forecast or the currents are
        dask-backed, so is the field, in the forecast's spatial blocks (time whole): nothing is
        computed but reductions (the range check, the water mask, the RankGauss tables) until its
        values are asked for.
    """
    settings = from_dict(prep_step.PrepOptions, {k: _plain(v) for k, v in options.items()}, "prepare")
    forecast, forecast_source = _opened(forecast, "forecast")
    currents, currents_source = _opened(currents, "currents", optional=True)
    ensemble, ensemble_source = _opened(ensemble, "ensemble", optional=True)
    lazy = any(_is_dask(ds) for ds in (forecast, currents))
    if ensemble is not None and lazy:
        raise ConfigError("prepare: ensemble= builds its tables in memory: give it with an in-memory forecast and currents (.load() them)")
    members = None if ensemble is None else prep_step.ensemble_temperature(ensemble, ensemble_source)
    with ingest.read_errors(forecast_source if currents is None else f"{forecast_source} or {currents_source}"):
        field = prep_step.build(forecast, currents, members, settings, {} if lazy else None,
                                (forecast_source, currents_source if currents is not None else forecast_source, ensemble_source))
    field.attrs.update(files.provenance("prep", dataclasses.asdict(settings) | {"chunks": {} if lazy else None}, {}))
    return field


@_python_errors
def ensemble(forecast: xr.Dataset | Sequence[xr.Dataset], method: str = "perturb", series: xr.Dataset | None = None,
             **options) -> xr.Dataset:
    """The prior ensemble of ``auvplan ensemble`` (what ensemble.nc holds), for ``prepare(ensemble=)`` and ``assimilate``.

    Parameters
    ----------
    forecast
        The deterministic forecast (any layout ``prep`` reads); ``method="lagged"``: a sequence of forecast issues.
    method
        ``"series"`` (EnOI anomalies of ``series``), ``"lagged"`` or ``"perturb"`` (docs/ensemble.md).
    series
        ``method="series"``: a longer series of the same product on the forecast's grid.
    **options
        Fields of :class:`~auvplan.steps.ensemble.EnsembleOptions`: ``members``, ``seed``, ``frames``, ``interval``,
        ``time_method``, ``land_value``, ``temp_range``, ``length_km``, ``depth_m``, ``amplitude``, ``displacement_km``,
        ``running_days``, ``scale``.

    Returns
    -------
    xarray.Dataset
        ``temp(member, time, depth, lat, lon)`` °C (land NaN) at the window's frames, CF-1.8, with provenance.
    """
    settings = from_dict(ensemble_step.EnsembleOptions, {k: _plain(v) for k, v in (options | {"method": method}).items()}, "ensemble")
    issues = list(forecast) if isinstance(forecast, Sequence) else [forecast]
    opened = [_opened(ds, f"forecast[{i}]" if len(issues) > 1 else "forecast") for i, ds in enumerate(issues)]
    series_ds, series_source = _opened(series, "series", optional=True)
    made = ensemble_step.build([ds for ds, _ in opened], settings, series_ds, [source for _, source in opened], series_source)
    made.attrs.update(files.provenance("ensemble", dataclasses.asdict(settings), {}))
    return made


@_python_errors
def plan(
    field: xr.Dataset, scenario: Scenario | dict | str | os.PathLike, planner: str | None = None, checkpoint: str | os.PathLike | None = None,
    truth: xr.Dataset | None = None, seed: int = 0, sensor: dict | None = None, device: str = "cpu", planner_options: dict | None = None,
) -> xr.Dataset:
    """The AUV paths of ``auvplan plan`` (what paths.nc holds), with the path metrics in ``attrs["metrics_json"]``.

    Parameters
    ----------
    field
        A planning field (:func:`prepare`, or field.nc opened); read into memory.
    scenario
        A :class:`~auvplan.env.Scenario`, a mapping as in a scenario YAML, or the path of one.
    planner, checkpoint
        One: a baseline's name (random, lawnmower, greedy, info-greedy, info-rollout), or a learned
        policy (a run folder of ``auvplan train`` or a ``.pt`` file); both for ``planner="info-rollout"``,
        the rollout of the learned policy.
    truth
        Nature run to sample ``temp_obs`` from (it must cover the field's region and frames);
        None: the forecast field.
    seed
        Seed of the planner and of the sensor's errors.
    sensor
        Values replacing the scenario's ``sensor:`` (:class:`~auvplan.da.observe.Sensor`): ``noise`` (°C), ``bias`` (°C),
        ``position_error_m``, ``depth_error_m``; None: the scenario's.
    device
        Device of a learned planner: auto, cpu or cuda.
    planner_options
        Options of the baseline's constructor, e.g. ``{"horizon": 4, "candidates": 4}`` for info-rollout;
        one it does not take is a ConfigError.

    Returns
    -------
    xarray.Dataset
        CF trajectories (see :mod:`auvplan.steps.plan`) with the Table-5 metrics of PATHS.metrics.json as variables:
        ``metric_reward``, ``metric_travel_length_km``, … per AUV (``trajectory``) and ``fleet_reward``, … for the
        fleet; ``attrs["metrics_json"]`` is the same as JSON (provenance). paths.nc itself leaves them out, since
        ``computation_time_s`` differs from run to run.
    """
    _count("plan", "seed", seed, 0)
    _typed("plan", "checkpoint", checkpoint, str | os.PathLike | None, "a path")
    _typed("plan", "planner_options", planner_options, Mapping | None, "a mapping of option names to values")
    chosen = plan_step.with_sensor(_scenario(scenario), dict(sensor or {}))
    choice = choose(planner, checkpoint, **(planner_options or {}))
    field = field_from(*_opened(field, "field"))
    truth, truth_source = _opened(truth, "truth", optional=True)
    paths, metrics = plan_step.roll_out(field, chosen, choice, truth, seed, device, truth_source)
    options = {"planner": choice.name, "sensor": dataclasses.asdict(chosen.sensor), "seed": seed} | (planner_options or {})
    paths.attrs = files.provenance("plan", options, {}) | paths.attrs | {"metrics_json": files.strict_json(metrics, indent=None)}
    return paths.assign(_metric_variables(metrics))


def _metric_variables(metrics: dict[str, dict[str, float]]) -> dict:
    """The Table-5 metrics as variables: ``metric_<name>`` per AUV (``trajectory``) and ``fleet_<name>`` for the fleet."""
    from auvplan.planners.metrics import METRIC_UNITS

    auvs = [row for name, row in metrics.items() if name != "fleet"]
    per_auv = {f"metric_{key}": ("trajectory", np.array([row[key] for row in auvs], np.float64), {"units": units, "long_name": f"{key} of the AUV"})
               for key, units in METRIC_UNITS.items()}
    fleet = {f"fleet_{key}": ((), float(metrics["fleet"][key]), {"units": units, "long_name": f"{key} of the fleet"})
             for key, units in METRIC_UNITS.items()}
    return per_auv | fleet


@_python_errors
def assimilate(
    prior: xr.Dataset, paths: xr.Dataset, truth: xr.Dataset | None = None, method: str = "lpf", members: int | None = None, seed: int = 0,
    propagation: bool = True, compare: Sequence[xr.Dataset] = (), temp_range: tuple[float, float] = TEMP_RANGE, client=None,
    twins: int = 0, twin_truths: xr.Dataset | None = None, sensor: dict | None = None, **filter_options,
) -> xr.Dataset:
    """The analysis of ``auvplan assimilate`` (what analysis.nc holds), scored in its attributes.

    Parameters
    ----------
    prior
        Prior ensemble ``temp`` (and ``u``, ``v``) with a member dimension, or a single forecast
        (perturbed into ``members`` members, 32 by default). A dask-backed prior is read one time
        chunk at a time, as ``--chunks`` reads a file.
    paths
        The samples: a paths dataset (:func:`plan`, or paths.nc opened).
    truth
        Nature run on the prior's grid with every prior frame: samples without ``temp_obs`` are
        taken from it, and the analysis is scored.
    method
        Filter: ``lpf`` (localised particle filter), ``pf`` (bootstrap) or ``letkf``.
    members
        Members to use (default: all).
    seed
        Seed of resampling, jitter and observation noise.
    propagation
        Carry each frame's increment to the next with the tracer model.
    compare
        More path sets scored on the same prior and truth (``attrs["compare"]``).
    temp_range
        Plausible ``temp_obs``, °C; values outside are refused.
    client
        A ``dask.distributed`` client to run the local analyses and the propagation on.
    twins
        Also score every path set against this many twin truths (``--twins``: member j the truth, the other members
        its prior, the samples taken again from member j); each ``compare`` entry then has ``twin_scores``, °C.
        Refused beside a truth whose ``nature`` attribute is ``fraternal`` (its members are not that world's twins).
    twin_truths
        Members held out of the prior (twins.nc of ``synth --twins``): the twin truths are its first ``twins`` members and
        the whole prior their prior (``--twin-truths``).
    sensor
        The simulated sensor of samples taken from a truth or a twin (:class:`~auvplan.da.observe.Sensor`: ``noise``,
        ``bias``, ``position_error_m``, ``depth_error_m``; the rest its defaults).
    **filter_options
        Parameters of the filter (:data:`auvplan.da.methods.FILTERS`): ``obs_error`` (°C),
        ``localization_km``, ``localization_m``, ``jitter``, ``resampling``, ``inflation``, ``rtps``,
        ``adaptive_inflation``, as that filter has them; others are a ConfigError.

    Returns
    -------
    xarray.Dataset
        ``temp_mean``, ``temp_spread``, ``temp_prior_mean`` ``(time, depth, lat, lon)``, ``ess``, the
        observation diagnostics and, with a truth, ``rmse_prior``/``rmse_analysis`` ``(time, depth)``
        with the scores in ``attrs`` (``score_prior_degC``, ``score_analysis_degC``,
        ``improvement_percent``); every path set's scores as variables on a ``planner`` dimension (``score_prior``,
        ``score_analysis``, ``paths_file``, ``n_auv``, ``run_seed``, with twins ``twin_score (planner, twin)``), and
        in ``attrs["compare"]`` the JSON of every path set's record (:class:`~auvplan.contracts.ScoredPaths`;
        :func:`auvplan.contracts.scored_paths` reads it back).
    """
    for key, value in filter_options.items():
        if key != "resampling":
            _number("assimilate", key, value)
    settings = validated(Settings(make_filter(method, "assimilate", **filter_options), propagation, Sensor(**(sensor or {}))), "assimilate")
    _typed("assimilate", "temp_range", temp_range, tuple | list, "(lowest, highest) in °C")
    check_range_option(tuple(_number("assimilate", "temp_range", value) for value in temp_range), "temp_range")
    _count("assimilate", "seed", seed, 0)
    _count("assimilate", "twins", twins, 0)
    if client is not None and not callable(getattr(client, "submit", None)):
        raise ConfigError(f"assimilate: client must be a dask.distributed Client (or None), got {brief(client)}")
    if members is not None:
        _count("assimilate", "members", members)  # (its range is checked where the prior is read, as for --members)
    prior, prior_source = _opened(prior, "prior")
    prior = prior_from(prior, prior_source, members, np.random.default_rng(seed), temp_range=temp_range)
    held_out = None
    if twin_truths is not None:
        held_out = [truth_from(prior, member, "twin_truths", temp_range).compute()
                    for member in (twin_truths.isel(member=j, drop=True) for j in range(twins))]
    else:
        assimilate_step.check_twins(twins, prior.sizes["member"], "the prior")
    if truth is not None:
        nature_run, source = _opened(truth, "truth")
        if twins and nature_run.attrs.get("nature") == "fraternal":
            raise ConfigError("assimilate: twins: the truth is a fraternal nature run, not a member of the ensemble; score against truth alone")
        truth = truth_from(prior, nature_run, source, temp_range).compute()
    named = [("paths", paths), *((f"compare[{i}]", ds) for i, ds in enumerate(compare))]
    path_sets = [(source, ds) for ds, source in (_opened(ds, role) for role, ds in named)]
    options = assimilate_step.Options(settings, members, seed, twins, temp_range)
    with ingest.read_errors(prior_source):  # (a lazy prior is read as the filter reaches its frames)
        analysis, _ = assimilate_step.assimilated(prior, truth, path_sets, options, client=client, twin_truths=held_out)
    analysis.attrs.update(files.provenance("assimilate", options.provenance(prior.sizes["member"], {} if _is_dask(prior) else None), {}))
    return analysis


@_python_errors
def save(ds: xr.Dataset, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write a dataset (a result of :func:`synth`, :func:`prepare`, :func:`plan` or :func:`assimilate`) to ``path`` as
    the command line writes its file.

    The results already carry the command's encoding on their variables (CF-1.8 types: float64 times,
    int32, no ``_FillValue`` on coordinates; float32 where the command stores float32; its chunks,
    compression and time units), so a plain ``ds.to_netcdf(path)`` stores the same values in the same
    types. ``save`` adds what the command line does around the write: an existing ``path`` is refused
    without ``overwrite``, so is one another auvplan run is writing, and the file is written to a
    temporary name beside ``path`` and renamed onto it, so a failed write leaves nothing behind.

    Parameters
    ----------
    ds
        The dataset; any other dataset is written in CF-1.8's types too (:func:`auvplan.files.cf_encoding`).
    path
        The NetCDF-4 file to write.
    overwrite
        Replace ``path`` if it exists.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    if not isinstance(ds, xr.Dataset):
        raise InputError(f"save: expected an xarray.Dataset, got {type(ds).__name__}")
    _typed("save", "path", path, str | os.PathLike, "a path")
    path = Path(path)
    with files.claim([path], overwrite=overwrite):
        return files.write_netcdf(ds, path)


def _opened(ds: xr.Dataset | None, role: str, optional: bool = False) -> tuple[xr.Dataset | None, str]:
    """``ds`` with its CF times decoded, as the steps read a file (``ds`` itself is left as it is), and its name in messages."""
    if ds is None and optional:
        return None, role
    if not isinstance(ds, xr.Dataset):
        raise InputError(f"{role}: expected an xarray.Dataset, got {type(ds).__name__}")
    source = str(ds.encoding.get("source", role))
    return ingest.decode_time(ds.copy(), source), source


def _is_dask(ds: xr.Dataset | None) -> bool:
    return ds is not None and any(var.chunks is not None for var in ds.data_vars.values())


def _scenario(scenario: Scenario | dict | str | os.PathLike) -> Scenario:
    if isinstance(scenario, Scenario):
        return validated(scenario, "scenario")
    if isinstance(scenario, dict):
        return Scenario.from_mapping(scenario, "scenario")
    if isinstance(scenario, str | os.PathLike):
        return Scenario.from_yaml(scenario)
    raise ConfigError(f"scenario: expected a Scenario, a mapping or a YAML path, got {type(scenario).__name__}")


def _count(function: str, name: str, value, minimum: int | None = None) -> int:
    """``value`` if it is an integer (a Python or numpy one, not a bool) of at least ``minimum``, else a :class:`ConfigError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or (minimum is not None and value < minimum):
        least = "" if minimum is None else f" of at least {minimum}"
        raise ConfigError(f"{function}: {name} must be an integer{least}, got {brief(value)}")
    return check_number(int(value), f"{function}: {name}")


def _typed(function: str, name: str, value, kind, what: str) -> None:
    """A :class:`ConfigError` unless ``value`` is an instance of ``kind``; ``what`` says what it should be."""
    if not isinstance(value, kind):
        raise ConfigError(f"{function}: {name} must be {what}, got {brief(value)}")


def _number(function: str, name: str, value) -> float:
    """``value`` if it is a real number (not a bool or text), else a :class:`ConfigError`."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{function}: {name} must be a number, got {brief(value)}")
    return check_number(float(value), f"{function}: {name}")


def _plain(value):
    """A dataclass (e.g. an InfoSettings given as ``info=``) as the mapping a config file would hold."""
    return dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
