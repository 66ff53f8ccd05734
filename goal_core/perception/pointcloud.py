"""RGB-D frames -> coloured points in the map frame -> a bounded voxel map.

Depth encodings (the two ROS ``sensor_msgs/Image`` depth formats):

* ``'mm'``: 16UC1 millimetres, 0 = invalid;
* ``'m'``: 32FC1 metres, NaN / +-inf / 0 = invalid.

Pixels are back-projected with pinhole intrinsics into the camera *optical* frame
(z forward, x right, y down) and moved into the map frame with the 4x4 ``T_map_optical``.
Numpy only (no torch), so ROS nodes and tools can import it cheaply.
"""

from __future__ import annotations

import functools
import logging
import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from goal_core.geometry import CameraIntrinsics
from goal_core.perception.config import MappingConfig
from goal_core.perception.voxel_map import VoxelHashMap, VoxelRangeError

logger = logging.getLogger(__name__)

DEPTH_UNITS = ('mm', 'm')


class PerceptionInputError(ValueError):
    """An RGB-D input that cannot be used as given (shape, dtype, intrinsics)."""


@dataclass(frozen=True)
class PointBatch:
    """Points of one frame. ``points`` (N,3) float32 metres, ``colors`` (N,3) uint8,
    ``pixels`` (N,2) int (row, col) of each point in the full-resolution image."""

    points: np.ndarray
    colors: np.ndarray
    pixels: np.ndarray


@dataclass(frozen=True)
class IntegrationResult:
    """Outcome of ``PointCloudMapper.integrate``.

    ``n_points_added``: valid points merged this frame (0 when skipped);
    ``n_new_voxels``: voxels created; ``skipped_reason``: why the frame was skipped, or None.
    """

    n_points_added: int
    n_new_voxels: int = 0
    skipped_reason: Optional[str] = None

    @property
    def skipped(self) -> bool:
        return self.skipped_reason is not None


def depth_to_metres(depth: np.ndarray, unit: str) -> np.ndarray:
    """Decode a depth image to float32 metres with NaN where invalid."""
    if unit not in DEPTH_UNITS:
        raise PerceptionInputError(f'depth unit must be one of {DEPTH_UNITS}, got {unit!r}')
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise PerceptionInputError(f'depth must be (H, W), got shape {depth.shape}')
    if unit == 'mm':
        if not np.issubdtype(depth.dtype, np.integer):
            raise PerceptionInputError(f"unit 'mm' expects an integer (16UC1) image, got {depth.dtype}")
        out = depth.astype(np.float32) * 1e-3
        out[depth <= 0] = np.nan
        return out
    if not np.issubdtype(depth.dtype, np.floating):
        raise PerceptionInputError(f"unit 'm' expects a float (32FC1) image, got {depth.dtype}")
    out = depth.astype(np.float32, copy=True)
    out[~np.isfinite(out) | (out <= 0)] = np.nan
    return out


def check_intrinsics(intrinsics: CameraIntrinsics, shape: Tuple[int, int]) -> None:
    """Raise ``PerceptionInputError`` unless ``intrinsics`` are usable for an image of ``shape``."""
    vals = (intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy)
    if not all(math.isfinite(v) for v in vals) or intrinsics.fx <= 0 or intrinsics.fy <= 0:
        raise PerceptionInputError(f'intrinsics must be finite with positive focal lengths: {intrinsics}')
    if (intrinsics.height, intrinsics.width) != tuple(shape):
        raise PerceptionInputError(
            f'image is {shape[1]}x{shape[0]} but the intrinsics are for '
            f'{intrinsics.width}x{intrinsics.height}')


