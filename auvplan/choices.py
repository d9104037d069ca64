"""The names the command line offers for its options with a fixed set of values (listed in ``--help``,
completed by the shell, refused by the parser when unknown).

This module imports nothing, so the CLI starts without the tables the names come from (the filters
pull numba, the cores torch). The registries keep their own keys; ``tests/test_choices.py`` checks
that each tuple here is exactly their keys, in order. The tuples that are not registries live here
alone and their modules import them.
"""

FILTERS = ("lpf", "pf", "letkf")  # the keys of auvplan.da.methods.FILTERS
PLANNERS = ("random", "lawnmower", "greedy", "info-greedy", "info-rollout")  # the keys of auvplan.planners.BASELINES
CORES = ("gru", "lstm", "rnn", "none")  # the keys of auvplan.agents.cores.CORES
DEVICES = ("auto", "cpu", "cuda")  # what auvplan.agents.trainer.resolve_device accepts
RESAMPLERS = ("systematic", "stratified", "residual", "multinomial")  # auvplan.da.particle
TIME_METHODS = ("linear", "cubic")  # auvplan.ocean.frames
PATH_FORMATS = ("nc", "csv", "geojson")  # auvplan.steps.plan: paths.nc and the waypoint files
