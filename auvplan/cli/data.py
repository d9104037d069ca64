"""``auvplan synth`` and ``auvplan prep``: the ocean and the planning field."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvplan.cli.app import app, console, handle_errors, options_checked, progress, stage_progress
from auvplan.cli.help import examples
from auvplan.cli.options import (
    ChunksOption,
    EnsembleMethod,
    Nature,
    SchedulerOption,
    TempRangeOption,
    TimeMethod,
    WorkerMemoryOption,
    WorkersOption,
    chunks_option,
    land_value_option,
    temp_range_option,
)


@app.command(epilog=examples(
    'auvplan synth ocean/ --seed 0',
    'auvplan synth small/ --resolution 0.5 --layers 8 --members 8   # a quick ocean',
    'auvplan synth ocean/ --hours 240   # two 120 h windows for auvplan cycle',
))
@handle_errors
def synth(
    out_dir: Annotated[Path, typer.Argument(help="Folder for forecast.nc, currents.nc, truth.nc, ensemble.nc.")],
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random draw; same seed, same files.")] = 0,
    resolution: Annotated[float, typer.Option(help="Grid spacing of forecast and truth, degrees.")] = 1 / 6,
    hours: Annotated[float, typer.Option(help="Length of the window, h (120 per cycle of auvplan cycle).")] = 120.0,
    layers: Annotated[int, typer.Option(help="Number of depth layers.")] = 32,
    members: Annotated[int, typer.Option(help="Ensemble members in ensemble.nc.")] = 32,
    twins: Annotated[int, typer.Option(help="Also write twins.nc: this many members held out of the ensemble, the twin truths of "
                                            "assimilate --twin-truths (no planner sees them).")] = 0,
    nature: Annotated[Nature, typer.Option(help="The truth: identical (one more run of the forecast system, a twin of the members) or "
                                                "fraternal (a nature run the forecast system lacks; same forecast and ensemble).")] = "identical",
    overwrite: Annotated[bool, typer.Option(help="Replace existing files in OUT_DIR.")] = False,
) -> None:
    """Write a realistic synthetic South China Sea ocean (truth, forecast, ensemble, currents)."""
    from auvplan.contracts import SYNTH_FILES
    from auvplan.ocean.synth import STAGES, SynthConfig
    from auvplan.steps import synth as step

    config = options_checked(SynthConfig(seed=seed, resolution=resolution, layers=layers, members=members, hours=hours, nature=nature, twins=twins))
    with stage_progress(len(STAGES) + len(SYNTH_FILES), "synthetic ocean", unit="stages") as on_stage:
        written, summary = step.run(out_dir, config, overwrite=overwrite, on_stage=on_stage)
    from rich.table import Table

    table = Table(
        title=f"synthetic ocean in {out_dir}",
        title_justify="left",
        caption=f"{config.nature} nature · forecast RMSE against the truth (layer mean): {summary['forecast_rmse']:.3f} °C · "
                f"the truth's error inside the members' span: {100 * summary['span_share']:.0f} % · "
                f"ensemble RMSE / spread: {summary['rmse_over_spread']:.2f}",
        caption_justify="left",
    )
    for column in ("file", "variables", "shape", "size"):
        table.add_column(column)
    for path, (variables, shape) in written.items():
        table.add_row(path.name, ", ".join(variables), shape, f"{path.stat().st_size / 2**20:.1f} MiB")
    console.print(table)



@app.command(epilog=examples(
    'auvplan prep ocean/forecast.nc --currents ocean/currents.nc -o field.nc',
    'auvplan prep ocean/forecast.nc --currents ocean/currents.nc --ensemble ocean/ensemble.nc -o field.nc   # + info tables',
    'auvplan prep glorys_*.nc -o field.nc --chunks lat=64,lon=64',
))
@handle_errors
def prep(
    forecast: Annotated[
        list[Path],
        typer.Argument(help="3-D temperature forecast (NetCDF, CF or POM/CMEMS/HYCOM names); several files that split the time axis are combined."),
    ],
    output: Annotated[Path, typer.Option("--output", "-o", help="field.nc to write.")],
    currents: Annotated[
        list[Path] | None,
        typer.Option(help="Currents files (any regular grid), split along time: --currents a.nc b.nc or the option repeated; "
                          "default: velocities in FORECAST if any."),
    ] = None,
    ensemble: Annotated[
        Path | None, typer.Option(help="Prior ensemble (member dim) on the forecast's grid and frames: adds the tables of the info reward.")
    ] = None,
    frames: Annotated[int, typer.Option(help="Number of output frames.")] = 21,
    interval: Annotated[str, typer.Option(help="Time between output frames (e.g. 6h, 90min).")] = "6h",
    time_method: Annotated[TimeMethod, typer.Option(help="Time interpolation between the forecast's frames.")] = "linear",
    land_value: Annotated[str, typer.Option(help="Land/seabed sentinel in the temperature, or 'none'.")] = "-10",
    temp_range: TempRangeOption = "-5,45",
    chunks: ChunksOption = None,
    scheduler: SchedulerOption = None,
    workers: WorkersOption = None,
    worker_memory: WorkerMemoryOption = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Turn a forecast into the planning field: frames, RankGauss, gradients, regridded currents."""
    from auvplan.parallel import cluster
    from auvplan.steps import prep as step

    options = options_checked(step.PrepOptions(frames=frames, interval=interval, time_method=time_method, land_value=land_value_option(land_value),
                                               temp_range=temp_range_option(temp_range)))
    blocks = chunks_option(chunks, step.CHUNK_DIMS, scheduler, workers)
    names = step.stages(ensemble is not None)
    with cluster(scheduler, workers, worker_memory), \
            progress(f"preparing {forecast[0].name}{' …' * (len(forecast) > 1)}", len(names), "stages") as bar:
        field = step.run(forecast, output, currents=currents, options=options, overwrite=overwrite, chunks=blocks, ensemble=ensemble,
                         on_stage=lambda stage: bar.update(completed=names.index(stage), detail=stage))
        bar.update(completed=len(names), detail="written")
    from auvplan.summaries import field_summary

    console.print(field_summary(field, output), highlight=False, soft_wrap=True)



