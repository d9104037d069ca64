"""``auvplan plan``: a planner rolled out on field + scenario → paths.nc (CF trajectories),
PATHS.metrics.json and, on request, waypoint CSV or GeoJSON.

paths.nc follows CF Discrete Sampling Geometries (``featureType = "trajectory"``, the
multidimensional array representation): dims ``trajectory`` (one per AUV) and ``obs`` (the 21
samples; obs 0 is the start), the AUV numbers ``trajectory`` (``cf_role = "trajectory_id"``)
and names ``auv`` (``auv_0`` …), ``time``, ``lon``, ``lat``, ``depth`` (positive down) coordinates per sample. ``temp_obs`` is
what the AUV measured: the truth (or, without one, the forecast field) where the AUV really was
(its recorded position off by the sensor's position error) at the sample's time, plus the
sensor's bias and noise (:class:`~auvplan.da.observe.Sensor`: the scenario's ``sensor:``, or
the command line's). ``heading`` is the mathematical angle of the
environment (counter-clockwise from east), ``bearing`` the same direction as a compass bearing
(clockwise from north, CF ``platform_orientation``: the way the AUV points, which currents make
differ from its course over ground).
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from auvplan import files
from auvplan.choices import PATH_FORMATS
from auvplan.contracts import CF_COORDINATES, CONVENTIONS, FORECAST_SOURCE, PATHS_DIMS, PATHS_FORMAT, validate_paths
from auvplan.da.observe import Sensor
from auvplan.env import FleetEnv, Scenario, rewards
from auvplan.errors import ConfigError, InputError
from auvplan.loaders import load_field
from auvplan.ocean.ingest import align_longitudes, load_temperature, open_dataset, read_errors
from auvplan.planners import Choice, Rollout, choose, rollout
from auvplan.planners.metrics import path_metrics
from auvplan.schema import plain, validated

log = logging.getLogger(__name__)


@dataclass
class PlanResult:
    """What a plan call wrote and measured."""

    paths: xr.Dataset
    metrics: dict[str, dict[str, float]]
    written: list[Path]


def run(
    field_path: Path, scenario_path: Path, output: Path, *, checkpoint: Path | None = None, planner: str | None = None,
    truth: Path | None = None, sensor: dict | None = None, seed: int = 0, formats: tuple[str, ...] = ("nc",),
    overwrite: bool = False, device: str = "cpu", planner_options: dict | None = None,
    on_progress: Callable[[int, int, str], None] | None = None,
) -> PlanResult:
    """Plan, sample and write; everything is checked before anything is written, and no output may be an input.

    ``sensor``: values that replace the scenario's ``sensor:`` (:class:`~auvplan.da.observe.Sensor`'s fields); ``on_progress(done,
    total, what)``: as in :func:`auvplan.planners.rollout`."""
    output = Path(output)
    if output.suffix != ".nc":
        raise ConfigError(f"{output}: the paths file must end in .nc (waypoint files are written beside it)")
    targets = _targets(output, formats)
    inputs = {"field": Path(field_path), "scenario": Path(scenario_path), "checkpoint": checkpoint, "truth": truth}
    planner_options = planner_options or {}
    with files.claim(targets, inputs, overwrite):
        scenario = with_sensor(Scenario.from_yaml(scenario_path), sensor or {})
        choice = choose(planner, checkpoint, **planner_options)
        field = load_field(field_path)
        truth_ds = open_dataset(truth) if truth is not None else None
        paths, metrics = roll_out(field, scenario, choice, truth_ds, seed, device, str(truth), on_progress)
        hashed = {"field": Path(field_path), "scenario": Path(scenario_path)} | ({"checkpoint": choice.checkpoint} if checkpoint else {}) | (
            {"truth": Path(truth)} if truth else {})
        options = {"planner": choice.name, "sensor": asdict(scenario.sensor), "seed": seed, "formats": list(formats)} | planner_options
        paths.attrs = files.provenance("plan", options, hashed) | paths.attrs
        validate_paths(paths, output)
        return PlanResult(paths, metrics, _write(paths, metrics, targets))


def with_sensor(scenario: Scenario, given: dict) -> Scenario:
    """``scenario`` with the sensor values ``given`` (:class:`Sensor` field → value; None: the scenario's), checked."""
    sensor = replace(scenario.sensor, **{key: value for key, value in given.items() if value is not None})
    return replace(scenario, sensor=validated(sensor, f"{scenario.source}: sensor", prefix="sensor."))


def roll_out(field: xr.Dataset, scenario: Scenario, choice: Choice, truth: xr.Dataset | None, seed: int,
             device: str = "cpu", truth_source: str = "truth", on_progress: Callable[[int, int, str], None] | None = None,
             ) -> tuple[xr.Dataset, dict[str, dict[str, float]]]:
    """The paths of a chosen planner on a loaded, validated field (the work of :func:`run`, without files).

    Returns the paths dataset (without provenance) and the Table-5 metrics; ``truth`` (an opened
    dataset, or None for the forecast field) gives ``temp_obs``, as the scenario's sensor measures it; ``on_progress`` as in
    :func:`auvplan.planners.rollout`.
    """
    env = FleetEnv(field, scenario, n_envs=1, seed=seed)
    with read_errors(truth_source) if truth is not None else contextlib.nullcontext():  # (the truth is read lazily, as it is sampled)
        truth_temp = _truth_covering(field, truth, truth_source) if truth is not None else None
        result = rollout(env, choice.build(env, seed, device), on_progress)
        log.info("%s: %d AUVs × %d steps on %s, %.2f s of planning", choice.label, env.n_auv, env.steps, scenario.name, result.compute_seconds)
        paths = paths_dataset(result, env, field, truth_temp if truth_temp is not None else field.temp, scenario.sensor,
                              np.random.default_rng(seed + 1))
    paths.attrs.update(
        planner=choice.label, scenario=scenario.name, obs_source=FORECAST_SOURCE if truth is None else "truth",
        scenario_json=json.dumps(plain(asdict(scenario))), run_seed=seed if choice.run_seed is None else choice.run_seed,
        reward=choice.sampling_of(scenario),
    )
    return paths, path_metrics(result, env.dt_h)


def _truth_covering(field: xr.Dataset, truth: xr.Dataset, path: str) -> xr.DataArray:
    """The truth's temperature; it must cover the field's region and window (samples are never extrapolated)."""
    truth = align_longitudes(load_temperature(truth, path, land_value=None), field.lon.values)
    for d in ("lon", "lat"):
        half = 0.5 * float(np.diff(truth[d].values).mean()) if truth[d].size > 1 else 0.0
        if truth[d].values[0] - half > field[d].values[0] or truth[d].values[-1] + half < field[d].values[-1]:
            raise InputError(f"{path}: the truth's {d} {truth[d].values[0]:.3f}..{truth[d].values[-1]:.3f} does not cover the field's "
                             f"{field[d].values[0]:.3f}..{field[d].values[-1]:.3f}")
    if truth.time.values[0] > field.time.values[0] or truth.time.values[-1] < field.time.values[-1]:
        raise InputError(f"{path}: the truth ({truth.time.values[0]} … {truth.time.values[-1]}) does not cover the field's frames "
                         f"({field.time.values[0]} … {field.time.values[-1]})")
    return truth


def _targets(output: Path, formats: tuple[str, ...]) -> list[Path]:
    unknown = sorted(set(formats) - set(PATH_FORMATS))
    if unknown:
        raise ConfigError(f"--format must be among {', '.join(PATH_FORMATS)}, got '{unknown[0]}'")
    extra = [output.with_suffix(f".{fmt}") for fmt in formats if fmt != "nc"]
    return [output, output.with_suffix(".metrics.json"), *extra]


def paths_dataset(
    result: Rollout, env: FleetEnv, field: xr.Dataset, measured: xr.DataArray, sensor: Sensor, rng: np.random.Generator
) -> xr.Dataset:
    """The CF trajectory dataset of a rollout (see the module docstring)."""
    track = result.track
    n_auv, n_step = track["lon"].shape
    times = np.broadcast_to(field.time.values[result.frames][None], (n_auv, n_step))
    temp_obs = sensor.measure(measured, times, track["depth"], track["lat"], track["lon"], rng)
    dims = PATHS_DIMS
    moved = np.arange(n_step) > 0
    data = {
        "layer": (dims, track["layer"], {"long_name": "layer (1-based, fractional)", "units": "1"}),
        "valid": (dims, np.ones((n_auv, n_step), np.int8), _flag("sample is valid", "no_sample sample")),
        "temp_obs": (
            dims,
            temp_obs,
            {
                "units": "degC",
                "standard_name": str(measured.attrs.get("standard_name", "sea_water_temperature")),  # the kind sampled from
                "long_name": "sampled temperature",
                **sensor.attrs(),
                **_assumed_error(field),
                "coordinates": "time lat lon depth",
            },
        ),
        "heading": (dims, track["heading"], {"units": "degree", "long_name": "heading, counter-clockwise from east"}),
        "bearing": (dims, compass_bearing(track["heading"]), {"units": "degree", "standard_name": "platform_orientation",
                                                               "long_name": "heading as a compass bearing, clockwise from north"}),
        "action": (dims, track["action"].astype(np.int16), {"long_name": "action index (pitch_index * 9 + yaw_index); -1 before the first move"}),
        "reward": (dims, track["reward"], {"units": "1", "long_name": "reward of the move ending at this sample (Eq. 9)"}),
        "distance_km": (dims, np.where(moved, track["distance_km"], np.nan), {"units": "km", "long_name": "ground covered by the move ending here"}),
        "ground_speed_kmh": (dims, np.where(moved, track["ground_speed_kmh"], np.nan),
                             {"units": "km h-1", "long_name": "speed over ground of the move ending here"}),
        "collided": (dims, track["collided"].astype(np.int8), _flag("move blocked by land, seabed or an obstacle", "moved blocked")),
        "out_of_range": (dims, track["out_of_range"].astype(np.int8), _flag("move would have left the region", "moved blocked")),
    }
    for part, term in rewards.TERMS.items():  # the terms of Eq. 9 (auvplan/env/rewards.py, docs/environment.md)
        data[part] = (dims, np.where(moved, track[part], np.nan), {"units": "1", "long_name": f"{term.description}, of the move ending here"})
    coords = {"trajectory": (dims[:1], np.arange(n_auv, dtype=np.int32), {"cf_role": "trajectory_id", "long_name": "AUV number"}),
              "auv": (dims[:1], np.array([f"auv_{i}" for i in range(n_auv)], dtype=object), {"standard_name": "platform_name", "long_name": "AUV"})}
    coords |= {name: (dims, values, CF_COORDINATES[name] | extra) for name, values, extra in (
        ("time", times, {"long_name": "sample time"}), ("lon", track["lon"], {}), ("lat", track["lat"], {}), ("depth", track["depth"], {}))}
    attrs = {"featureType": "trajectory", "Conventions": CONVENTIONS, "title": "AUV sampling paths (auvplan plan)", "auvplan_format": PATHS_FORMAT,
             "step_hours": env.dt_h}
    return files.with_encoding(xr.Dataset(data, coords=coords, attrs=attrs), {"time": {"units": "hours since 2000-01-01 00:00:00"}})


def _assumed_error(field: xr.Dataset) -> dict[str, float]:
    """The observation error the field's information tables assumed (what info planners valued a sample by), if any."""
    return {"assumed_obs_error_degC": float(field["info_gain"].attrs["obs_error"])} if "info_gain" in field else {}


def _flag(long_name: str, meanings: str) -> dict:
    """CF attributes of an int8 0/1 flag."""
    return {"long_name": long_name, "flag_values": np.array([0, 1], np.int8), "flag_meanings": meanings}


def compass_bearing(heading_deg: np.ndarray) -> np.ndarray:
    """Degrees clockwise from north in [0, 360) of a heading in degrees counter-clockwise from east (the environment's angle)."""
    return np.mod(90.0 - np.asarray(heading_deg, dtype=float), 360.0)


def _write(paths: xr.Dataset, metrics: dict, targets: list[Path]) -> list[Path]:
    nc, metrics_path, *extra = targets
    with files.transaction():  # paths.nc, its metrics and waypoints: all replaced together, or none
        files.write_netcdf(paths, nc)  # (in the encoding paths_dataset gave it)
        files.write_json(metrics_path, {"planner": paths.attrs["planner"], "metrics": metrics})  # NaN (no move) → null
        for path in extra:
            files.write_text(path, waypoints_csv(paths) if path.suffix == ".csv" else json.dumps(waypoints_geojson(paths), indent=1))
    return targets


def waypoints_csv(paths: xr.Dataset) -> str:
    """One row per sample: auv, step (the obs index), ISO time, lon, lat, depth_m, layer, temp_obs."""
    frame = pd.DataFrame({
        "auv": np.repeat(paths.auv.values, paths.sizes["obs"]),
        "step": np.tile(np.arange(paths.sizes["obs"]), paths.sizes["trajectory"]),
        "time": pd.to_datetime(paths.time.values.ravel()).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "lon": paths.lon.values.ravel().round(5), "lat": paths.lat.values.ravel().round(5),
        "depth_m": paths.depth.values.ravel().round(2), "layer": paths.layer.values.ravel().round(3),
        "temp_obs": paths.temp_obs.values.ravel().round(4),
    })
    return frame.to_csv(index=False)


def waypoints_geojson(paths: xr.Dataset) -> dict:
    """A FeatureCollection with one 3-D LineString per AUV (elevation = −depth, m)."""
    features = []
    for i, name in enumerate(paths.auv.values):
        coordinates = np.stack([paths.lon.values[i], paths.lat.values[i], -paths.depth.values[i]], axis=-1).round(5).tolist()
        times = pd.to_datetime(paths.time.values[i]).strftime("%Y-%m-%dT%H:%M:%SZ").tolist()
        features.append({"type": "Feature", "geometry": {"type": "LineString", "coordinates": coordinates},
                         "properties": {"auv": str(name), "times": times, "planner": paths.attrs["planner"]}})
    return {"type": "FeatureCollection", "features": features}
