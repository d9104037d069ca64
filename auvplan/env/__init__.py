"""The multi-AUV observation environment (numpy, on Gymnasium's conventions and spaces).

``FleetEnv`` is the vectorised environment; ``JointFleetEnv`` one environment as a
``gymnasium.Env`` of the fleet's joint action (registered as ``auvplan/Fleet-v0``); Gymnasium's
``VectorEnv`` and Stable-Baselines3's ``VecEnv`` over ``FleetEnv`` are :mod:`auvplan.env.vector`
and :mod:`auvplan.env.sb3`; the PettingZoo adapter is :mod:`auvplan.env.pettingzoo` (the optional
``marl`` extra); what their observations hold, :mod:`auvplan.env.views`.
"""

from auvplan.env.fleet import FleetEnv
from auvplan.env.gymnasium import JointFleetEnv
from auvplan.env.scenario import Scenario

__all__ = ["FleetEnv", "JointFleetEnv", "Scenario"]
