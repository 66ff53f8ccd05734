"""Shared geometry types: pinhole intrinsics, planar and 3-D poses, frames.

Frames (REP 103/105): the world/map frame is x forward-ish, y left, z up. A planar pose
``Pose2D(x, y, yaw)`` has yaw measured from +x toward +y (counter-clockwise, radians).
The camera *optical* frame is z forward, x right, y down. ``T_map_camera`` matrices are
4x4 homogeneous transforms taking optical-frame points into the map frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Optical frame (z fwd, x right, y down) expressed in a body frame (x fwd, y left, z up).
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0],
                           [-1.0, 0.0, 0.0],
                           [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels for an image of ``width`` x ``height``."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self):
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f'image size must be positive, got {self.width}x{self.height}')
        if not (self.fx > 0 and self.fy > 0) or not all(
                math.isfinite(v) for v in (self.fx, self.fy, self.cx, self.cy)):
            raise ValueError(
                f'focal lengths must be finite and positive, got fx={self.fx} fy={self.fy}')

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> 'CameraIntrinsics':
        """Square pixels, principal point at the image centre (Habitat convention)."""
        f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """3x3 K matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Pose2D:
    """Planar pose in the map frame: metres and radians (yaw CCW from +x)."""

    x: float
    y: float
    yaw: float

    def matrix(self, z: float = 0.0) -> np.ndarray:
        """4x4 body->map transform with the body at height ``z``."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        t = np.eye(4)
        t[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        t[:3, 3] = [self.x, self.y, z]
        return t


def camera_pose_from_base(base: Pose2D, camera_height_m: float,
                          camera_tilt_rad: float = 0.0) -> np.ndarray:
    """4x4 ``T_map_optical`` for a forward-looking camera on a planar base.

    ``camera_tilt_rad`` > 0 tilts the camera down.
    """
    c, s = math.cos(camera_tilt_rad), math.sin(camera_tilt_rad)
    tilt = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # pitch about body y
    t_base_cam = np.eye(4)
    t_base_cam[:3, :3] = tilt @ R_BODY_OPTICAL
    t_base_cam[2, 3] = camera_height_m
    return base.matrix() @ t_base_cam


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


def yaw_to_quaternion(yaw: float):
    """(x, y, z, w) quaternion of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw (about +z) of a quaternion (x, y, z, w); any non-zero norm (the form below does
    not depend on the scale, so a quaternion of norm 1.01 still gives its true yaw)."""
    return math.atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z)


def quaternion_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation matrix of a (normalised) quaternion."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not n > 0 or not math.isfinite(n):
        raise ValueError(f'invalid quaternion ({x}, {y}, {z}, {w})')
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
