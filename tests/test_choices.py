"""auvplan.choices: the CLI's light name tables are exactly the registries' keys."""

import subprocess
import sys

from auvplan import choices


def test_each_registry_is_its_table_of_names_in_order():
    from auvplan.agents.cores import CORES
    from auvplan.da.methods import FILTERS
    from auvplan.planners import BASELINES

    assert list(BASELINES) == list(choices.PLANNERS) and list(FILTERS) == list(choices.FILTERS) and list(CORES) == list(choices.CORES)
    for registry, table in ((BASELINES, choices.PLANNERS), (FILTERS, choices.FILTERS)):
        assert all(registry[name] is choices.imported(path) for name, path in table.items())
    assert [(c.paper_name, c.colour, c.builder) for c in CORES.values()] == list(choices.CORES.values())
    assert all(BASELINES[name].name == name for name in BASELINES)


def test_the_names_are_known_without_importing_what_they_name():
    code = "import sys, auvplan.choices as c; print(sorted(m for m in sys.modules if m.startswith(('numpy', 'auvplan'))), c.PLANNERS['random'])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out == "['auvplan', 'auvplan.choices'] auvplan.planners.random:RandomPlanner\n"


def test_the_other_tuples_are_the_ones_their_modules_check_against():
    from auvplan.agents import sweeps
    from auvplan.da import particle
    from auvplan.env import scenario
    from auvplan.ocean import frames
    from auvplan.planners import info_greedy
    from auvplan.steps import plan

    assert particle.RESAMPLERS is choices.RESAMPLERS and frames.TIME_METHODS is choices.TIME_METHODS
    assert sweeps.DEVICES is choices.DEVICES and plan.PATH_FORMATS is choices.PATH_FORMATS
    assert info_greedy.SCORES is choices.INFO_SCORES
    assert scenario.EDGES is choices.EDGES and list(scenario.ENTRY_HEADINGS) == [edge for edge in choices.EDGES if edge != "auto"]


def test_every_device_name_is_one_the_trainer_resolves():
    import pytest
    import torch

    from auvplan.agents.trainer import resolve_device
    from auvplan.errors import ConfigError

    for name in choices.DEVICES:
        if name != "cuda" or torch.cuda.is_available():
            assert resolve_device(name).type in ("cpu", "cuda")
    with pytest.raises(ConfigError, match="auto, cpu or cuda"):
        resolve_device("tpu")
