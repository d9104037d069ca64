"""``auvplan cycle``: the paper's Figure 1 loop, K windows of plan → observe → assimilate → re-forecast.

::

    window 0 (frames 0–20)    window 1 (frames 20–40)   …      each window: 120 h, 21 frames
    forecast ─► plan ─► sample truth ─► assimilate ─► analysis at frame 20
                                                        │ carried into window 1 (tracer model)
                                 forecast of window 1 ◄─┘ ─► plan ─► …

The forecast of a window is the prior ensemble (from ``synth --hours``) with the previous
analysis' correction carried through it by the tracer model; its mean and the members' mean
currents make the field the planner plans on. The AUVs go on from where they stopped. The same
loop runs with random paths, and the ensemble with no observations is the third reference.
"""

from __future__ import annotations

import csv
import io as text_io
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import xarray as xr

from auvplan import files
from auvplan.choices import PLAN_ON  # the ensemble a window's information tables come from
from auvplan.da.observe import Sensor
from auvplan.da.window import Observations, Settings, no_observations, run_window, score
from auvplan.env import FleetEnv, Scenario
from auvplan.env.info import InfoSettings, info_variables
from auvplan.env.observation import GLOBAL_CHANNELS
from auvplan.errors import ConfigError, InputError, OutputError
from auvplan.loaders import load_prior, truth_on
from auvplan.ocean.field import build_field
from auvplan.planners import Choice, choose, rollout
from auvplan.plot.figures import cycle_rmse
from auvplan.schema import check_number, validated
from auvplan.stats import cycle_summary

FRAMES = 21
MAX_TRAIN_MINUTES = 1440.0  # fine-tuning per window: a day at most (inf or 1e308 would never end)


@dataclass
class CycleRow:
    """One window of one strategy: RMSE against the truth and ensemble spread (°C) before and after its samples."""

    cycle: int
    strategy: str
    rmse_forecast: float
    rmse_analysis: float
    spread_forecast: float = float("nan")
    spread_analysis: float = float("nan")
    seed: int | None = None  # None: the ensemble without observations (no seed involved)


OUTPUTS = ("cycles.csv", "cycles_summary.csv", "cycles.png")