def _amplitude_option(text: str) -> tuple[float, ...] | None:
    """``--amplitude auto`` (None) or °C, one value or one per layer: ``0.5`` or ``0.8,0.6,0.3``."""
    from auvplan.errors import ConfigError

    if text.strip().lower() == "auto":
        return None
    try:
        return tuple(float(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"--amplitude must be 'auto' or °C values separated by commas (e.g. 0.5 or 0.8,0.6,0.3), got '{text}'") from None


@app.command()
@handle_errors
def ensemble(
    forecast: Annotated[list[Path], typer.Argument(help="The forecast (files that split its time axis); --method lagged: one file "
                                                        "per forecast issue.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="ensemble.nc to write (for prep --ensemble, assimilate --prior, cycle).")],
    method: Annotated[EnsembleMethod, typer.Option(help="series: EnOI anomalies of a longer --series; lagged: the forecast issues as members; "
                                                        "perturb: smooth random perturbations of the forecast.")] = "perturb",
    members: Annotated[int | None, typer.Option(help="Members to make (default 32; lagged: every issue given).")] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the random perturbations; same seed, same members.")] = 0,
    series: Annotated[list[Path] | None, typer.Option(help="--method series: a longer series of the same product on the forecast's grid "
                                                           "(weeks to months of snapshots; files that split its time axis).")] = None,
    running_days: Annotated[float, typer.Option(help="series: span of the running mean the anomalies are taken about, days.")] = 30.0,
    scale: Annotated[float, typer.Option(help="series: factor on the anomalies.")] = 1.0,
    length_km: Annotated[float, typer.Option(help="perturb: horizontal correlation length, km.")] = 50.0,
    depth_m: Annotated[float, typer.Option(help="perturb: vertical correlation length, m.")] = 100.0,
    amplitude: Annotated[str, typer.Option(help="perturb: standard deviation, °C, one value or one per layer (comma-separated), or auto: "
                                                "the forecast's own variability on the --length-km scale, by layer.")] = "auto",
    displacement_km: Annotated[float, typer.Option(help="perturb: standard deviation of a smooth random displacement of the forecast's "
                                                        "features, km (0: none).")] = 0.0,
    frames: Annotated[int, typer.Option(help="Frames of the window (as prep's).")] = 21,
    interval: Annotated[str, typer.Option(help="Time between frames (as prep's), e.g. 6h.")] = "6h",
    time_method: Annotated[TimeMethod, typer.Option(help="Time interpolation between the forecast's frames.")] = "linear",
    land_value: Annotated[str, typer.Option(help="Land/seabed sentinel in the temperature, or 'none'.")] = "-10",
    temp_range: TempRangeOption = "-5,45",
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Make a prior ensemble from a deterministic forecast: from a longer series (EnOI), forecast issues, or perturbations."""
    from auvplan.steps import ensemble as step

    options = options_checked(step.EnsembleOptions(
        method=method, members=members, seed=seed, frames=frames, interval=interval, time_method=time_method,
        land_value=land_value_option(land_value), temp_range=temp_range_option(temp_range), length_km=length_km, depth_m=depth_m,
        amplitude=_amplitude_option(amplitude), displacement_km=displacement_km, running_days=running_days, scale=scale))
    with progress(f"ensemble ({method}) of {forecast[0].name}"):
        made = step.run(forecast, output, series=series, options=options, overwrite=overwrite)
    from rich.table import Table

    console.print(f"wrote {output}: {made.sizes['member']} members ({method}) × {made.sizes['time']} frames", highlight=False, soft_wrap=True)
    table = Table(title="spread by depth", title_justify="left", caption="members' std, RMS over water and frames", caption_justify="left")
    table.add_column("depth (m)", justify="right")
    table.add_column("spread (°C)", justify="right")
    for depth, spread in step.spread_table(made):
        table.add_row(f"{depth:.1f}", "—" if spread != spread else f"{spread:.3f}")
    console.print(table)


@app.command()
@handle_errors
def regrid(
    source: Annotated[Path, typer.Argument(help="NetCDF on a curvilinear grid (2-D latitude/longitude: ROMS, NEMO native).")],
    output: Annotated[Path, typer.Option("--output", "-o", help="The same variables on a regular lon/lat grid.")],
    resolution: Annotated[float | None, typer.Option(help="Latitude step of the regular grid, degrees (default: the source's cell size).")] = None,
    overwrite: Annotated[bool, typer.Option(help="Replace OUTPUT if it exists.")] = False,
) -> None:
    """Regrid a curvilinear file to a regular lon/lat grid (pyresample); prep and the other commands also do it on reading."""
    from auvplan.steps import regrid as step

    with progress(f"regridding {source.name}"):
        ds = step.run(source, output, resolution=resolution, overwrite=overwrite)
    console.print(f"wrote {output}: {', '.join(map(str, ds.data_vars))} on {ds.sizes['lat']} lat × {ds.sizes['lon']} lon "
                  f"({float(ds.lat[1] - ds.lat[0]):.4g}° × {float(ds.lon[1] - ds.lon[0]):.4g}°)", highlight=False, soft_wrap=True)
