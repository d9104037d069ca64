"""``auvplan synth`` and ``auvplan prep``: the ocean and the planning field."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvplan.cli.app import app, console, handle_errors, options_checked, progress, stage_progress
from auvplan.cli.help import examples
from auvplan.cli.options import (
    ChunksOption,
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