def run(ocean_dir: Path, scenario_path: Path, out_dir: Path, *, cycles: int, planners: Sequence[str] = (), checkpoints: Sequence[Path] = (),
        settings: Settings | None = None, members: int | None = None, seeds: Sequence[int] = (0,), overwrite: bool = False,
        on_loop=None, plan_on: str = "forecast", chunks: dict | None = None, client=None, train_minutes: float | None = None,
        threads: int | None = None) -> list[CycleRow]:
    """Run the loop for each planner (baselines by name, learned policies by checkpoint) and for random paths, once per
    seed, on the same truth; write cycles.csv (a row per window, strategy and seed), cycles_summary.csv (mean and 95 %
    CI over the seeds, and the paired gain over random paths) and cycles.png.

    Every input is checked before the output folder is made, so a refused run leaves nothing. ``on_loop(label)``
    is called as each strategy's loop for a seed starts. ``plan_on``: the ensemble the information tables come from,
    ``forecast`` (the window's forecast, carrying what earlier windows observed) or ``free`` (the free members, as if
    nothing had been observed: the ablation that measures the loop's own value). ``chunks`` reads the ensemble in dask
    blocks (:func:`~auvplan.loaders.load_prior`) and a ``distributed`` ``client`` runs each window's analyses and
    propagation on its workers (:func:`~auvplan.da.window.run_window`); neither changes the result. With
    ``train_minutes`` each learned policy is fine-tuned for that long on every window's field before it plans
    (:func:`auvplan.agents.finetune.fine_tune`, on the reward it was trained on, with ``threads`` torch threads: default
    chosen from the free cores), carrying its weights to the next window.
    """
    settings = settings or Settings()
    validated(settings, "cycle options")
    strategies = strategies_of(planners, checkpoints)  # a missing or damaged checkpoint is refused now, not after the folder is made
    if plan_on not in PLAN_ON:
        raise ConfigError(f"--plan-on must be one of {', '.join(PLAN_ON)}, got '{plan_on}'")
    if cycles < 1:
        raise ConfigError(f"--cycles must be at least 1, got {cycles}")
    if threads is not None and threads < 1:
        raise ConfigError(f"--threads must be at least 1, got {threads}")
    if train_minutes is not None and not (train_minutes > 0 and checkpoints):
        raise ConfigError(f"--train-minutes fine-tunes a --checkpoint's policy and must be positive, got {train_minutes}"
                          + ("" if checkpoints else " without a --checkpoint"))
    if train_minutes is not None:
        check_number(train_minutes, "--train-minutes", 0.0, MAX_TRAIN_MINUTES)
    seeds = [int(seed) for seed in seeds]
    if not seeds or min(seeds) < 0 or len(set(seeds)) < len(seeds):
        raise ConfigError(f"--seeds must be distinct non-negative integers, got {seeds}")
    out_dir, ocean_dir = Path(out_dir), Path(ocean_dir)
    outputs = [out_dir / name for name in OUTPUTS]
    inputs = {"ensemble": ocean_dir / "ensemble.nc", "truth": ocean_dir / "truth.nc", "scenario": Path(scenario_path)} | {
        f"checkpoint[{i}]": Path(c) for i, c in enumerate(checkpoints)}
    files.refuse_inputs(outputs, inputs)
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a folder; the output folder must be a folder")
    if out_dir.is_dir():
        for output in outputs:
            files.check_writable(output, overwrite)
    scenario = Scenario.from_yaml(scenario_path)
    prior = load_prior(ocean_dir / "ensemble.nc", members, np.random.default_rng(seeds[0]), chunks)
    if prior.sizes["time"] < (FRAMES - 1) * cycles + 1:
        raise InputError(f"{ocean_dir / 'ensemble.nc'}: {prior.sizes['time']} frames cover {(prior.sizes['time'] - 1) // (FRAMES - 1)} "
                         f"windows of 120 h; --cycles {cycles} needs {(FRAMES - 1) * cycles + 1} (make it with auvplan synth --hours {120 * cycles})")
    truth = truth_on(prior, ocean_dir / "truth.nc")
    _check_policies(strategies, prior, scenario)
    with files.output_folder(out_dir, lock=False), files.claim(outputs, inputs, overwrite):
        rows = []
        for seed in seeds:
            for name, strategy in strategies:
                if on_loop is not None:
                    on_loop(f"{name}, seed {seed}")
                rows += _loop(prior, truth, scenario, (name, strategy), Loop(settings, cycles, plan_on, train_minutes, threads), seed, client)
        rows += _free(prior, truth, cycles)
        with files.transaction():  # the two tables and the figure replaced together, or none
            files.write_text(outputs[0], _csv(rows))
            files.write_text(outputs[1], _summary_csv(cycle_summary(rows)))
            with files.atomic_path(outputs[2]) as tmp:
                cycle_rmse(rows, tmp)
    return rows


def _check_policies(strategies: list[tuple[str, Choice]], prior: xr.Dataset, scenario: Scenario) -> None:
    """Each learned policy must have been trained on this grid and fleet size: refused before the output folder is made."""
    learned = [choice for _, choice in strategies if choice.checkpoint is not None]
    if not learned:
        return
    from auvplan.agents import checkpoint  # imports torch only for a learned policy

    shape = (len(GLOBAL_CHANNELS), prior.sizes["depth"], prior.sizes["lat"], prior.sizes["lon"])
    for choice in learned:
        checkpoint.load(choice.checkpoint).check_compatible(shape, scenario.n_auv)


def strategies_of(planners: Sequence[str], checkpoints: Sequence[Path]) -> list[tuple[str, Choice]]:
    """The loop's strategies, named: random paths first (the reference), then each baseline and each checkpoint
    (``learned``, or ``learned-<run folder>`` when there are several)."""
    if not planners and not checkpoints:
        raise ConfigError("give at least one --planner or --checkpoint")
    named = [("random", choose("random", None))] + [(name, choose(name, None)) for name in planners if name != "random"]
    for path in map(Path, checkpoints):
        named.append(("learned" if len(checkpoints) == 1 else f"learned-{(path if path.is_dir() else path.parent).name}", choose(None, path)))
    names = [name for name, _ in named]
    twice = next((name for i, name in enumerate(names) if name in names[:i]), None)
    if twice is not None:
        raise ConfigError(f"--planner and --checkpoint: '{twice}' is given twice")
    return named


