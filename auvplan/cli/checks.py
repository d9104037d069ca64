"""``auvplan scenario`` and ``auvplan info``: checking inputs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvplan.cli.app import app, console, handle_errors


@app.command()
@handle_errors
def scenario(
    path: Annotated[Path, typer.Argument(help="Scenario YAML (see examples/scenarios/).")],
    field: Annotated[Path | None, typer.Option(help="field.nc to check the starts against (land, seabed, region, obstacles).")] = None,
) -> None:
    """Check a scenario file (and, with --field, its starts against a field) and summarise it."""
    from rich.table import Table

    from auvplan.steps import scenario as step

    mission, env = step.run(path, field)
    obstacles = mission.obstacles
    table = Table(
        title=f"{mission.name}: {mission.description}", title_justify="left",
        caption=(
            f"currents {'on' if mission.currents else 'off'} · {len(obstacles.spheres)} spheres, {len(obstacles.cuboids)} cuboids, "
            f"{len(obstacles.dynamic)} dynamic cuboids · speed {mission.fleet.speed_kmh} km/h, Δt {mission.step_hours} h"
        ),
        caption_justify="left",
    )
    for column in ("AUV", "lon", "lat", "layer") + (("depth (m)", "water") if env else ()):
        table.add_column(column, justify="right")
    for i, (lon, lat, layer) in enumerate(mission.fleet.starts):
        extra = (f"{env.grid.to_geo(env.starts[i])['depth']:.0f}", "yes") if env else ()
        table.add_row(f"auv_{i}", f"{lon:.2f}", f"{lat:.2f}", f"{layer:g}", *extra)
    console.print(table)


@app.command()
@handle_errors
def info(path: Annotated[Path, typer.Argument(help="A NetCDF file written by auvplan (or any NetCDF).")]) -> None:
    """Summarise a NetCDF file: dimensions and the range of every variable."""
    from auvplan.ocean.ingest import open_dataset
    from auvplan.summaries import field_table

    table = field_table(open_dataset(path, check_size=False), path)  # read block by block, however much a file declares
    # outside a terminal (a pipe, a log) as wide as the table needs: nothing cut at the 80 columns rich assumes there
    if console.is_terminal:
        console.print(table)  # the terminal's width; a cell too wide wraps (field_table folds, never cuts)
        return
    from rich.console import Console

    natural = console.measure(table, options=console.options.update(max_width=10_000)).maximum
    Console(width=max(console.width, natural), quiet=console.quiet).print(table)

