"""Planner defaults (SemExp/PONI/GOAL FMM local planner), one dataclass.

YAML files and ROS parameters mirror these fields one to one (``goal_core.config``).
"""

from __future__ import annotations

from dataclasses import dataclass
from goal_core.embodiment import AgentConfig

_AGENT = AgentConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class PlannerConfig:
    """Local-planner settings. Distances in metres unless the name says cells.

    Attributes:
        agent_radius_m: obstacles are dilated by this so the agent's centre can plan as a point.
        inflation_margin_m: extra dilation on top of the radius (heading error, map error).
        obstacle_threshold: a map channel value above this counts as occupied.
        objects_are_obstacles: category cells block motion too (furniture is solid).
        unknown_is_free: plan through unknown cells (SemExp/PONI do; risky on a robot).
        goal_radius_m: a single-cell waypoint is dilated by this (SemExp: 10 cells).
        step_cells: the short-term goal lies this many cells along the descending field.
        clear_radius_cells: cells around the agent always count as traversible.
        visited_radius_cells: the agent's trail (cells its centre passed) is kept
            traversible with this radius; a wider trail reopened the inflation band at
            wall ends and the cells of a collision just behind the agent.
        crop_margin_cells: the FMM runs on the bounding box of known cells, agent and goal
            plus this margin (a speed-up; 0 disables cropping).
        turn_threshold_deg: turn when the short-term goal is more than this off the heading
            (the +-15 deg rule for 30 deg turns).
        stop_distance_m: the target's goal region is the traversible cells within this of
            an observed target cell (not across walls); keep it under the success distance.
        stop_tolerance_m: the stop rule fires within this of that region.
        collision_threshold_m: a forward step that moves less than this is a collision.
        collision_stamp_near_m / collision_stamp_far_m: blocked strip in front of the agent
            after a collision (distances along the heading from the agent centre).
        collision_width_max_cells: the strip widens 1 -> 3 -> 5 cells on repeated collisions.
        recovery_after_collisions: consecutive collisions before a recovery manoeuvre.
        max_linear_mps / max_angular_rps / angular_gain: wheeled-robot velocity command.
        heading_slowdown_deg: linear speed falls to 0 at this heading error.
    """

    agent_radius_m: float = _AGENT.radius_m
    inflation_margin_m: float = 0.05
    obstacle_threshold: float = 0.5
    objects_are_obstacles: bool = True
    unknown_is_free: bool = True
    goal_radius_m: float = 0.3
    step_cells: int = 5
    clear_radius_cells: int = 4
    visited_radius_cells: int = 1
    crop_margin_cells: int = 40
    turn_threshold_deg: float = 15.0
    stop_distance_m: float = 0.8
    stop_tolerance_m: float = 0.0
    collision_threshold_m: float = 0.1
    collision_stamp_near_m: float = 0.2
    collision_stamp_far_m: float = 0.3
    collision_width_max_cells: int = 5
    recovery_after_collisions: int = 4
    max_linear_mps: float = 0.3
    max_angular_rps: float = 1.0
    angular_gain: float = 1.5
    heading_slowdown_deg: float = 60.0

    def __post_init__(self):
        if self.agent_radius_m < 0 or self.goal_radius_m < 0:
            raise ValueError('agent_radius_m and goal_radius_m must be >= 0')
        if self.step_cells < 1:
            raise ValueError(f'step_cells must be >= 1, got {self.step_cells}')
        if not 0 < self.turn_threshold_deg < 180:
            raise ValueError(
                f'turn_threshold_deg must be in (0, 180), got {self.turn_threshold_deg}')
        if self.collision_stamp_far_m <= self.collision_stamp_near_m:
            raise ValueError('collision_stamp_far_m must exceed collision_stamp_near_m')
