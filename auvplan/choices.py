"""The registries' names and where their entries live, plus the fixed option values of the CLI.

The CLI offers these names for its options (listed in ``--help``, completed by the shell, refused
by the parser when unknown) without importing what they name: the filters pull numba, the cores
torch. Each registry is one table here, name → ``"module:attribute"``; the registry module
imports its entries from it (:func:`imported`): :data:`auvplan.planners.BASELINES`,
:data:`auvplan.da.methods.FILTERS`, :data:`auvplan.agents.cores.CORES`. Adding a planner, a
filter or a core is its class and one line here (docs/architecture.md). The tuples below are
not registries; they live here alone and their modules import them.
"""

PLANNERS = {  # auvplan.planners.BASELINES: each class has name, sampling, reset(env), act(env, obs)
    "random": "auvplan.planners.random:RandomPlanner",
    "lawnmower": "auvplan.planners.lawnmower:LawnmowerPlanner",
    "greedy": "auvplan.planners.greedy:GreedyPlanner",
    "info-greedy": "auvplan.planners.info_greedy:InfoGreedyPlanner",
    "info-rollout": "auvplan.planners.info_rollout:InfoRolloutPlanner",
}
FILTERS = {  # auvplan.da.methods.FILTERS: frozen dataclasses of their options with problems() and analyse()
    "lpf": "auvplan.da.methods:LocalParticleFilter",
    "pf": "auvplan.da.methods:ParticleFilter",
    "letkf": "auvplan.da.methods:Letkf",
}
CORES = {  # auvplan.agents.cores.CORES: name → (paper name, figure colour, builder(in_features, hidden))
    "gru": ("GE-D3QN", "#d62728", "auvplan.agents.recurrent:GRUCore"),
    "lstm": ("LE-D3QN", "#1f77b4", "auvplan.agents.recurrent:LSTMCore"),
    "rnn": ("RE-D3QN", "#2ca02c", "auvplan.agents.recurrent:RNNCore"),
    "none": ("D3QN", "#9467bd", "auvplan.agents.recurrent:DenseCore"),
}
DEVICES = ("auto", "cpu", "cuda")  # what auvplan.agents.trainer.resolve_device accepts
RESAMPLERS = ("systematic", "stratified", "residual", "multinomial")  # auvplan.da.particle
TIME_METHODS = ("linear", "cubic")  # auvplan.ocean.frames
PATH_FORMATS = ("nc", "csv", "geojson")  # auvplan.steps.plan: paths.nc and the waypoint files
INFO_SCORES = ("reward", "serial")  # what info-greedy and info-rollout score a sample by (auvplan.planners.info_greedy)
INFO_REWARDS = ("tables", "serial")  # how the environment computes r_info (auvplan.env.info, auvplan.env.serial_info)
DOWNSAMPLES = ("pool", "stride")  # how the global encoder's layers shrink the grid (auvplan.agents.networks.GlobalEncoder)
ENSEMBLE_METHODS = ("series", "lagged", "perturb")  # how auvplan ensemble makes members (auvplan.ocean.ensemble)
PLAN_ON = ("forecast", "free")  # auvplan.steps.cycle: the ensemble a window's information tables come from
EDGES = ("auto", "east", "west", "north", "south")  # auvplan.env.scenario.scenario_for_box: where a new scenario's fleet enters
NATURES = ("identical", "fraternal")  # auvplan.ocean.synth: the truth is one more run of the forecast system, or a nature run it lacks


def imported(path: str):
    """The attribute that a ``"module:attribute"`` path names, its module imported (the registries' entries)."""
    import importlib

    module, _, attribute = path.partition(":")
    return getattr(importlib.import_module(module), attribute)
