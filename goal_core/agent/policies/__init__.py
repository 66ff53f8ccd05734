"""Waypoint policies behind one interface (``base.WaypointPolicy``)."""

from goal_core.agent.policies.base import PolicyContext, Proposal, WaypointPolicy
from goal_core.agent.policies.frontier import FrontierPolicy, RandomPolicy
from goal_core.agent.policies.imagination import ImaginationPolicy
from goal_core.agent.policies.oracle import OracleImaginer

__all__ = ['PolicyContext', 'Proposal', 'WaypointPolicy', 'FrontierPolicy', 'RandomPolicy',
           'ImaginationPolicy', 'OracleImaginer']
