"""``auvplan scenario``: load a scenario file and, given a field, check it against the grid."""

from __future__ import annotations

from pathlib import Path

from auvplan.env import FleetEnv, Scenario
from auvplan.loaders import load_field


def run(scenario_path: Path, field_path: Path | None = None) -> tuple[Scenario, FleetEnv | None]:
    """The checked scenario, and (with a field) the environment built from both."""
    scenario = Scenario.from_yaml(scenario_path)
    if field_path is None:
        return scenario, None
    return scenario, FleetEnv(load_field(field_path), scenario)