def _window(ds: xr.Dataset | xr.DataArray, k: int):
    return ds.isel(time=slice((FRAMES - 1) * k, (FRAMES - 1) * k + FRAMES))


@dataclass(frozen=True)
class Loop:
    """What every strategy's loop shares: the filter ``settings``, the number of windows (``cycles``), the ensemble the
    information tables come from (``plan_on``), the minutes a learned policy is fine-tuned on each window (None: not) and the
    fine-tune's torch threads (None: chosen from the free cores)."""

    settings: Settings
    cycles: int
    plan_on: str = "forecast"
    train_minutes: float | None = None
    threads: int | None = None


def _loop(prior, truth, scenario: Scenario, named: tuple[str, Choice], loop: Loop, seed: int, client=None) -> list[CycleRow]:
    """The rows of one strategy's loop (``named``: its name and choice) for one seed, window after window."""
    name, strategy = named
    settings, plan_on = loop.settings, loop.plan_on
    train_minutes = loop.train_minutes if strategy.checkpoint is not None else None
    name += " (fine-tuned)" * (train_minutes is not None)
    rng = np.random.default_rng(seed)
    increment, rows = None, []
    needs_info = strategy.needs_ensemble(scenario)
    policy = _Policy(strategy.checkpoint, loop.threads) if train_minutes is not None else None
    for k in range(loop.cycles):
        members, window_truth = _window(prior, k), _window(truth, k)
        forecast = run_window(members, no_observations(), settings, rng, initial_increment=increment,
                              keep_members=needs_info and plan_on == "forecast", client=client)
        field = window_field(forecast, members, settings if needs_info else None, plan_on)
        env = FleetEnv(field, scenario, n_envs=1, seed=seed + k)
        planner = strategy.build(env, seed + k) if policy is None else policy.tuned(field, scenario, train_minutes, seed + k)
        track = rollout(env, planner).track
        obs = _observe(window_truth, field, track, settings.sensor, rng)
        analysis = run_window(members, obs, settings, rng, initial_increment=increment, client=client)
        increment = analysis.final_increment
        rows.append(CycleRow(k, name, score(forecast.mean, window_truth.values), score(analysis.mean, window_truth.values),
                             spread(forecast.spread), spread(analysis.spread), seed))
        last = np.stack([track["lon"][:, -1], track["lat"][:, -1], track["layer"][:, -1]], axis=-1)
        scenario = replace(
            scenario, fleet=replace(scenario.fleet, starts=tuple(map(tuple, last.tolist())), heading_deg=float(np.mean(track["heading"][:, -1])))
        )
    return rows


class _Policy:
    """A learned policy fine-tuned window after window (``cycle --train-minutes``): its record and current weights."""

    def __init__(self, path: Path, threads: int | None = None):
        from auvplan.agents import checkpoint  # imports torch only for a learned policy
        from auvplan.planners.learned import resolve_checkpoint

        loaded = checkpoint.load(resolve_checkpoint(path))
        self.record = loaded.record.required(loaded.path, "--train-minutes", "config", "scenario")
        self.network, self.threads = loaded.network(), threads

    def tuned(self, field: xr.Dataset, scenario: Scenario, minutes: float, seed: int):
        """The planner of the policy fine-tuned on ``field`` from the fleet's starts of ``scenario``, on the reward it was trained on."""
        from auvplan.agents.finetune import fine_tune
        from auvplan.planners.learned import LearnedPlanner

        own = replace(scenario, rewards=self.record.scenario.rewards)
        self.network = fine_tune(self.network, self.record, field, own, minutes, seed, threads=self.threads).network
        return LearnedPlanner.of(self.network, self.record)


