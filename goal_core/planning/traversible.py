"""Traversible grid for the agent's centre, from a semantic map (plain arrays in and out)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Tuple

import numpy as np
from scipy import ndimage

from goal_core.maps import FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL, SemanticMap
from goal_core.planning.config import PlannerConfig


def disk(radius_cells: float) -> np.ndarray:
    """(2r+1, 2r+1) bool disk structuring element of radius ``radius_cells``."""
    r = int(np.ceil(radius_cells))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    return (yy * yy + xx * xx) <= radius_cells * radius_cells + 1e-9


def dilate(mask: np.ndarray, radius_cells: float) -> np.ndarray:
    """Binary dilation of a (H, W) bool mask by ``disk(radius_cells)`` (no-op below 0.5):
    a cell is set when a mask cell lies within ``radius_cells`` of it (Euclidean).

    Computed on the mask's bounding box plus the radius, one row offset ``dy`` of the disk
    at a time: each offset is a horizontal run of half-width ``floor(sqrt(r^2 - dy^2))``,
    read from one cumulative sum along the rows (a few ms on a 600 x 700 map, 5-25x faster
    than the distance transform, with the same cells); radii above ``_ROW_DILATION_MAX``
    cells use the Euclidean distance transform.
    """
    mask = np.asarray(mask, dtype=bool)
    if radius_cells < 0.5 or not mask.any():
        return mask.copy()
    pad = int(np.ceil(radius_cells)) + 1
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, mask.shape[0])
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, mask.shape[1])
    out = np.zeros_like(mask)
    if radius_cells > _ROW_DILATION_MAX:
        sub = ndimage.distance_transform_edt(~mask[r0:r1, c0:c1])
        out[r0:r1, c0:c1] = sub * sub <= radius_cells * radius_cells + 1e-9
    else:
        out[r0:r1, c0:c1] = _dilate_rows(mask[r0:r1, c0:c1], radius_cells)
    return out


#: ``dilate`` uses the row decomposition up to this radius (cells), the distance transform above.
_ROW_DILATION_MAX = 64


def _dilate_rows(sub: np.ndarray, radius_cells: float) -> np.ndarray:
    """``dilate`` of a (h, w) bool array by the disk, without the bounding-box crop."""
    h, w = sub.shape
    r2 = radius_cells * radius_cells + 1e-9        # the distance transform's tolerance
    n = int(np.floor(np.sqrt(r2)))
    # csum[:, n + 1 + j] = number of set cells in sub[:, :j + 1], 0 left of the array and
    # the row total right of it, so any(sub[:, j - k:j + k + 1]) is one subtraction
    csum = np.zeros((h, w + 2 * n + 1), np.int32)
    np.cumsum(sub, axis=1, out=csum[:, n + 1:w + n + 1])
    csum[:, w + n + 1:] = csum[:, w + n:w + n + 1]
    runs = {}
    out = np.zeros_like(sub)
    for dy in range(-min(n, h - 1), min(n, h - 1) + 1):
        k = int(np.floor(np.sqrt(r2 - dy * dy)))
        run = runs.get(k)
        if run is None:
            run = runs[k] = csum[:, n + k + 1:n + k + 1 + w] > csum[:, n - k:n - k + w]
        if dy >= 0:
            out[dy:] |= run[:h - dy]
        else:
            out[:h + dy] |= run[-dy:]
    return out


class DilationCache:
    """``dilate`` of a mask that changes a little from one call to the next (the planner's
    obstacles, map after map): the same answer, recomputed only on the window the changed
    cells can reach.

    A cell's dilated value depends only on the mask within ``radius_cells`` of it, so when
    the mask differs from the previous call's in a bounding box B, only B grown by the
    radius can change, and it is computed from the mask on that window grown by the radius
    once more. A new shape or radius, or a window over half the grid, recomputes it all.
    ``windowed`` / ``full`` count the two kinds of call."""

    def __init__(self):
        self._mask = None
        self._out = None
        self._radius = None
        self.windowed = 0
        self.full = 0

    def __call__(self, mask: np.ndarray, radius_cells: float) -> np.ndarray:
        mask = np.asarray(mask, dtype=bool)
        if self._mask is None or self._mask.shape != mask.shape or \
                self._radius != radius_cells or not self._update(mask, radius_cells):
            self._out = dilate(mask, radius_cells)
            self.full += 1
        self._mask, self._radius = mask.copy(), radius_cells
        return self._out.copy()

    def _update(self, mask: np.ndarray, radius_cells: float) -> bool:
        """Brings the kept dilation up to ``mask`` in place; False when the window would
        cover over half the grid (a whole recompute is then as cheap)."""
        diff = mask != self._mask
        rows = np.flatnonzero(diff.any(axis=1))
        if len(rows):
            cols = np.flatnonzero(diff.any(axis=0))
            h, w = mask.shape
            pad = int(np.ceil(radius_cells)) + 1
            r0, r1 = max(rows[0] - pad, 0), min(rows[-1] + pad + 1, h)   # cells that may change
            c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + pad + 1, w)
            if (r1 - r0) * (c1 - c0) > h * w // 2:
                return False
            R0, R1 = max(r0 - pad, 0), min(r1 + pad, h)                   # the mask they see
            C0, C1 = max(c0 - pad, 0), min(c1 + pad, w)
            sub = dilate(mask[R0:R1, C0:C1], radius_cells)
            self._out[r0:r1, c0:c1] = sub[r0 - R0:r1 - R0, c0 - C0:c1 - C0]
        self.windowed += 1
        return True


@dataclass
class TraversibleMap:
    """Where the agent's centre may be.

    Attributes:
        traversible: (H, W) bool.
        occupied: (H, W) bool, the undilated obstacle evidence (obstacles and, optionally, objects).
        known: (H, W) bool, cells with any evidence.
        walls: (H, W) bool obstacle cells that belong to no object category (None if unknown).
    """

    traversible: np.ndarray
    occupied: np.ndarray
    known: np.ndarray
    walls: Optional[np.ndarray] = None


def occupancy_from_map(semantic: SemanticMap, cfg: PlannerConfig) -> Tuple[np.ndarray, np.ndarray]:
    """(occupied, known) (H, W) bool masks of a semantic map."""
    data = semantic.data
    thr = cfg.obstacle_threshold
    occupied = data[OBSTACLE_CHANNEL] > thr
    if cfg.objects_are_obstacles and data.shape[0] > FIRST_CATEGORY_CHANNEL:
        occupied |= data[FIRST_CATEGORY_CHANNEL:].max(axis=0) > thr
    known = data.max(axis=0) > thr
    return occupied, known


def traversible_map(semantic: SemanticMap, cfg: PlannerConfig = PlannerConfig(),
                    collision_mask: Optional[np.ndarray] = None,
                    visited_mask: Optional[np.ndarray] = None,
                    agent_cell: Optional[Tuple[int, int]] = None) -> TraversibleMap:
    """Traversible cells for planning on ``semantic``.

    Obstacles (and objects, if ``cfg.objects_are_obstacles``) are dilated by the agent
    radius; unknown cells are free or blocked per ``cfg.unknown_is_free``; cells in
    ``collision_mask`` are blocked; ``visited_mask`` cells and a small disk around
    ``agent_cell`` are forced free (the agent was physically there); the trail does not
    reopen a recorded collision, the agent's own disk does.
    """
    occupied, known = occupancy_from_map(semantic, cfg)
    grid = traversible_from_occupancy(occupied, known, cfg, collision_mask, visited_mask,
                                      agent_cell, semantic.geometry.resolution_m,
                                      free=semantic.data[FREE_CHANNEL] > cfg.obstacle_threshold)
    grid.walls = wall_mask(semantic, cfg)
    return grid


def wall_mask(semantic: SemanticMap, cfg: PlannerConfig = PlannerConfig()) -> np.ndarray:
    """(H, W) bool obstacle cells not covered by any object category (walls, clutter)."""
    data = semantic.data
    objects = (data[FIRST_CATEGORY_CHANNEL:].max(axis=0)
               if data.shape[0] > FIRST_CATEGORY_CHANNEL else None)
    return walls_from(data[OBSTACLE_CHANNEL], objects, cfg)


def walls_from(obstacle: np.ndarray, objects_max: Optional[np.ndarray],
               cfg: PlannerConfig = PlannerConfig()) -> np.ndarray:
    """``wall_mask`` from the (H, W) obstacle channel and the (H, W) maximum over the
    category channels (None: no categories)."""
    walls = np.asarray(obstacle) > cfg.obstacle_threshold
    if objects_max is not None:
        walls &= ~(np.asarray(objects_max) > cfg.obstacle_threshold)
    return walls


def traversible_from_occupancy(occupied: np.ndarray, known: np.ndarray,
                               cfg: PlannerConfig = PlannerConfig(),
                               collision_mask: Optional[np.ndarray] = None,
                               visited_mask: Optional[np.ndarray] = None,
                               agent_cell: Optional[Tuple[int, int]] = None,
                               resolution_m: float = 0.05,
                               free: Optional[np.ndarray] = None,
                               dilation: Optional[Callable] = None) -> TraversibleMap:
    """Same as ``traversible_map`` from plain (H, W) bool occupancy and known masks.
    ``dilation``: a callable ``(mask, radius_cells) -> dilated mask`` to use instead of
    ``dilate`` (e.g. a ``DilationCache`` kept across maps); the answer is the same."""
    occupied = np.asarray(occupied, dtype=bool)
    known = np.asarray(known, dtype=bool)
    trav = ~(dilation or dilate)(occupied,
                                 (cfg.agent_radius_m + cfg.inflation_margin_m) / resolution_m)
    if not cfg.unknown_is_free:
        observed_free = known & ~occupied if free is None else (free & ~occupied)
        trav &= observed_free
    if visited_mask is not None:
        trav |= np.asarray(visited_mask, dtype=bool)
    if collision_mask is not None:      # after the trail: a collision the trail cannot undo
        trav &= ~np.asarray(collision_mask, dtype=bool)
    if agent_cell is not None:          # the agent's own disk is free whatever was stamped
        _clear_around(trav, agent_cell, cfg.clear_radius_cells)
    return TraversibleMap(traversible=trav, occupied=occupied, known=known)


def _clear_around(trav: np.ndarray, cell: Tuple[int, int], radius: int) -> None:
    """Force a disk of ``radius`` cells around ``cell`` to traversible, in place."""
    r0, c0 = int(cell[0]), int(cell[1])
    h, w = trav.shape
    k = disk(radius)
    rad = k.shape[0] // 2
    r_lo, r_hi = max(r0 - rad, 0), min(r0 + rad + 1, h)
    c_lo, c_hi = max(c0 - rad, 0), min(c0 + rad + 1, w)
    if r_lo >= r_hi or c_lo >= c_hi:
        return
    sub = k[r_lo - (r0 - rad):r_hi - (r0 - rad), c_lo - (c0 - rad):c_hi - (c0 - rad)]
    trav[r_lo:r_hi, c_lo:c_hi] |= sub
