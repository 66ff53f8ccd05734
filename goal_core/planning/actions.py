"""From a short-term goal to a motion: discrete Habitat actions or a (v, omega) command."""

from __future__ import annotations

import math
from dataclasses import dataclass

from goal_core.geometry import wrap_angle
from goal_core.planning.config import PlannerConfig

MOVE_FORWARD = 'move_forward'
TURN_LEFT = 'turn_left'     # counter-clockwise: yaw increases
TURN_RIGHT = 'turn_right'
STOP = 'stop'


@dataclass(frozen=True)
class VelocityCommand:
    """A wheeled-robot command (geometry_msgs/Twist: linear.x, angular.z)."""

    linear_mps: float
    angular_rps: float


def heading_error(agent_x: float, agent_y: float, agent_yaw: float,
                  target_x: float, target_y: float) -> float:
    """Signed angle (rad, (-pi, pi]) from the heading to the target; > 0 = target on the left."""
    bearing = math.atan2(target_y - agent_y, target_x - agent_x)
    return wrap_angle(bearing - agent_yaw)


def discrete_action(error_rad: float, cfg: PlannerConfig = PlannerConfig()) -> str:
    """The +-15 deg rule: turn toward the goal until it is within the threshold, then go forward."""
    thr = math.radians(cfg.turn_threshold_deg)
    if error_rad > thr:
        return TURN_LEFT
    if error_rad < -thr:
        return TURN_RIGHT
    return MOVE_FORWARD


def velocity_command(error_rad: float, distance_m: float,
                     cfg: PlannerConfig = PlannerConfig()) -> VelocityCommand:
    """Proportional turn rate; forward speed falls off with heading error and near the goal."""
    omega = max(-cfg.max_angular_rps, min(cfg.max_angular_rps, cfg.angular_gain * error_rad))
    slow = math.radians(cfg.heading_slowdown_deg)
    heading_factor = max(0.0, 1.0 - abs(error_rad) / slow)
    distance_factor = min(1.0, max(0.0, distance_m) / 0.5) if math.isfinite(distance_m) else 0.0
    return VelocityCommand(cfg.max_linear_mps * heading_factor * distance_factor, omega)
