"""The multi-AUV observation environment (numpy, on Gymnasium's conventions and spaces).

``FleetEnv`` is the vectorised environment; ``JointFleetEnv`` one environment as a
``gymnasium.Env`` of the fleet's joint action; the PettingZoo adapter is
:mod:`auvplan.env.pettingzoo` (the optional ``marl`` extra).
"""

from auvplan.env.fleet import FleetEnv
from auvplan.env.gymnasium import JointFleetEnv
from auvplan.env.scenario import Scenario

__all__ = ["FleetEnv", "JointFleetEnv", "Scenario"]
