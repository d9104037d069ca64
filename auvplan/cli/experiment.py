"""``auvplan plan``, ``assimilate``, ``report`` and ``cycle``: the observing experiment."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvplan.cli.app import app, console, filter_settings, handle_errors, print_table, progress
from auvplan.cli.help import examples
from auvplan.cli.options import (
    PARALLEL,
    AdaptiveInflationOption,
    ChunksOption,
    DepthErrorOption,
    Device,
    FieldOption,
    Filter,
    InfoScore,
    PathFormat,
    Planner,
    PlannerName,
    PlanOn,
    PositionErrorOption,
    Resampler,
    RtpsOption,
    ScenarioOption,
    SchedulerOption,
    SensorBiasOption,
    SensorNoiseOption,
    TempRangeOption,
    ThreadsOption,
    chunks_option,
    seeds_option,
    sensor_option,
    temp_range_option,
)

PLAN_QUIET_SECONDS = 5.0  # plan prints progress lines (outside a terminal) only once it has run this long: most planners take less


def _plan_progress(bar):
    """``on_progress`` of the plan step on ``bar``: the AUVs' moves chosen, of all, and what comes next."""
    return lambda done, total, what: bar.update(completed=done, total=total, detail=what)


@app.command(epilog=examples(
    'auvplan plan --field field.nc --scenario examples/scenarios/table4.yaml --planner greedy --truth ocean/truth.nc -o p-greedy.nc',
    'auvplan plan --field field.nc --scenario examples/scenarios/table4.yaml --checkpoint run/ -o p-learned.nc',
    'auvplan -v plan --field field.nc --scenario S.yaml --planner info-rollout --horizon 2 -o p-rollout.nc',
))
@handle_errors
def plan(
    field: FieldOption,
    scenario: ScenarioOption,
    output: Annotated[Path, typer.Option("--output", "-o", help="paths.nc to write (plus PATHS.metrics.json).")],
    checkpoint: Annotated[Path | None, typer.Option(help="The learned planner: a run folder of auvplan train (its best.pt, else "
                                                         "checkpoint.pt) or a .pt file.")] = None,
    planner: Annotated[Planner | None, typer.Option(help="A baseline instead (info-greedy needs a field prepped with --ensemble); "
                                                     "--planner info-rollout with --checkpoint rolls out the learned policy.")] = None,
    truth: Annotated[Path | None, typer.Option(help="Nature run to sample temp_obs from; default: the forecast field.")] = None,
    sensor_noise: SensorNoiseOption = None,
    sensor_bias: SensorBiasOption = None,
    position_error_m: PositionErrorOption = None,
    depth_error_m: DepthErrorOption = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the planner and the sensor's errors.")] = 0,
    format: Annotated[PathFormat, typer.Option("--format", help="Also write waypoints: csv or geojson (nc is always written).")] = "nc",
    device: Annotated[Device, typer.Option(help="Device of a learned planner.")] = "cpu",
    horizon: Annotated[int | None, typer.Option(help="info-rollout: moves rolled out after the current one (default 4).")] = None,
    candidates: Annotated[int | None, typer.Option(help="info-rollout: moves tried per AUV and step (default 4).")] = None,
    score: Annotated[InfoScore | None, typer.Option(help="info-greedy, info-rollout: a sample's information by the exact serial "
                                                          "ensemble update (serial, the default) or the environment's r_info (reward; "
                                                          "info-rollout's candidates and continuations use r_info either way).")] = None,
    with_info_greedy: Annotated[bool, typer.Option("--with-info-greedy", help="info-rollout with --checkpoint: info-greedy is a second "
                                                    "base policy (its candidates rolled out with it beside the policy's; "
                                                    "twice the time).")] = False,
    overwrite: Annotated[bool, typer.Option(help="Replace existing outputs.")] = False,
) -> None:
    """Roll a learned policy or a baseline planner out into AUV paths with the paper's path metrics."""
    from auvplan.steps import plan as step

    formats = ("nc",) if format == "nc" else ("nc", format)
    sensor = sensor_option(sensor_noise, sensor_bias, position_error_m, depth_error_m)
    with progress(f"planning ({planner or 'learned'}{' + checkpoint' * (planner is not None and checkpoint is not None)})", unit="moves",
                  after=PLAN_QUIET_SECONDS) as bar:
        result = step.run(field, scenario, output, checkpoint=checkpoint, planner=planner, truth=truth, sensor=sensor, seed=seed,
                          formats=formats, overwrite=overwrite, device=device, on_progress=_plan_progress(bar),
                          planner_options={k: v for k, v in {"horizon": horizon, "candidates": candidates, "score": score,
                                                             "with_info_greedy": with_info_greedy or None}.items() if v is not None})
    from auvplan.summaries import metrics_table

    print_table(metrics_table(result.metrics, f"{result.paths.attrs['planner']} on {result.paths.attrs['scenario']}"))
    console.print("wrote " + ", ".join(str(p) for p in result.written), highlight=False, soft_wrap=True)


