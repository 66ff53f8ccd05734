"""Planning: geodesic distance fields (FMM), traversible grids, local steps, actions,
collisions and the stop rule. Plain arrays in, dataclasses out."""

from goal_core.planning.actions import (MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT,
                                        VelocityCommand, discrete_action, heading_error,
                                        velocity_command)
from goal_core.planning.collision import CollisionEvent, CollisionTracker, recovery_actions
from goal_core.planning.config import PlannerConfig
from goal_core.planning.fmm import coarse_geodesic_distance, geodesic_distance
from goal_core.planning.frontier import frontier_mask, frontier_targets, nearest_cell
from goal_core.planning.local import ShortTermGoal, short_term_goal
from goal_core.planning.field_cache import FieldMemo
from goal_core.planning.planner import (FieldPlan, PlanResult, distance_field, goal_region,
                                        plan_from_field, plan_step, plan_step_field)
from goal_core.planning.stop import should_stop
from goal_core.planning.traversible import TraversibleMap, dilate, traversible_map

__all__ = [
    'MOVE_FORWARD', 'STOP', 'TURN_LEFT', 'TURN_RIGHT', 'VelocityCommand', 'discrete_action',
    'heading_error', 'velocity_command', 'CollisionEvent', 'CollisionTracker',
    'recovery_actions', 'PlannerConfig', 'geodesic_distance', 'coarse_geodesic_distance',
    'frontier_mask', 'frontier_targets', 'nearest_cell', 'goal_region', 'plan_from_field',
    'ShortTermGoal', 'FieldMemo', 'FieldPlan', 'plan_step_field',
    'short_term_goal', 'PlanResult', 'distance_field', 'plan_step', 'should_stop',
    'TraversibleMap', 'dilate', 'traversible_map',
]