def spread(values: np.ndarray) -> float:
    """The ensemble's spread over a window: the root of the mean variance over frames and water cells, °C
    (beside the RMSE, the calibration check: a spread far below the RMSE is an ensemble that has collapsed)."""
    return float(np.sqrt(np.nanmean(values.astype(np.float64) ** 2)))


def _free(prior, truth, cycles: int) -> list[CycleRow]:
    """The ensemble without observations: its mean against the truth, window by window."""
    rows = []
    for k in range(cycles):
        temp = _window(prior, k).temp
        rmse, free_spread = score(temp.mean("member").values, _window(truth, k).values), spread(temp.std("member", ddof=1).values)
        rows.append(CycleRow(k, "no observations", rmse, rmse, free_spread, free_spread))
    return rows


def window_field(forecast, members: xr.Dataset, info: Settings | None = None, plan_on: str = "forecast") -> xr.Dataset:
    """field.nc of a window's forecast (a :func:`run_window` result without observations, carried from the last
    window's analysis): its ensemble mean temperature and the members' mean currents; with the filter's ``info``
    settings also the tables of ``r_info`` from the forecast members themselves (``keep_members``), so water the
    fleet sampled in earlier windows, whose spread the analyses reduced, is worth less (``plan_on="free"``: from the
    free members instead)."""
    coords = {d: members[d].values for d in ("time", "depth", "lat", "lon")}
    temp = xr.DataArray(forecast.mean, dims=("time", "depth", "lat", "lon"), coords=coords)
    currents = tuple(members[name].mean("member").load() for name in ("u", "v")) if "u" in members else None  # in memory, like the mean
    field = build_field(temp, coords["time"], currents)
    if info is None:
        return field
    chosen = info.filter  # the filter's radii where it has them (pf does not localise)
    default = InfoSettings()
    tables = InfoSettings(localization_km=getattr(chosen, "localization_km", default.localization_km),
                          localization_m=getattr(chosen, "localization_m", default.localization_m), obs_error=chosen.obs_error)
    ensemble = _forecast_members(forecast, members) if plan_on == "forecast" else members.temp
    return field.assign(info_variables(ensemble, field, tables))


def _forecast_members(forecast, members: xr.Dataset) -> xr.DataArray:
    """The forecast's members ``(member, time, depth, lat, lon)`` on the grid, NaN on land."""
    temp = members.temp.transpose("member", "time", "depth", "lat", "lon")
    water = np.isfinite(temp.values).all(axis=(0, 1))
    values = np.full(temp.shape, np.nan, np.float32)
    values[:, :, water] = np.moveaxis(forecast.members, 0, 1)  # (N, T, cells)
    return temp.copy(data=values)


def _observe(truth: xr.DataArray, field: xr.Dataset, track: dict, sensor: Sensor, rng) -> Observations:
    """The samples of ``track`` as ``sensor`` measures ``truth`` (those with no water dropped)."""
    times = np.broadcast_to(field.time.values[None], track["lon"].shape)
    values = sensor.measure(truth, times, track["depth"], track["lat"], track["lon"], rng)
    keep = np.isfinite(values).ravel()
    flat = lambda a: np.asarray(a).ravel()[keep]  # noqa: E731
    return Observations(flat(times), flat(track["depth"]), flat(track["lat"]), flat(track["lon"]), flat(values))


def _csv(rows: list[CycleRow]) -> str:
    buffer = text_io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(["cycle", "strategy", "seed", "rmse_forecast", "rmse_analysis", "spread_forecast", "spread_analysis"])
    writer.writerows([r.cycle, r.strategy, "" if r.seed is None else r.seed,
                      *(f"{v:.5f}" for v in (r.rmse_forecast, r.rmse_analysis, r.spread_forecast, r.spread_analysis))] for r in rows)
    return buffer.getvalue()


def _summary_csv(table: list[dict]) -> str:
    buffer = text_io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(table[0]))
    writer.writeheader()
    writer.writerows({k: f"{v:.5f}" if isinstance(v, float) else v for k, v in row.items()} for row in table)
    return buffer.getvalue()
