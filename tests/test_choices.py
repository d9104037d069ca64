"""auvplan.choices: the CLI's light name tables are exactly the registries' keys."""

from auvplan import choices


def test_the_names_are_the_registries_keys_in_order():
    from auvplan.agents.cores import CORES
    from auvplan.da.methods import FILTERS
    from auvplan.planners import BASELINES

    assert choices.FILTERS == tuple(FILTERS)
    assert choices.PLANNERS == tuple(BASELINES)
    assert choices.CORES == tuple(CORES)


def test_the_other_tuples_are_the_ones_their_modules_check_against():
    from auvplan.da import particle
    from auvplan.ocean import frames
    from auvplan.steps import plan, sweep

    assert particle.RESAMPLERS is choices.RESAMPLERS and frames.TIME_METHODS is choices.TIME_METHODS
    assert sweep.DEVICES is choices.DEVICES and plan.PATH_FORMATS is choices.PATH_FORMATS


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
