"""Open and check the files passed between steps: field.nc, prior ensembles, truths and paths files.

Every step that reads one of them goes through this module, so a file is checked the same way
wherever it is read. It sits between the steps and the library (it uses the ocean decoders, the
contracts and the filters' observation type) and never writes anything. Each ``load_*`` (a path)
opens the file and hands it to its ``*_from`` twin (an opened dataset, as the Python API gets it,
and the ``path`` its messages name: a file name, or a role such as ``"prior"``), which does every check.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan.contracts import FORECAST_SOURCE, TEMP_RANGE, check_temperature_range, paths_upgraded, validate_field, validate_paths
from auvplan.da.observe import Sensor
from auvplan.da.perturb import perturbed_members
from auvplan.da.window import Observations
from auvplan.errors import ConfigError, InputError
from auvplan.ocean import ingest
from auvplan.ocean.parallel_read import read_members

MEMBER_DIMS = ("member", "ensemble", "realization", "number", "ens")
CHUNK_DIMS = ("member", "depth", "lat", "lon")  # of a prior; time: the file's chunks, read in order by the filter
log = logging.getLogger(__name__)


def load_field(path: str | Path) -> xr.Dataset:
    """Open and validate a field.nc (its layout, then the values of its water cells), loaded into memory."""
    return field_from(ingest.open_dataset(path), path)


@ingest.reads
def field_from(ds: xr.Dataset, path: str | Path) -> xr.Dataset:
    """A validated field (its layout, then the values of its water cells) in memory; ``ds`` itself is not loaded."""
    loaded = validate_field(ds, path).compute()
    return validate_field(loaded, path, values=True)


def load_prior(path: Path, members: int | None, rng: np.random.Generator, chunks: dict | None = None,
               temp_range: tuple[float, float] = TEMP_RANGE) -> xr.Dataset:
    """``temp`` (and ``u``, ``v`` if present) as ``(member, time, depth, lat, lon)``; a file without a
    member dimension is one forecast, perturbed into ``members`` (default 32) members.

    With ``chunks`` (dims of :data:`CHUNK_DIMS`) the variables are dask arrays of those blocks and
    of the file's own time chunks, read when the filter reaches them (a file stored in time
    chunks of one frame streams frame by frame).
    """
    prior = prior_from(ingest.open_dataset(path, None if chunks is None else {}), path, members, rng, file=Path(path), temp_range=temp_range)
    return prior if chunks is None else prior.chunk({d: chunks.get(d, -1) for d in CHUNK_DIMS})


@ingest.reads
def prior_from(ds: xr.Dataset, path: str | Path, members: int | None, rng: np.random.Generator, file: Path | None = None,
               temp_range: tuple[float, float] = TEMP_RANGE) -> xr.Dataset:
    """:func:`load_prior` of an opened dataset: dask-backed (in its own blocks) when its temperature is, else in memory.

    ``file``: the file ``ds`` was just opened from, whose members are then read in parallel processes
    (:func:`~auvplan.ocean.parallel_read.read_members`); None: ``ds`` is read as it is (it may hold values no file has).
    Temperatures outside ``temp_range`` (°C) are refused (:func:`~auvplan.ocean.ingest.check_plausible`).
    """
    prior = _prior(ds, path, members, rng, file, temp_range)
    name = ingest.find_variable(ds, "temp", path)
    if any(d in ds.dims for d in MEMBER_DIMS):  # (a single forecast was checked as it was decoded)
        ingest.check_plausible(prior["temp"].data, path, name, temp_range)
        check_same_water(prior["temp"].data, path, name)
    prior["temp"].attrs.update(units="degC", standard_name=ingest.temperature_standard_name(ds[name].attrs, name))
    return prior


def check_same_water(temp, path: str | Path, name: str) -> None:
    """Refuse members ``(member, time, depth, lat, lon)`` (numpy or dask) whose NaN cells differ: a cell is land when
    it is NaN in every member and frame, and a NaN in some of them only (a failed member run) would silently make it
    land for the whole window, or give NaN gains and analyses."""
    missing = ~np.isfinite(temp)
    per_cell = np.asarray(missing.sum(axis=(0, 1)))
    total = temp.shape[0] * temp.shape[1]
    mixed = int(((per_cell > 0) & (per_cell < total)).sum())
    if mixed:
        per_member = np.asarray(missing.sum(axis=(1, 2, 3, 4)))
        worst = np.flatnonzero(per_member > per_member.min())[:5].tolist()
        where = f" (most in member{'s' if len(worst) > 1 else ''} {', '.join(map(str, worst))}: a failed member run?)" if worst else ""
        raise InputError(f"{path}: '{name}' is NaN in some members or frames but not in others at {mixed:,} water cells{where}; "
                         "remove or fill those members")


def _prior(ds: xr.Dataset, path: str | Path, members: int | None, rng: np.random.Generator, file: Path | None,
           temp_range: tuple[float, float]) -> xr.Dataset:
    member_dim = next((d for d in MEMBER_DIMS if d in ds.dims), None)
    names = {"temp": ingest.find_variable(ds, "temp", path)}
    for kind in ("u", "v"):
        name = ingest.find_variable(ds, kind, path, required=False)
        if name is not None:
            names[kind] = name
    if members is not None and members < 2:
        raise ConfigError(f"--members must be at least 2, got {members}")
    if member_dim is None:
        temp = ingest.decode_temperature(ingest.canonical(ds, names["temp"], path, min_frames=1), -10.0, path, temp_range, names["temp"])
        out = {"temp": perturbed_members(temp, members or 32, rng)}
        for kind in ("u", "v"):  # one forecast's currents drive every member
            if kind in names:
                out[kind] = ingest.canonical(ds, names[kind], path, min_frames=1).expand_dims(member=out["temp"].sizes["member"])
        return xr.Dataset(out)
    available = ds.sizes[member_dim]
    if available < 2:
        raise InputError(f"{path}: has {available} member; an ensemble needs at least 2")
    if members is not None and members > available:
        raise InputError(f"{path}: has {available} members, --members asks for {members}")
    chosen = range(members or available)
    if ds[names["temp"]].chunks is None:  # read each stored chunk once, then lay every member out as member 0 is
        ds = ds[list(names.values())].isel({member_dim: slice(0, len(chosen))})
        if file is None:
            ds = ds.compute()
        else:  # blocks of members in parallel
            ds = xr.Dataset(read_members(file, ds, list(names.values()), member_dim))
        return xr.Dataset({kind: _members_in_memory(ds, member_dim, name, path) for kind, name in names.items()})
    out = {}
    for kind, name in names.items():
        stack = [ingest.canonical(ds.isel({member_dim: j}), name, path, min_frames=1) for j in chosen]
        out[kind] = xr.concat(stack, dim="member").assign_coords(member=np.arange(len(stack)))
    return xr.Dataset(out)


def _members_in_memory(ds: xr.Dataset, member_dim: str, name: str, path: Path) -> xr.DataArray:
    """Variable ``name`` of every member of the loaded ``ds`` as ``(member, time, depth, lat, lon)``, in the file's
    float type: :func:`ingest.canonical` (checks, ascending axes) lays out member 0's cell numbers, and one gather
    applies that layout to all members — no float64 copy per member."""
    raw = ds[name].transpose(member_dim, ...)
    first = raw.isel({member_dim: 0}, drop=True)
    numbered = ds.drop_vars(member_dim, errors="ignore").assign({name: first.copy(data=np.arange(first.size, dtype=np.float64).reshape(first.shape))})
    layout = ingest.canonical(numbered, name, path, min_frames=1)
    index, values = layout.values.astype(np.intp).ravel(), raw.values.reshape(raw.shape[0], -1)
    if not np.array_equal(index, np.arange(index.size)):  # (a file already in the canonical layout needs no copy)
        values = np.take(values, index, axis=1)
    return xr.DataArray(values.reshape(raw.shape[:1] + layout.shape), dims=("member", *layout.dims),
                        coords={"member": np.arange(raw.shape[0]), **layout.coords})


def open_paths(path: str | Path) -> xr.Dataset:
    """Open and validate a paths file (lazily); one of paths/1 (dims ``auv``, ``step``) is read in the
    paths/2 layout (``trajectory``, ``obs``: :func:`auvplan.contracts.paths_upgraded`)."""
    return validate_paths(paths_upgraded(ingest.open_dataset(path)), path)


def paths_meta(paths: xr.Dataset, path: str | Path = "paths") -> dict:
    """Planner, scenario, fleet size, seed, currents and obstacles of a paths file (what reports group by);
    a ``scenario_json`` or ``run_seed`` attribute that does not say what it should is an :class:`InputError`."""
    try:
        scenario = json.loads(str(paths.attrs.get("scenario_json", "{}")))
        obstacles = scenario.get("obstacles", {})
        int(paths.attrs.get("run_seed", 0))
        sum(len(v) for v in obstacles.values())
    except (ValueError, TypeError, AttributeError, RecursionError):
        raise InputError(f"{path}: its scenario_json or run_seed attribute is damaged (not the JSON of a scenario, or not an integer)") from None
    return {
        "planner": paths.attrs.get("planner", "unknown"), "scenario": paths.attrs.get("scenario", "unknown"),
        "n_auv": int(paths.sizes["trajectory"]), "seed": int(paths.attrs.get("run_seed", 0)), "currents": bool(scenario.get("currents", False)),
        "obstacles": sum(len(v) for v in obstacles.values()), "reward": paths.attrs.get("reward", "gradient"),
        "obs_source": str(paths.attrs.get("obs_source", "truth")),
    }


def load_observations(path: Path, truth: xr.DataArray | None, sensor: Sensor, rng: np.random.Generator,
                      temp_range: tuple[float, float] = TEMP_RANGE) -> tuple[Observations, dict]:
    """The valid samples of a paths file (values: its ``temp_obs``, else the truth measured by ``sensor``) and its meta.

    A valid sample without a finite position is refused (comparisons with NaN are false, so it
    would pass every domain check), as is a ``temp_obs`` outside ``temp_range`` (°C). A NaN
    ``temp_obs`` is a sample that was not taken and is skipped.
    """
    return observations_from(ingest.open_dataset(path), path, truth, sensor, rng, temp_range)


@ingest.reads
def observations_from(paths, path: str | Path, truth: xr.DataArray | None, sensor: Sensor, rng: np.random.Generator,
                      temp_range: tuple[float, float] = TEMP_RANGE, prior: xr.Dataset | None = None) -> tuple[Observations, dict]:
    """:func:`load_observations` of an opened paths dataset (``path``: its source, named in messages); one of
    paths/1 is read in the paths/2 layout (:func:`auvplan.contracts.paths_upgraded`). Observations from the sea (a glider,
    Argo or CSV file, :mod:`auvplan.obs_readers`) are the samples usable in the ``prior``'s window, region and water."""
    from auvplan import obs_readers

    if isinstance(paths, obs_readers.Samples) or obs_readers.kind_of(paths) is not None:
        samples = paths if isinstance(paths, obs_readers.Samples) else obs_readers.read_netcdf(paths, path)
        if prior is None:
            raise InputError(f"{path}: observations from the sea need the prior's grid to be placed on")
        return obs_readers.sea_observations(path, samples, prior, temp_range), obs_readers.meta(samples)
    paths = validate_paths(paths_upgraded(paths), path)
    valid = paths["valid"].values.astype(bool) if "valid" in paths else np.ones(paths.lon.shape, bool)
    if not valid.any():
        raise InputError(f"{path}: no valid sample to assimilate ({paths.sizes['trajectory']} trajectories, {int(valid.size)} samples, "
                         "none with valid = 1)")
    coords = {name: paths[name].values[valid] for name in ("time", "depth", "lat", "lon")}
    unplaced = ~np.isfinite(coords["depth"]) | ~np.isfinite(coords["lat"]) | ~np.isfinite(coords["lon"]) | np.isnat(coords["time"])
    if unplaced.any():
        raise InputError(f"{path}: {int(unplaced.sum())} valid samples have no finite position (NaN lon, lat, depth or time); "
                         "set their 'valid' to 0 or remove them")
    if "temp_obs" in paths:
        value = paths["temp_obs"].values[valid]
        check_temperature_range(value, temp_range, f"{path}: temp_obs", "--temp-range")
        if truth is not None and paths.attrs.get("obs_source") == FORECAST_SOURCE:
            log.warning("%s: its temp_obs sampled the forecast field (planned without --truth), so the score against the truth "
                        "measures the forecast's values, not observations of the truth; plan with --truth", path)
    elif truth is not None:
        value = sensor.measure(truth, coords["time"], coords["depth"], coords["lat"], coords["lon"], rng)
    else:
        raise InputError(f"{path}: has no temp_obs; give --truth to sample the observations from")
    keep = np.isfinite(value)
    if not keep.any():
        raise InputError(f"{path}: no valid sample to assimilate")
    return Observations(**{k: v[keep] for k, v in coords.items()}, value=value[keep]), paths_meta(paths, path)


