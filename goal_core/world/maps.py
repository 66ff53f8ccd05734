"""Ground-truth top-down maps of a scene, in the project's map convention.

Rules (documented in docs/world.md):

* Geometry: 5 cm cells covering the footprint plus ``MapConfig.margin_m`` on every side;
  origin at ``(-margin, -margin)``.
* A cell belongs to a box when the cell *centre* lies inside (or on the edge of) the box's
  yawed footprint -- exact point-in-polygon, no anti-aliasing.
* Obstacle channel = walls (with door openings cut) + every object whose bottom is below
  ``obstacle_max_bottom_m`` and whose category is not in ``non_obstacle_categories``
  (wall-mounted pictures). Free channel = floor inside rooms minus obstacles.
* Category channels: every object marks its own category on its footprint whatever its
  height (a cushion marks ``cushion`` on top of its sofa's ``sofa`` cells).
* Object extents below one cell are widened to one cell, so thin objects (a 4 cm picture)
  always cover at least one row of cells.
* ``instances``: the id of the object whose top is highest in that cell (what a top-down
  view shows), -1 elsewhere. ``navigable``: free cells whose every non-free neighbour is
  farther than the agent radius (distance between cell centres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Optional

import numpy as np
from scipy import ndimage

from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.world.config import MapConfig
from goal_core.world.scene import ObjectInstance, Scene


@dataclass
class GroundTruthMap:
    """Full semantic map of a scene plus per-cell ids.

    Attributes:
        semantic: (C, H, W) binary ``SemanticMap``.
        instances: (H, W) int32 object id of the top-most object, -1 none.
        navigable: (H, W) bool, free eroded by the agent radius.
        rooms: (H, W) int16 room id of floor cells (walls and doors included), -1 outside.
        heights_m: (H, W) float32 top of the highest obstacle in the cell (0 where none).
    """

    semantic: SemanticMap
    instances: np.ndarray
    navigable: np.ndarray
    rooms: np.ndarray
    heights_m: np.ndarray

    @property
    def geometry(self) -> MapGeometry:
        return self.semantic.geometry


def map_geometry(scene: Scene, cfg: MapConfig = None) -> MapGeometry:
    """The grid that covers ``scene`` plus the margin."""
    cfg = cfg or MapConfig()
    res, m = cfg.resolution_m, cfg.margin_m
    width = int(math.ceil((scene.width_m + 2 * m) / res - 1e-6))
    height = int(math.ceil((scene.depth_m + 2 * m) / res - 1e-6))
    return MapGeometry(height, width, (-m, -m), res)


def polygon_window(corners: np.ndarray, geometry: MapGeometry):
    """Cells whose centre lies inside (or on the edge of) convex polygon ``corners``.

    ``corners``: (N, 2) world (x, y) metres, counter-clockwise. Returns
    ``(rows: slice, cols: slice, inside: (h, w) bool)`` over the polygon's bounding window,
    or ``None`` when the window misses the grid.
    """
    corners = np.asarray(corners, dtype=np.float64)
    ox, oy = geometry.origin_xy_m
    res = geometry.resolution_m
    c0 = max(int(math.floor((corners[:, 0].min() - ox) / res)), 0)
    r0 = max(int(math.floor((corners[:, 1].min() - oy) / res)), 0)
    c1 = min(int(math.floor((corners[:, 0].max() - ox) / res)), geometry.width - 1)
    r1 = min(int(math.floor((corners[:, 1].max() - oy) / res)), geometry.height - 1)
    if r1 < r0 or c1 < c0:
        return None
    px = (ox + (np.arange(c0, c1 + 1) + 0.5) * res)[None, :]
    py = (oy + (np.arange(r0, r1 + 1) + 0.5) * res)[:, None]
    inside = np.ones((r1 - r0 + 1, c1 - c0 + 1), dtype=bool)
    n = len(corners)
    for k in range(n):
        ax, ay = corners[k]
        bx, by = corners[(k + 1) % n]
        inside &= (bx - ax) * (py - ay) - (by - ay) * (px - ax) >= -1e-9
    return slice(r0, r1 + 1), slice(c0, c1 + 1), inside


def polygon_mask(corners: np.ndarray, geometry: MapGeometry, out: Optional[np.ndarray] = None,
                 value=True) -> np.ndarray:
    """Set ``out[r, c] = value`` where cell centre (r, c) is inside convex polygon ``corners``
    (see ``polygon_window``). Returns ``out`` (a new (H, W) bool array when ``out`` is None).
    """
    if out is None:
        out = np.zeros(geometry.shape, dtype=bool)
    win = polygon_window(corners, geometry)
    if win is not None:
        rows, cols, inside = win
        out[rows, cols][inside] = value
    return out


def rect_mask(x0: float, y0: float, x1: float, y1: float, geometry: MapGeometry,
              out: Optional[np.ndarray] = None, value=True) -> np.ndarray:
    """Axis-aligned rectangle version of ``polygon_mask``."""
    return polygon_mask(np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)]), geometry, out, value)


def object_corners(obj: ObjectInstance, min_extent_m: float = 0.0) -> np.ndarray:
    """(4, 2) footprint corners; extents below ``min_extent_m`` are widened to it."""
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    hx, hy = max(obj.size[0], min_extent_m) / 2.0, max(obj.size[1], min_extent_m) / 2.0
    local = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    return local @ np.array([[c, -s], [s, c]]).T + np.asarray(obj.center[:2])


def is_obstacle(obj: ObjectInstance, cfg: MapConfig = None) -> bool:
    """Whether ``obj`` blocks the agent (see the module docstring)."""
    cfg = cfg or MapConfig()
    bottom = obj.center[2] - obj.size[2] / 2.0
    return bottom < cfg.obstacle_max_bottom_m and obj.category not in cfg.non_obstacle_categories


def navigable_from_free(free: np.ndarray, radius_m: float, resolution_m: float) -> np.ndarray:
    """(H, W) bool: free cells with no non-free cell centre within ``radius_m``."""
    free = np.asarray(free, dtype=bool)
    if not free.any():
        return free.copy()
    padded = np.pad(free, 1, constant_values=False)
    dist = ndimage.distance_transform_edt(padded)[1:-1, 1:-1]
    return dist * resolution_m > radius_m


def obstacle_mask(scene: Scene, geometry: MapGeometry, cfg: MapConfig = None,
                  objects: Optional[Iterable[ObjectInstance]] = None) -> np.ndarray:
    """(H, W) bool: walls plus obstacle objects (``objects`` defaults to all)."""
    cfg = cfg or MapConfig()
    out = np.zeros(geometry.shape, dtype=bool)
    for box in scene.wall_boxes():
        polygon_mask(np.array(box.footprint_corners()), geometry, out)
    for obj in scene.objects if objects is None else objects:
        if is_obstacle(obj, cfg):
            polygon_mask(object_corners(obj, cfg.resolution_m), geometry, out)
    return out


def full_semantic_map(scene: Scene, cfg: MapConfig = None) -> GroundTruthMap:
    """Rasterise ``scene`` into its ground-truth semantic map (see the module docstring)."""
    cfg = cfg or MapConfig()
    cats = get_category_set(cfg.category_set)
    geometry = map_geometry(scene, cfg)
    sem = SemanticMap.empty(geometry, cats)
    rooms = np.full(geometry.shape, -1, dtype=np.int16)
    for room in scene.rooms:
        rect_mask(room.x0, room.y0, room.x1, room.y1, geometry, rooms, room.id)
    floor = rooms >= 0
    obstacle = obstacle_mask(scene, geometry, cfg, objects=())
    heights = np.where(obstacle, np.float32(scene.wall_height_m), np.float32(0.0))
    instances = np.full(geometry.shape, -1, dtype=np.int32)
    top = lambda o: o.center[2] + o.size[2] / 2.0  # noqa: E731
    for obj in sorted(scene.objects, key=top):
        win = polygon_window(object_corners(obj, cfg.resolution_m), geometry)
        if win is None:
            continue
        rows, cols, cells = win
        sem.data[cats.channel(obj.category)][rows, cols][cells] = 1.0
        instances[rows, cols][cells] = obj.id
        if is_obstacle(obj, cfg):
            obstacle[rows, cols] |= cells
            h = heights[rows, cols]
            h[cells] = np.maximum(h[cells], top(obj))
    free = floor & ~obstacle
    sem.data[0] = free
    sem.data[1] = obstacle
    navigable = navigable_from_free(free, cfg.agent_radius_m, cfg.resolution_m)
    return GroundTruthMap(sem, instances, navigable, rooms, heights.astype(np.float32))
