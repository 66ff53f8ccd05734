"""2-D visibility on the true map: what a forward camera would reveal, without rendering.

A fast stand-in for rendering + projection (the ``gt2d`` observation mode and the tests):
rays fan out over the camera's horizontal field of view from the agent's cell and stop
at the first occluding cell; every cell a ray passes is copied from the true map. Floor
closer than ``floor_min_m`` stays unknown, as for a camera that cannot see its feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from goal_core.geometry import Pose2D
from goal_core.maps import OBSTACLE_CHANNEL, MapGeometry, SemanticMap
from goal_core.embodiment import CameraConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class VisibilityConfig:
    hfov_deg: float = _CAMERA.hfov_deg
    range_m: float = _CAMERA.max_depth_m
    floor_min_m: float = 1.4
    ray_spacing_deg: float = 0.25
    step_cells: float = 0.5
    occluder_min_top_m: float = _CAMERA.height_m


def visible_evidence(truth: SemanticMap, pose: Pose2D,
                     cfg: VisibilityConfig = VisibilityConfig(),
                     heights_m: np.ndarray = None) -> SemanticMap:
    """A map on ``truth``'s grid holding only the cells seen from ``pose``.

    With ``heights_m`` ((H, W) top of the obstacle per cell), only obstacles at least
    ``cfg.occluder_min_top_m`` tall block the view: the camera sees over low furniture.
    """
    rows, cols, seen_floor, seen_occ = _cast(truth, pose, cfg, heights_m)
    out = np.zeros_like(truth.data)
    for mask in (seen_floor, seen_occ):
        r, c = rows[mask], cols[mask]
        out[:, r, c] = truth.data[:, r, c]
    return SemanticMap(out, truth.geometry, truth.categories)


def visible_window(truth: SemanticMap, pose: Pose2D, cfg: VisibilityConfig = VisibilityConfig(),
                   heights_m: np.ndarray = None) -> SemanticMap:
    """``visible_evidence`` on the smallest window of ``truth``'s grid holding every seen
    cell (its geometry is aligned to ``truth``'s cells): cheap to make and to fuse."""
    rows, cols, seen_floor, seen_occ = _cast(truth, pose, cfg, heights_m)
    seen = seen_floor | seen_occ
    geo = truth.geometry
    if not seen.any():
        r0 = c0 = 0
        h = w = 1
    else:
        r0, r1 = int(rows[seen].min()), int(rows[seen].max()) + 1
        c0, c1 = int(cols[seen].min()), int(cols[seen].max()) + 1
        h, w = r1 - r0, c1 - c0
    wgeo = MapGeometry(h, w, (geo.origin_xy_m[0] + c0 * geo.resolution_m,
                              geo.origin_xy_m[1] + r0 * geo.resolution_m), geo.resolution_m)
    hit = np.zeros((h, w), bool)
    hit[rows[seen] - r0, cols[seen] - c0] = True
    out = np.zeros((truth.data.shape[0], h, w), np.float32)
    out[:, hit] = truth.data[:, r0:r0 + h, c0:c0 + w][:, hit]
    return SemanticMap(out, wgeo, truth.categories)


def target_visible(truth: SemanticMap, target: str, pose: Pose2D,
                   cfg: VisibilityConfig = VisibilityConfig(), heights_m: np.ndarray = None,
                   min_cells: int = 1) -> bool:
    """Whether at least ``min_cells`` cells of ``target`` are in view from ``pose``."""
    rows, cols, _, seen_occ = _cast(truth, pose, cfg, heights_m)
    ch = truth.category(target)
    r, c = rows[seen_occ], cols[seen_occ]
    hit = ch[r, c] > 0.5
    if not hit.any():
        return False
    cells = np.unique(r[hit] * truth.geometry.width + c[hit])
    return cells.size >= min_cells


_MASKS: list = []  # [(data, heights, min_top, blocking, occupied)]: the last truth used


def _masks(truth: SemanticMap, heights_m, min_top: float):
    """(blocking, occupied) (H, W) bool masks of ``truth``, cached for the last map (the
    cache holds the arrays themselves, so a freed array's id can never be mistaken)."""
    for data, heights, top, blocking, occupied in _MASKS:
        if data is truth.data and heights is heights_m and top == min_top:
            return blocking, occupied
    blocking = truth.data[OBSTACLE_CHANNEL] > 0.5
    if heights_m is not None:
        blocking &= heights_m >= min_top
    occupied = truth.data[OBSTACLE_CHANNEL:].max(axis=0) > 0.5
    _MASKS[:] = [(truth.data, heights_m, min_top, blocking, occupied)]
    return blocking, occupied


def _cast(truth: SemanticMap, pose: Pose2D, cfg: VisibilityConfig, heights_m):
    """Ray samples (rows, cols) and the masks of seen floor / seen occupied samples."""
    geo = truth.geometry
    res = geo.resolution_m
    n_rays = max(2, int(math.ceil(cfg.hfov_deg / cfg.ray_spacing_deg)) + 1)
    angles = pose.yaw + np.radians(np.linspace(-cfg.hfov_deg / 2, cfg.hfov_deg / 2, n_rays))
    dists = np.arange(0.0, cfg.range_m, cfg.step_cells * res)
    xs = pose.x + np.cos(angles)[:, None] * dists[None]
    ys = pose.y + np.sin(angles)[:, None] * dists[None]
    rows, cols = geo.world_to_cell(xs, ys)
    inside = geo.contains(rows, cols)
    rows, cols = np.where(inside, rows, 0), np.where(inside, cols, 0)
    blocking, occupied = _masks(truth, heights_m, cfg.occluder_min_top_m)
    hit = blocking[rows, cols] & inside
    # Cells up to and including the first blocking one (per ray) are visible.
    before_hit = np.cumsum(hit, axis=1) - hit == 0
    seen = before_hit & inside
    near = dists[None] < cfg.floor_min_m
    seen_occ = seen & occupied[rows, cols]
    seen_floor = seen & ~near
    return rows, cols, seen_floor, seen_occ