def truth_on(prior: xr.Dataset, path: Path, temp_range: tuple[float, float] = TEMP_RANGE) -> xr.DataArray:
    """The truth's temperature at the prior's frames; its grid must be the prior's (an OSSE's truth
    and ensemble share a grid, and scoring across grids would mix interpolation error into the RMSE)."""
    return truth_from(prior, ingest.open_dataset(path), path, temp_range)


@ingest.reads
def truth_from(prior: xr.Dataset, ds: xr.Dataset, path: str | Path, temp_range: tuple[float, float] = TEMP_RANGE) -> xr.DataArray:
    """:func:`truth_on` of an opened truth dataset (``path``: its source, named in messages; plausible within ``temp_range``)."""
    truth = ingest.align_longitudes(ingest.load_temperature(ds, path, land_value=None, temp_range=temp_range), prior.lon.values)
    for d in ("depth", "lat", "lon"):
        if truth[d].size != prior[d].size or not np.allclose(truth[d].values, prior[d].values):
            raise InputError(f"{path}: the truth's {d} grid ({truth[d].size} values) differs from the prior's ({prior[d].size}); "
                             "regrid one onto the other first")
    missing = np.setdiff1d(prior.time.values, truth.time.values)
    if missing.size:
        raise InputError(f"{path}: the truth has no frame at {missing.size} of the prior's times (first: {missing[0]})")
    return truth.sel(time=prior.time.values)
