"""Planners: one interface (``reset(env)``, ``act(env, obs) -> actions``) for every strategy.

``random`` (the paper's random sampling), ``lawnmower`` (a boustrophedon survey), ``greedy``
(myopic best immediate reward), ``info-greedy`` (sequential greedy on the ensemble's
value of information, ``r_info``) and ``learned`` (a trained checkpoint). Any planner works with
any scenario.
"""

from auvplan.planners.base import Planner, Rollout, rollout
from auvplan.planners.greedy import GreedyPlanner
from auvplan.planners.info_greedy import InfoGreedyPlanner
from auvplan.planners.lawnmower import LawnmowerPlanner
from auvplan.planners.random import RandomPlanner

BASELINES = {"random": RandomPlanner, "lawnmower": LawnmowerPlanner, "greedy": GreedyPlanner, "info-greedy": InfoGreedyPlanner}

__all__ = ["BASELINES", "GreedyPlanner", "InfoGreedyPlanner", "LawnmowerPlanner", "Planner", "RandomPlanner", "Rollout", "rollout"]