def check_pose(T: np.ndarray) -> Optional[str]:
    """None if ``T`` is a finite rigid 4x4 transform, else the reason it is not."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        return f'pose must be 4x4, got {T.shape}'
    if not np.all(np.isfinite(T)):
        return 'pose has non-finite entries'
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-3 or abs(np.linalg.det(R) - 1) > 1e-3:
        return 'pose rotation is not orthonormal'
    if np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9:
        return 'pose last row is not [0 0 0 1]'
    return None


@functools.lru_cache(maxsize=8)
def _ray_grid(intrinsics: CameraIntrinsics, stride: int):
    """Pixel rows, cols and the optical-frame ray slopes (x/z, y/z) of a strided grid."""
    rows = np.arange(stride // 2, intrinsics.height, stride)
    cols = np.arange(stride // 2, intrinsics.width, stride)
    rx = ((cols - intrinsics.cx) / intrinsics.fx).astype(np.float32)
    ry = ((rows - intrinsics.cy) / intrinsics.fy).astype(np.float32)
    return rows, cols, rx, ry


def backproject(depth_m: np.ndarray, intrinsics: CameraIntrinsics, T_map_optical: np.ndarray,
                rgb: Optional[np.ndarray] = None, min_depth_m: float = 0.0,
                max_depth_m: float = float('inf'), pixel_stride: int = 1) -> PointBatch:
    """Valid pixels of a metric depth image (NaN = invalid) -> map-frame points.

    Keeps pixels ``(s//2 + s*i, s//2 + s*j)`` for stride ``s`` with depth in
    ``[min_depth_m, max_depth_m]``.
    """
    check_intrinsics(intrinsics, depth_m.shape)
    s = int(pixel_stride)
    rows, cols, rx, ry = _ray_grid(intrinsics, s)
    d = depth_m[s // 2::s, s // 2::s] if s > 1 else depth_m
    with np.errstate(invalid='ignore'):
        valid = (d >= min_depth_m) & (d <= max_depth_m)   # False for NaN
    vi, vj = np.nonzero(valid)
    z = d[vi, vj].astype(np.float32)
    T = np.asarray(T_map_optical, dtype=np.float64)
    R = T[:3, :3].astype(np.float32)
    local = np.empty((len(z), 3), np.float32)
    np.multiply(rx[vj], z, out=local[:, 0])
    np.multiply(ry[vi], z, out=local[:, 1])
    local[:, 2] = z
    pts = local @ R.T
    pts += T[:3, 3].astype(np.float32)
    v, u = rows[vi], cols[vj]
    if rgb is None:
        colors = np.full((len(pts), 3), 128, dtype=np.uint8)
    else:
        colors = np.asarray(rgb)[v, u].astype(np.uint8, copy=False)
    return PointBatch(pts, colors, np.stack([v, u], 1))


def _rotation_angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


class PointCloudMapper:
    """Accumulates RGB-D frames into a bounded voxel map (see ``voxel_map``)."""

    def __init__(self, cfg: MappingConfig = MappingConfig(), n_prob_classes: int = 0):
        """``n_prob_classes`` > 0 keeps fused per-voxel class probabilities (a learned
        segmenter's, see ``incremental``)."""
        self.cfg = cfg
        self.voxels = VoxelHashMap(cfg.voxel_size_m, cfg.max_voxels, cfg.evict_fraction,
                                   cfg.mean_window, cfg.n_label_classes, n_prob_classes)
        self.frame_index = 0
        self._last_pose: Optional[np.ndarray] = None
        self._jump_candidate: Optional[np.ndarray] = None
        self._jump_count = 0

    def __len__(self) -> int:
        return self.voxels.n

    def reset(self) -> None:
        self.voxels.clear()
        self.frame_index = 0
        self._last_pose = None
        self._jump_candidate, self._jump_count = None, 0

    def _pose_jump(self, T: np.ndarray) -> Optional[str]:
        """Reason to skip for a pose too far from the last integrated one, else None."""
        if self._last_pose is None:
            return None
        if self._is_jump(self._last_pose, T) is None:
            self._jump_candidate, self._jump_count = None, 0
            return None
        reason = self._is_jump(self._last_pose, T)
        if self._jump_candidate is not None and self._is_jump(self._jump_candidate, T) is None:
            self._jump_count += 1
        else:
            self._jump_count = 1
        self._jump_candidate = T
        if self._jump_count >= self.cfg.pose_jump_accept_after:
            logger.warning('accepting a new pose after %d consistent jumped frames (%s)',
                           self._jump_count, reason)
            self._jump_candidate, self._jump_count = None, 0
            return None
        return reason

    def _is_jump(self, Ta: np.ndarray, Tb: np.ndarray) -> Optional[str]:
        cfg = self.cfg
        dist = float(np.linalg.norm(Tb[:3, 3] - Ta[:3, 3]))
        if cfg.max_pose_jump_m > 0 and dist > cfg.max_pose_jump_m:
            return f'pose jump of {dist:.2f} m > {cfg.max_pose_jump_m} m'
        ang = _rotation_angle_deg(Ta[:3, :3], Tb[:3, :3])
        if cfg.max_pose_jump_deg > 0 and ang > cfg.max_pose_jump_deg:
            return f'pose jump of {ang:.1f} deg > {cfg.max_pose_jump_deg} deg'
        return None

    def integrate(self, rgb: Optional[np.ndarray], depth: np.ndarray,
                  intrinsics: CameraIntrinsics, T_map_optical: np.ndarray,
                  depth_unit: str = 'm', labels: Optional[np.ndarray] = None) -> IntegrationResult:
        """Merge one frame. ``rgb`` (H,W,3) uint8 or None; ``depth`` (H,W) in ``depth_unit``;
        ``labels`` (H,W) int per-pixel labels (only kept when ``n_label_classes`` > 0).

        Raises ``PerceptionInputError`` for inputs that are wrong by construction (shapes,
        dtypes, intrinsics); returns a skipped result (with the reason logged) for data
        that is merely unusable this frame (bad pose, pose jump, no valid depth).
        """
        depth_m = depth_to_metres(depth, depth_unit)
        check_intrinsics(intrinsics, depth_m.shape)
        if rgb is not None and np.asarray(rgb).shape != depth_m.shape + (3,):
            raise PerceptionInputError(f'rgb shape {np.asarray(rgb).shape} does not match depth '
                                       f'{depth_m.shape} (expected (H, W, 3))')
        if labels is not None and np.asarray(labels).shape != depth_m.shape:
            raise PerceptionInputError(f'labels shape {np.asarray(labels).shape} does not match '
                                       f'depth {depth_m.shape}')
        T = np.asarray(T_map_optical, dtype=np.float64)
        reason = check_pose(T) or self._pose_jump(T)
        if reason is None:
            batch = self._points(depth_m, intrinsics, T, rgb)
            if len(batch.points) == 0:
                reason = 'no valid depth in range'
        if reason is not None:       # the caller has the reason (``skipped``) to report
            logger.debug('frame skipped after %d integrated: %s', self.frame_index, reason)
            return IntegrationResult(0, 0, reason)
        lab = None if labels is None else np.asarray(labels)[batch.pixels[:, 0], batch.pixels[:, 1]]
        try:   # merge validates everything before it touches the map
            stats = self.voxels.merge(batch.points.astype(np.float64),
                                      batch.colors.astype(np.float64), self.frame_index, lab)
        except VoxelRangeError as exc:
            logger.debug('frame skipped after %d integrated: %s', self.frame_index, exc)
            return IntegrationResult(0, 0, str(exc))
        self._last_pose = T
        self.frame_index += 1
        return IntegrationResult(len(batch.points), stats.n_new_voxels, None)

    def _points(self, depth_m, intrinsics, T, rgb) -> PointBatch:
        cfg = self.cfg
        batch = backproject(depth_m, intrinsics, T, rgb, cfg.min_depth_m, cfg.max_depth_m,
                            cfg.pixel_stride)
        z = batch.points[:, 2]
        keep = (z >= cfg.min_height_m) & (z <= cfg.max_height_m)
        if keep.all():
            return batch
        return PointBatch(batch.points[keep], batch.colors[keep], batch.pixels[keep])

    def cloud(self) -> Tuple[np.ndarray, np.ndarray]:
        """(points (N,3) float32 metres = per-voxel mean position, colors (N,3) uint8)."""
        n = self.voxels.n
        return (self.voxels.xyz[:n].copy(),
                np.clip(np.rint(self.voxels.rgb[:n]), 0, 255).astype(np.uint8))

    def voxel_keys(self) -> np.ndarray:
        """(N,) int64 voxel keys in ``cloud()`` order."""
        return self.voxels.keys[:self.voxels.n].copy()
