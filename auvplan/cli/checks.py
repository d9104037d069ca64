"""``auvplan scenario`` and ``auvplan info``: checking inputs."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from auvplan.cli.app import app, console, handle_errors, print_table
from auvplan.cli.help import examples
from auvplan.cli.options import Edge, pair_option
from auvplan.errors import ConfigError


@app.command(epilog=examples(
    'auvplan scenario examples/scenarios/table4.yaml --field field.nc',
    'auvplan scenario mine.yaml --new --field field.nc --lon -8,-1 --lat 55,60 --auvs 5',
))
@handle_errors
def scenario(
    path: Annotated[Path, typer.Argument(help="Scenario YAML (see examples/scenarios/); with --new, the one to write.")],
    field: Annotated[Path | None, typer.Option(help="field.nc to check the starts against (land, seabed, region, obstacles).")] = None,
    new: Annotated[bool, typer.Option("--new", help="Write PATH: a scenario for the --lon/--lat box of --field.")] = False,
    lon: Annotated[str | None, typer.Option(help="With --new: the box's west,east bounds, degrees (e.g. -8,-1).")] = None,
    lat: Annotated[str | None, typer.Option(help="With --new: the box's south,north bounds, degrees (e.g. 55,60).")] = None,
    auvs: Annotated[int | None, typer.Option(help="With --new: fleet size (default: one AUV per --spacing-km of water along the edge).")] = None,
    layer: Annotated[int | None, typer.Option(help="With --new: 1-based layer of the starts (default 1, the shallowest).")] = None,
    edge: Annotated[Edge | None, typer.Option(help="With --new: where the fleet enters the box (default auto: the edge with most water).")] = None,
    spacing_km: Annotated[float | None, typer.Option(help="With --new: km of water along the edge per AUV (default 100).")] = None,
    overwrite: Annotated[bool, typer.Option(help="With --new: replace PATH if it exists.")] = False,
) -> None:
    """Check a scenario file (and, with --field, its starts against a field) and summarise it; --new writes one for a box."""
    from auvplan.steps import scenario as step

    choices = {key: value for key, value in (("auvs", auvs), ("layer", layer), ("edge", edge), ("spacing_km", spacing_km)) if value is not None}
    if new:
        missing = [flag for flag, given in (("--field", field), ("--lon", lon), ("--lat", lat)) if given is None]
        if missing:
            raise ConfigError(f"--new needs {', '.join(missing)} (the field and the box to make a scenario for)")
        mission, env = step.new(path, field, pair_option(lon, "--lon", "WEST,EAST in degrees (e.g. -8,-1)"),
                                pair_option(lat, "--lat", "SOUTH,NORTH in degrees (e.g. 55,60)"), overwrite=overwrite, **choices)
        console.print(f"wrote {path}", highlight=False, soft_wrap=True)
    else:
        given = [key for key, value in (("lon", lon), ("lat", lat), *choices.items(), ("overwrite", overwrite or None)) if value is not None]
        if given:
            raise ConfigError(f"--{given[0].replace('_', '-')} makes a new scenario: give it with --new (and --field, --lon, --lat)")
        mission, env = step.run(path, field)
    from rich.table import Table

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
    for i, (start_lon, start_lat, start_layer) in enumerate(mission.fleet.starts):
        extra = (f"{env.grid.to_geo(env.starts[i])['depth']:.0f}", "yes") if env else ()
        table.add_row(f"auv_{i}", f"{start_lon:.2f}", f"{start_lat:.2f}", f"{start_layer:g}", *extra)
    console.print(table)


@app.command(epilog=examples(
    'auvplan info field.nc',
    'auvplan info analysis.nc   # in a log or a pipe: whole rows, as wide as they need',
))
@handle_errors
def info(path: Annotated[Path, typer.Argument(help="A NetCDF file written by auvplan (or any NetCDF).")]) -> None:
    """Summarise a NetCDF file: dimensions and the range of every variable."""
    from auvplan.ocean.ingest import open_dataset, read_errors
    from auvplan.summaries import field_table

    with read_errors(path):
        table = field_table(open_dataset(path, check_size=False), path)  # read block by block, however much a file declares
    print_table(table)

