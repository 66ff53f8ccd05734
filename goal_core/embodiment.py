"""The robot's body: camera and motion defaults (Habitat ObjectNav settings).

Shared by the world simulator, perception, planning, evaluation and the ROS nodes, so the
numbers live here once.
"""

from __future__ import annotations

from dataclasses import dataclass

from goal_core.geometry import CameraIntrinsics


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole RGB-D camera mounted on the agent, looking forward (no tilt by default)."""

    width: int = 640
    height: int = 480
    hfov_deg: float = 79.0
    height_m: float = 0.88
    tilt_deg: float = 0.0
    min_depth_m: float = 0.5
    max_depth_m: float = 5.0

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_hfov(self.width, self.height, self.hfov_deg)


@dataclass(frozen=True)
class AgentConfig:
    """Discrete-action agent (Habitat-like) and ObjectNav episode rules."""

    radius_m: float = 0.18
    forward_step_m: float = 0.25
    turn_angle_deg: float = 30.0
    max_steps: int = 500
    success_distance_m: float = 1.0


ACTIONS = ('stop', 'move_forward', 'turn_left', 'turn_right')
