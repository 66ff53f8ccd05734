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
from goal_core.maps import OBSTACLE_CHANNEL, SemanticMap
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
    blocking = truth.data[OBSTACLE_CHANNEL] > 0.5
    if heights_m is not None:
        blocking &= heights_m >= cfg.occluder_min_top_m
    occupied = truth.data[OBSTACLE_CHANNEL:].max(axis=0) > 0.5
    hit = blocking[rows, cols] & inside
    # Cells up to and including the first blocking one (per ray) are visible.
    before_hit = np.cumsum(hit, axis=1) - hit == 0
    seen = before_hit & inside
    near = dists[None] < cfg.floor_min_m
    seen_occ = seen & occupied[rows, cols]
    seen_floor = seen & ~near
    out = np.zeros_like(truth.data)
    for mask in (seen_floor, seen_occ):
        r, c = rows[mask], cols[mask]
        out[:, r, c] = truth.data[:, r, c]
    return SemanticMap(out, geo, truth.categories)