@app.command(epilog=examples(
    'auvplan assimilate --prior ocean/ensemble.nc --obs p-random.nc --truth ocean/truth.nc -o analysis.nc',
    'auvplan assimilate --prior ocean/ensemble.nc --obs p-random.nc --compare p-greedy.nc p-learned.nc --twins 4 -o analysis.nc',
    'auvplan assimilate --prior ocean/ensemble.nc --obs p.nc --method letkf --localization-km 80 -o analysis.nc',
))
@handle_errors
def assimilate(
    prior: Annotated[Path, typer.Option(help="Prior ensemble (member dim) or a single forecast (perturbed into members).")],
    obs: Annotated[Path, typer.Option(help="paths.nc from auvplan plan, or samples from the sea: an OceanGliders OG1.0 or IOOS glider DAC "
                                           "file, an Argo profile, a CSV of time,lon,lat,depth,temperature[,error].")],
    output: Annotated[Path, typer.Option("--output", "-o", help="analysis.nc to write.")],
    truth: Annotated[Path | None, typer.Option(help="Nature run: samples without temp_obs are taken from it, and the analysis is scored.")] = None,
    method: Annotated[Filter, typer.Option(rich_help_panel="Filter",
                                           help="Filter: lpf (localised PF), pf (bootstrap SIR) or letkf (auvplan.da.methods.FILTERS).")] = "lpf",
    members: Annotated[int | None, typer.Option(help="Members to use (default: all; 32 when perturbing a forecast).")] = None,
    obs_error: Annotated[float, typer.Option(rich_help_panel="Filter", help="Observation error standard deviation, °C.")] = 0.1,
    localization_km: Annotated[float | None, typer.Option(rich_help_panel="Filter",
                                                          help="lpf/letkf: horizontal localisation radius (taper 0), km [default: 50].")] = None,
    localization_m: Annotated[float | None, typer.Option(rich_help_panel="Filter",
                                                         help="lpf/letkf: vertical localisation radius, m [default: 100].")] = None,
    propagation: Annotated[bool, typer.Option(rich_help_panel="Filter", help="Carry each analysis to the next frame with the tracer model.")] = True,
    resampling: Annotated[Resampler | None, typer.Option(rich_help_panel="Filter",
                                                         help="pf: how particles are resampled [default: systematic].")] = None,
    jitter: Annotated[float | None, typer.Option(rich_help_panel="Filter",
                                                 help="pf/lpf: regularisation noise, in prior spreads [default: 0.1].")] = None,
    inflation: Annotated[float | None, typer.Option(rich_help_panel="Filter", help="letkf: multiplicative inflation [default: 1].")] = None,
    rtps: RtpsOption = None,
    adaptive_inflation: AdaptiveInflationOption = None,
    sensor_noise: SensorNoiseOption = None,
    sensor_bias: SensorBiasOption = None,
    position_error_m: PositionErrorOption = None,
    depth_error_m: DepthErrorOption = None,
    seed: Annotated[int, typer.Option(rich_help_panel="Filter", min=0, help="Seed of resampling, jitter and the sensor's errors.")] = 0,
    compare: Annotated[list[Path] | None, typer.Option(rich_help_panel="Comparison",
                                                       help="More path sets to score on the same prior and truth.")] = None,
    twins: Annotated[int, typer.Option(rich_help_panel="Comparison",
                                       help="Also score every path set against this many twin truths: member j of the prior in turn "
                                            "the truth, the others its prior, the samples taken again from it (no truth needed).")] = 0,
    twin_truths: Annotated[Path | None, typer.Option(help="twins.nc of auvplan synth --twins: the twin truths are its members, held out "
                                                          "of the prior and of every planner's tables (leak-free), not the prior's.")] = None,
    temp_range: TempRangeOption = "-5,45",
    chunks: ChunksOption = None,
    scheduler: SchedulerOption = None,
    workers: Annotated[
        int | None, typer.Option(help="Run the local analyses and the propagation on a local dask cluster of this many worker threads.",
                                    rich_help_panel=PARALLEL)
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Assimilate AUV samples into a prior ensemble and score the analysis against the truth."""
    from auvplan.loaders import CHUNK_DIMS
    from auvplan.parallel import cluster
    from auvplan.steps import assimilate as step

    settings = filter_settings(method, propagation, sensor_option(sensor_noise, sensor_bias, position_error_m, depth_error_m),
                               obs_error=obs_error, localization_km=localization_km, localization_m=localization_m,
                               jitter=jitter, inflation=inflation, resampling=resampling, rtps=rtps, adaptive_inflation=adaptive_inflation)
    blocks = chunks_option(chunks, CHUNK_DIMS, scheduler, workers)
    sets = 1 + len(compare or [])
    # threads: the blocks are numpy work that releases the GIL, and threads need no copies of the ensemble
    with cluster(scheduler, workers, processes=False) as client, \
            progress(f"assimilating {sets} path set{'s' * (sets > 1)} ({method})", unit="frames") as bar:
        scored = step.run(prior, obs, output, truth_path=truth, settings=settings, members=members, seed=seed, compare=compare or [],
                          overwrite=overwrite, on_frame=lambda done, total: bar.update(completed=done, total=total), chunks=blocks,
                          client=client, temp_range=temp_range_option(temp_range), twins=twins,
                          twin_truths=twin_truths)
    from auvplan.summaries import assimilation_table

    print_table(assimilation_table([item.record for item in scored], method))
    console.print(f"wrote {output}", highlight=False)


@app.command(epilog=examples(
    'auvplan report runs/ paths/ analyses/ field.nc -o report/',
))
@handle_errors
def report(
    folders: Annotated[list[Path], typer.Argument(help="Folders with training runs, paths files and analyses (searched recursively).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Report folder: report.md and PNG figures.")],
    overwrite: Annotated[bool, typer.Option(help="Replace an existing report (and remove its figures this one does not draw).")] = False,
) -> None:
    """Figures and the paper's Tables 3, 5 and 7 (mean ± 95% CI over seeds, and best 3 of N)."""
    from auvplan.steps import report as step

    with console.status("drawing the report…"):
        path = step.run(folders, output, overwrite=overwrite)
    console.print(f"wrote {path} and its figures", highlight=False)


@app.command(epilog=examples(
    'auvplan cycle --ocean ocean240h/ --scenario examples/scenarios/table4.yaml --planner greedy --planner info-greedy -o cycle/',
    'auvplan cycle --ocean ocean240h/ --scenario S.yaml --checkpoint run/ --seeds 0,1,2 --plan-on free -o cycle/',
))
@handle_errors
def cycle(
    ocean: Annotated[Path, typer.Option(help="Folder from auvplan synth --hours 120·K: ensemble.nc (the forecast) and truth.nc.")],
    scenario: Annotated[Path, typer.Option(help="Scenario YAML (the AUVs' first starts).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder: cycles.csv, cycles_summary.csv and cycles.png.")],
    cycles: Annotated[int, typer.Option(help="Number of 120 h windows.")] = 2,
    checkpoint: Annotated[list[Path] | None, typer.Option(help="A learned policy (run folder or .pt); repeat for several.")] = None,
    planner: Annotated[list[PlannerName] | None, typer.Option(help="A baseline planner; repeat for several (random paths always run).")] = None,
    method: Annotated[Filter, typer.Option(help="Filter (auvplan.da.methods.FILTERS).")] = "lpf",
    rtps: RtpsOption = None,
    adaptive_inflation: AdaptiveInflationOption = None,
    sensor_noise: SensorNoiseOption = None,
    sensor_bias: SensorBiasOption = None,
    position_error_m: PositionErrorOption = None,
    depth_error_m: DepthErrorOption = None,
    members: Annotated[int | None, typer.Option(help="Ensemble members to use.")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of planners, noise and filters (one run).")] = 0,
    seeds: Annotated[str | None, typer.Option(help="Run every strategy once per seed, e.g. 0,1,2 (CIs over them); default: --seed.")] = None,
    plan_on: Annotated[PlanOn, typer.Option(help="Information tables from the window's forecast (what the fleet learned) or the free "
                                              "ensemble (an ablation): forecast or free.")] = "forecast",
    train_minutes: Annotated[float | None, typer.Option(help="Fine-tune each --checkpoint's policy for this many minutes (at most 1440) "
                                                              "on every window's forecast before it plans (on its training reward).")] = None,
    threads: ThreadsOption = None,
    chunks: ChunksOption = None,
    scheduler: SchedulerOption = None,
    workers: Annotated[
        int | None, typer.Option(help="Run each window's analyses and propagation on a local dask cluster of this many worker threads.",
                                    rich_help_panel=PARALLEL)
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace existing cycles files.")] = False,
) -> None:
    """The closed loop: plan on the forecast, sample the truth, assimilate, re-forecast, re-plan — K times."""
    import itertools

    from rich.table import Table

    from auvplan.loaders import CHUNK_DIMS
    from auvplan.parallel import cluster
    from auvplan.stats import cycle_summary
    from auvplan.steps import cycle as step

    settings = filter_settings(method, sensor=sensor_option(sensor_noise, sensor_bias, position_error_m, depth_error_m), rtps=rtps,
                               adaptive_inflation=adaptive_inflation)
    blocks = chunks_option(chunks, CHUNK_DIMS, scheduler, workers)
    with cluster(scheduler, workers, processes=False) as client, progress(f"cycling {cycles} windows") as bar:
        loops = itertools.count(1)
        rows = step.run(ocean, scenario, output, cycles=cycles, checkpoints=checkpoint or [], planners=[p.value for p in planner or []],
                        settings=settings, members=members, seeds=seeds_option(seeds) if seeds is not None else [seed], overwrite=overwrite,
                        on_loop=lambda label: bar.update(detail=f"loop {next(loops)}: {label}"), plan_on=plan_on, chunks=blocks,
                        client=client, train_minutes=train_minutes, threads=threads)
    table = Table(title="analysis RMSE against the truth per window (°C, mean ± 95 % CI over seeds; gain over random paths, paired)",
                  title_justify="left")
    for column in ("window", "strategy", "seeds", "analysis RMSE", "gain over random"):
        table.add_column(column, justify="right" if column != "strategy" else "left", overflow="fold")
    for row in cycle_summary(rows):
        ci = "" if row["rmse_ci"] != row["rmse_ci"] else f" ± {row['rmse_ci']:.4f}"
        gain = "—" if row["gain_over_random_percent"] != row["gain_over_random_percent"] else (
            f"{row['gain_over_random_percent']:+.1f} %" + ("" if row["gain_ci"] != row["gain_ci"] else f" ± {row['gain_ci']:.1f}"))
        table.add_row(str(row["cycle"]), row["strategy"], str(row["seeds"]), f"{row['rmse_analysis']:.4f}{ci}", gain)
    print_table(table)
    console.print(f"wrote {', '.join(str(output / name) for name in step.OUTPUTS)}", highlight=False)

