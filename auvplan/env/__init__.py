"""The multi-AUV observation environment (numpy only)."""

from auvplan.env.fleet import FleetEnv
from auvplan.env.scenario import Scenario

__all__ = ["FleetEnv", "Scenario"]
