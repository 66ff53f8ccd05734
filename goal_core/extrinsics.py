"""Camera mount on the robot base: a full 6-DoF ``base_link -> camera_link`` transform
(REP 103 body axes: x forward, y left, z up) followed by the fixed rotation to the optical
frame (z forward, x right, y down), as a RealSense's ``camera_link`` ->
``camera_color_optical_frame``.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from goal_core.geometry import R_BODY_OPTICAL


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """3x3 rotation of fixed-axis roll (x), pitch (y), yaw (z) in radians: R = Rz Ry Rx
    (the URDF / tf2 convention). Positive pitch points the x axis down."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def base_to_optical(xyz_m: Sequence[float], rpy_deg: Sequence[float]) -> np.ndarray:
    """4x4 ``T_base_optical`` of a camera whose ``camera_link`` sits at ``xyz_m`` in
    base_link with orientation ``rpy_deg`` (roll, pitch, yaw in degrees; pitch > 0 looks
    down). ``ValueError`` unless both have three finite numbers."""
    xyz = np.asarray(xyz_m, np.float64).reshape(-1)
    rpy = np.asarray(rpy_deg, np.float64).reshape(-1)
    if xyz.shape != (3,) or rpy.shape != (3,):
        raise ValueError(f'camera mount needs xyz (3) and rpy (3), got {xyz.tolist()} and '
                         f'{rpy.tolist()}')
    if not (np.isfinite(xyz).all() and np.isfinite(rpy).all()):
        raise ValueError(f'camera mount is not finite: xyz {xyz.tolist()}, rpy {rpy.tolist()}')
    t = np.eye(4)
    t[:3, :3] = rpy_to_matrix(*np.radians(rpy)) @ R_BODY_OPTICAL
    t[:3, 3] = xyz
    return t
