"""``auvplan scenario``: load a scenario file and, given a field, check it against the grid."""

from __future__ import annotations

from pathlib import Path

import xarray as xr

from auvplan.contracts import validate_field
from auvplan.env import FleetEnv, Scenario
from auvplan.ocean.ingest import open_dataset


def load_field(path: str | Path) -> xr.Dataset:
    """Open and validate a field.nc (its layout, then the values of its water cells), loaded into memory."""
    ds = validate_field(open_dataset(path), path).load()
    return validate_field(ds, path, values=True)


def run(scenario_path: Path, field_path: Path | None = None) -> tuple[Scenario, FleetEnv | None]:
    """The checked scenario, and (with a field) the environment built from both."""
    scenario = Scenario.from_yaml(scenario_path)
    if field_path is None:
        return scenario, None
    return scenario, FleetEnv(load_field(field_path), scenario)
