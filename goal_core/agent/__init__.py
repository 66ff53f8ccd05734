"""The ObjectNav agent: map -> (imagine) -> choose a waypoint -> plan -> act.

``ObjectNavAgent(policy, mapper).step(observation) -> action``. Waypoint policies share
one interface (``policies.base.WaypointPolicy``) and are built by name with
``factory.build_policy``: goal, goal_no_llm, independent_coupling (the same imagination
policy with other weights), prior_only, frontier, random and oracle.
"""

from goal_core.agent.agent import AgentStats, ObjectNavAgent
from goal_core.agent.config import GoalUpdateConfig, ObjectNavConfig, PolicyConfig
from goal_core.agent.factory import POLICIES, build_agent, build_mapper, build_policy
from goal_core.agent.goal_rule import GoalUpdateRule, UpdateDecision
from goal_core.agent.observation import EvidenceMapper, MapUpdate, Mapper, Observation

__all__ = ['AgentStats', 'ObjectNavAgent', 'GoalUpdateConfig', 'ObjectNavConfig', 'PolicyConfig',
           'POLICIES', 'build_agent', 'build_mapper', 'build_policy', 'GoalUpdateRule',
           'UpdateDecision', 'EvidenceMapper', 'MapUpdate', 'Mapper', 'Observation']
