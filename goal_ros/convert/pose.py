"""Poses: geometry_msgs Pose/PoseStamped, nav_msgs Odometry and Path <-> 4x4 / Pose2D."""

from __future__ import annotations

import math
from typing import Iterable, Sequence

import numpy as np
from geometry_msgs.msg import Pose, PoseStamped
from nav_msgs.msg import Odometry, Path

from goal_core.geometry import (Pose2D, quaternion_to_matrix, quaternion_to_yaw,
                                yaw_to_quaternion)
from goal_ros.convert.errors import PoseError
from goal_ros.convert.stamps import make_header


def matrix_to_quaternion(r: np.ndarray):
    """(x, y, z, w) of a 3x3 rotation matrix (Shepperd's method)."""
    r = np.asarray(r, dtype=np.float64)
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4)
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = math.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k]) * 2
    q = [0.0, 0.0, 0.0, 0.0]
    q[i] = s / 4
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    q[3] = (r[k, j] - r[j, k]) / s
    return tuple(q)


def _finite(values, what):
    if not all(math.isfinite(v) for v in values):
        raise PoseError(f'{what} is not finite: {list(values)}')


def pose_to_matrix(pose: Pose) -> np.ndarray:
    """4x4 transform of a geometry_msgs/Pose."""
    p, q = pose.position, pose.orientation
    _finite((p.x, p.y, p.z, q.x, q.y, q.z, q.w), 'pose')
    try:
        rot = quaternion_to_matrix(q.x, q.y, q.z, q.w)
    except ValueError as exc:
        raise PoseError(str(exc)) from None
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = (p.x, p.y, p.z)
    return t


def matrix_to_pose(t: np.ndarray) -> Pose:
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (4, 4) or not np.isfinite(t).all():
        raise PoseError(f'expected a finite 4x4 transform, got shape {t.shape}')
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in t[:3, 3])
    q = matrix_to_quaternion(t[:3, :3])
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    return pose


def pose2d_to_pose(p: Pose2D) -> Pose:
    pose = Pose()
    pose.position.x, pose.position.y = float(p.x), float(p.y)
    q = yaw_to_quaternion(p.yaw)
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    return pose


def pose_to_pose2d(pose: Pose) -> Pose2D:
    p, q = pose.position, pose.orientation
    _finite((p.x, p.y, q.x, q.y, q.z, q.w), 'pose')
    if q.x == q.y == q.z == q.w == 0:
        raise PoseError('pose orientation is the zero quaternion')
    return Pose2D(float(p.x), float(p.y), quaternion_to_yaw(q.x, q.y, q.z, q.w))


def pose2d_to_pose_stamped(p: Pose2D, frame_id: str = 'map', stamp=None) -> PoseStamped:
    return PoseStamped(header=make_header(frame_id, stamp), pose=pose2d_to_pose(p))


def pose2d_to_odometry(p: Pose2D, frame_id: str = 'odom', child_frame_id: str = 'base_link',
                       stamp=None) -> Odometry:
    msg = Odometry(header=make_header(frame_id, stamp), child_frame_id=child_frame_id)
    msg.pose.pose = pose2d_to_pose(p)
    return msg


def odometry_to_pose2d(msg: Odometry) -> Pose2D:
    return pose_to_pose2d(msg.pose.pose)


def path_headings(pts: np.ndarray) -> np.ndarray:
    """(N,) yaw (rad) of an (N, 2) path: each point heads toward the next; a point equal
    to its successor, and the last point, keep the heading before them (0 before any move)."""
    n = len(pts)
    yaw = np.zeros(n)
    if n < 2:
        return yaw
    step = np.diff(pts, axis=0)
    moved = (step != 0).any(axis=1)                         # (N-1,)
    seg = np.arctan2(step[:, 1], step[:, 0])
    idx = np.where(moved, np.arange(n - 1), -1)
    last = np.maximum.accumulate(idx)                       # newest move at or before i
    yaw[:-1] = np.where(last >= 0, seg[np.maximum(last, 0)], 0.0)
    yaw[-1] = yaw[-2]
    return yaw


def xy_to_path(xy: Sequence[Sequence[float]], frame_id: str = 'map', stamp=None) -> Path:
    """(N, 2) metres -> Path; each pose heads toward the next (``path_headings``). The
    poses share the path's header. Built field by field (~10 us a pose): the planner
    publishes a path of ~75 poses with every action."""
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(pts).all():
        raise PoseError('path contains NaN or inf')
    header = make_header(frame_id, stamp)
    half = path_headings(pts) / 2.0
    rows = np.column_stack([pts, np.sin(half), np.cos(half)]).tolist()
    poses = []
    for x, y, qz, qw in rows:
        msg = PoseStamped()
        msg.header = header
        position, orientation = msg.pose.position, msg.pose.orientation
        position.x, position.y = x, y
        orientation.z, orientation.w = qz, qw
        poses.append(msg)
    path = Path(header=header)
    path.poses = poses
    return path


def path_to_xy(msg: Path) -> np.ndarray:
    """(N, 2) float64 metres of a Path's positions."""
    xy = np.array([(p.pose.position.x, p.pose.position.y) for p in msg.poses],
                  dtype=np.float64).reshape(-1, 2)
    if not np.isfinite(xy).all():
        raise PoseError('path contains NaN or inf')
    return xy


def path_to_pose2d(msg: Path) -> Iterable[Pose2D]:
    return [pose_to_pose2d(p.pose) for p in msg.poses]
