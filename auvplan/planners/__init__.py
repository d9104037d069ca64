"""Planners: one interface (``reset(env)``, ``act(env, obs) -> actions``) for every strategy.

``random`` (the paper's random sampling), ``lawnmower`` (a boustrophedon survey), ``greedy``
(myopic best immediate reward), ``info-greedy`` (sequential greedy on the ensemble's
value of information, ``r_info``) and ``learned`` (a trained checkpoint). Any planner works with
any scenario.
"""

from pathlib import Path

from auvplan.errors import ConfigError
from auvplan.planners.base import Planner, Rollout, rollout
from auvplan.planners.greedy import GreedyPlanner
from auvplan.planners.info_greedy import InfoGreedyPlanner
from auvplan.planners.info_rollout import InfoRolloutPlanner
from auvplan.planners.lawnmower import LawnmowerPlanner
from auvplan.planners.random import RandomPlanner

BASELINES = {"random": RandomPlanner, "lawnmower": LawnmowerPlanner, "greedy": GreedyPlanner, "info-greedy": InfoGreedyPlanner,
             "info-rollout": InfoRolloutPlanner}



def make_planner(name: str | None, checkpoint: Path | None, env, seed: int, device: str = "cpu") -> Planner:
    """The learned planner of ``checkpoint`` (a run folder or a ``.pt`` file), else the baseline called ``name``."""
    if checkpoint is not None:
        from auvplan.agents.trainer import resolve_device  # imports torch only when needed
        from auvplan.planners.learned import LearnedPlanner

        return LearnedPlanner(checkpoint, env, resolve_device(device))
    return baseline(name)(seed=seed)


def baseline(name: str | None) -> type:
    """The class of the baseline planner called ``name`` in :data:`BASELINES`, or a :class:`ConfigError`."""
    if name not in BASELINES:
        raise ConfigError(f"planner: unknown planner '{name}' (known: {', '.join(BASELINES)})")
    return BASELINES[name]


__all__ = ["BASELINES", "GreedyPlanner", "InfoGreedyPlanner", "LawnmowerPlanner", "Planner", "RandomPlanner", "Rollout", "baseline",
           "make_planner", "InfoRolloutPlanner",
           "rollout"]
