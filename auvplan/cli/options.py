"""Option types shared by the commands: the registries' names (:mod:`auvplan.choices`) and the parsers of text options."""

from __future__ import annotations

import enum
from pathlib import Path
from typing import Annotated, Literal

import typer

from auvplan import choices

# options with a fixed set of values: listed in --help, completed by the shell, an unknown one refused in one line
Filter = Literal[tuple(choices.FILTERS)]
Planner = Literal[tuple(choices.PLANNERS)]
PlannerName = enum.Enum("PlannerName", {name: name for name in choices.PLANNERS}, type=str)  # for a repeatable --planner
Core = Literal[tuple(choices.CORES)]
Device = Literal[choices.DEVICES]
Resampler = Literal[choices.RESAMPLERS]
TimeMethod = Literal[choices.TIME_METHODS]
PathFormat = Literal[choices.PATH_FORMATS]
InfoScore = Literal[choices.INFO_SCORES]
Edge = Literal[choices.EDGES]
Nature = Literal[choices.NATURES]
EnsembleMethod = Literal[choices.ENSEMBLE_METHODS]
PlanOn = Literal[choices.PLAN_ON]

FieldOption = Annotated[Path, typer.Option(help="field.nc from auvplan prep.")]
ScenarioOption = Annotated[Path, typer.Option(help="Scenario YAML.")]
PARALLEL = "Parallel (dask)"  # the help section of the options that run a step in blocks or on a cluster
ChunksOption = Annotated[str | None, typer.Option(help="Work on dask blocks of this size, e.g. lat=64,lon=64 (or auto); needs auvplan[dask].",
                                                  rich_help_panel=PARALLEL)]
SchedulerOption = Annotated[str | None, typer.Option(help="Address of a dask.distributed scheduler to run the blocks on.", rich_help_panel=PARALLEL)]
WorkersOption = Annotated[int | None, typer.Option(help="Run the blocks on a local dask cluster of this many worker processes.",
                                                   rich_help_panel=PARALLEL)]
TempRangeOption = Annotated[str, typer.Option(help="Plausible temperatures LO,HI (°C); values outside are refused as a decoding error.")]
ThreadsOption = Annotated[int | None, typer.Option(min=1, help="Torch threads of the training (default: chosen from the free cores, 1 on "
                                                            "2 cores; docs/training.md, \"Threads\").")]
WorkerMemoryOption = Annotated[str | None, typer.Option(help="Memory cap of each local worker, e.g. 2GB (default: share of the RAM).",
                                                        rich_help_panel=PARALLEL)]
# the simulated instrument (auvplan.da.observe.Sensor), apart from the error a filter assumes (--obs-error)
SENSOR_HELP = "Simulated samples"
SensorNoiseOption = Annotated[float | None, typer.Option("--sensor-noise", rich_help_panel=SENSOR_HELP,
                                                         help="Noise of the simulated sensor, °C std (default 0.01, an AUV CTD).")]
SensorBiasOption = Annotated[float | None, typer.Option("--sensor-bias", rich_help_panel=SENSOR_HELP,
                                                        help="Bias of the simulated sensor, °C (default 0).")]
PositionErrorOption = Annotated[float | None, typer.Option("--position-error-m", rich_help_panel=SENSOR_HELP,
                                                           help="Horizontal navigation error of the AUV, m std per axis (default 100).")]
DepthErrorOption = Annotated[float | None, typer.Option("--depth-error-m", rich_help_panel=SENSOR_HELP,
                                                        help="Depth error of the AUV, m std (default 0.5).")]
RtpsOption = Annotated[float | None, typer.Option(help="Relax the analysis spread to the prior's by this weight, 0–1 (RTPS; model error) "
                                                       "[default: 0].")]
AdaptiveInflationOption = Annotated[bool | None, typer.Option("--adaptive-inflation/--no-adaptive-inflation",
                                                             help="Inflate the prior by the factor its innovations ask for (model error) "
                                                                  "[default: on].")]
SENSOR_FLAGS = {"noise": "--sensor-noise", "bias": "--sensor-bias", "position_error_m": "--position-error-m", "depth_error_m": "--depth-error-m"}


def sensor_option(noise: float | None, bias: float | None, position_error_m: float | None, depth_error_m: float | None) -> dict:
    """The sensor values given on the command line (None: not given), each checked: a wrong one is one line naming its flag."""
    from auvplan.da.observe import Sensor
    from auvplan.schema import validated

    given = {key: value for key, value in {"noise": noise, "bias": bias, "position_error_m": position_error_m,
                                           "depth_error_m": depth_error_m}.items() if value is not None}
    validated(Sensor(**given), "command line", flags=SENSOR_FLAGS)
    return given


def chunks_option(text: str | None, dims: tuple[str, ...], scheduler: str | None, workers: int | None) -> dict | None:
    """Parsed ``--chunks``; ``auto`` when only a cluster is given (a cluster runs blocks)."""
    from auvplan.parallel import parse_chunks

    return parse_chunks(text if text is not None or (scheduler is None and workers is None) else "auto", dims)


def pair_option(text: str, flag: str, form: str) -> tuple[float, float]:
    """Two comma-separated numbers (``LO,HI``) of option ``flag``; ``form`` says what they are, for the message."""
    from auvplan.errors import ConfigError

    try:
        low, high = (float(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"{flag} must be {form}, got '{text}'") from None
    return low, high


def temp_range_option(text: str) -> tuple[float, float]:
    return pair_option(text, "--temp-range", "LO,HI in °C (e.g. -5,45)")


def land_value_option(text: str) -> float | None:
    from auvplan.errors import ConfigError

    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"--land-value must be a number or 'none', got '{text}'") from None



def seeds_option(text: str) -> list[int]:
    """``--seeds 0,1,2`` as a list of ints, each in 0 … 2**32-1."""
    from auvplan.errors import ConfigError, brief
    from auvplan.schema import check_number

    try:
        seeds = [int(part) for part in text.split(",")]
    except ValueError:
        raise ConfigError(f"--seeds must be comma-separated integers (e.g. 0,1,2), got '{brief(text)}'") from None
    return [check_number(seed, "--seeds") for seed in seeds]
