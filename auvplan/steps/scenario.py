"""``auvplan scenario``: load a scenario file and, given a field, check it against the grid; or make one for a box."""

from __future__ import annotations

from pathlib import Path

import yaml

from auvplan import files
from auvplan.env import FleetEnv, Scenario
from auvplan.env.scenario import scenario_for_box
from auvplan.loaders import load_field


def run(scenario_path: Path, field_path: Path | None = None) -> tuple[Scenario, FleetEnv | None]:
    """The checked scenario, and (with a field) the environment built from both."""
    scenario = Scenario.from_yaml(scenario_path)
    if field_path is None:
        return scenario, None
    return scenario, FleetEnv(load_field(field_path), scenario)


def new(output: Path, field_path: Path, lon: tuple[float, float], lat: tuple[float, float], *, overwrite: bool = False,
        **choices) -> tuple[Scenario, FleetEnv]:
    """Write a scenario YAML for a lon/lat box of a field (:func:`auvplan.env.scenario.scenario_for_box`, whose
    keywords ``choices`` passes on); return it, checked against the field as :func:`run` checks a file.

    Nothing is written unless the scenario passes every check (starts in water and in the region, the
    field's frame interval); an existing ``output`` is replaced only with ``overwrite``.
    """
    output = Path(output)
    with files.claim([output], {"field": Path(field_path)}, overwrite):
        field = load_field(field_path)
        mapping = scenario_for_box(field, lon, lat, name=output.stem, **choices)
        scenario = Scenario.from_mapping(mapping, str(output))
        env = FleetEnv(field, scenario)
        comments = [f"A scenario for a box of {Path(field_path).name} (sha256 {files.sha256(field_path)[:12]}…), made by",
                    files.history("scenario"), f"Edit it freely; `auvplan scenario {output.name} --field FIELD.nc` checks it again."]
        header = "".join(f"# {' '.join(line.splitlines())}\n" for line in comments)  # a line break in a file name stays in its comment
        files.write_text(output, header + yaml.safe_dump(mapping, sort_keys=False, default_flow_style=None, allow_unicode=True))
    return Scenario.from_yaml(output), env
