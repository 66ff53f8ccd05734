"""Planner-node helpers on plain arrays: masks, waypoint choice, full paths (core calls only)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from goal_core.maps import MapGeometry
from goal_ros import core
from goal_ros.convert.grid import OCCUPIED_FROM

Cell = Tuple[int, int]


@dataclass
class Grids:
    """What the planner needs from one map: (H, W) bool masks and the traversible grid."""

    geometry: MapGeometry
    occupied: np.ndarray
    known: np.ndarray
    free: np.ndarray
    traversible: np.ndarray
    agent_cell: Cell
    walls: Optional[np.ndarray] = None   # obstacles that are not objects (None: use occupied)

    @property
    def goal_walls(self) -> np.ndarray:
        """What goal regions may not grow across: ``walls`` when known, else ``occupied``."""
        return self.occupied if self.walls is None else self.walls


def grids_from_values(values: np.ndarray, geometry: MapGeometry, pose, cfg,
                      collision_mask: Optional[np.ndarray] = None, dilation=None) -> Grids:
    """OccupancyGrid values (-1/0..100) + agent pose -> planning grids (``dilation``: see
    ``traversible_from_occupancy``)."""
    occupied = values >= OCCUPIED_FROM
    known = values >= 0
    free = known & ~occupied
    cell = agent_cell(pose, geometry)
    trav = core.traversible(occupied, known, cfg, cell, geometry.resolution_m,
                            collision_mask, dilation).traversible
    return Grids(geometry, occupied, known, free, trav, cell)


def agent_cell(pose, geometry: MapGeometry) -> Cell:
    r, c = geometry.world_to_cell(pose.x, pose.y)
    return (int(np.clip(r, 0, geometry.height - 1)), int(np.clip(c, 0, geometry.width - 1)))


def disk_mask(geometry: MapGeometry, xy, radius_m: float) -> np.ndarray:
    """(H, W) bool cells whose centre lies within ``radius_m`` of ``xy`` (at least its cell).

    Evaluated on the disk's bounding window only (same cells as testing the whole grid)."""
    mask = np.zeros(geometry.shape, bool)
    mark_disk(mask, geometry, xy, radius_m)
    return mask


def mark_disk(mask: np.ndarray, geometry: MapGeometry, xy, radius_m: float) -> None:
    """Sets ``disk_mask(geometry, xy, radius_m)`` cells in ``mask`` (in place)."""
    x0, y0 = float(xy[0]), float(xy[1])
    r = abs(float(radius_m))        # the whole-grid test compared with radius_m ** 2
    ox, oy = geometry.origin_xy_m
    res = geometry.resolution_m
    # one cell of slack each side: the exact test below decides
    r_lo = max(int(np.floor((y0 - r - oy) / res)) - 1, 0)
    r_hi = min(int(np.floor((y0 + r - oy) / res)) + 2, geometry.height)
    c_lo = max(int(np.floor((x0 - r - ox) / res)) - 1, 0)
    c_hi = min(int(np.floor((x0 + r - ox) / res)) + 2, geometry.width)
    if r_lo < r_hi and c_lo < c_hi:
        rows = np.arange(r_lo, r_hi)[:, None]
        cols = np.arange(c_lo, c_hi)[None, :]
        x, y = geometry.cell_to_world(rows, cols)
        mask[r_lo:r_hi, c_lo:c_hi] |= (x - x0) ** 2 + (y - y0) ** 2 <= r ** 2
    rr, cc = geometry.world_to_cell(x0, y0)
    if geometry.contains(rr, cc):
        mask[int(rr), int(cc)] = True


def invalid_mask(geometry: MapGeometry, invalid: List[Tuple[float, float, float]]) -> np.ndarray:
    """(H, W) bool union of the (x, y, radius_m) disks."""
    out = np.zeros(geometry.shape, bool)
    for x, y, radius in invalid:
        mark_disk(out, geometry, (x, y), radius)
    return out


def waypoint_from_probability(prob: np.ndarray, forbidden: np.ndarray) -> Optional[Cell]:
    """First argmax (row-major) of ``prob`` outside ``forbidden``; None if nothing is > 0."""
    p = np.where(forbidden, -1.0, np.asarray(prob, dtype=np.float32))
    k = int(np.argmax(p))
    if p.flat[k] <= 0:
        return None
    return divmod(k, p.shape[1])


def frontier_goal(g: Grids, min_cluster_cells: int, min_distance_m: float,
                  forbidden: np.ndarray) -> np.ndarray:
    """Frontier cells away from the agent's blind zone and forbidden areas (may be empty)."""
    mask = core.frontier_goal(g.free, g.known, min_cluster_cells) & ~forbidden
    if min_distance_m > 0:
        x, y = g.geometry.cell_to_world(*g.agent_cell)
        mask &= ~disk_mask(g.geometry, (float(x), float(y)), min_distance_m)
    return mask


def full_path(g: Grids, goal_mask: np.ndarray, cfg, max_cells: int = 4000) -> np.ndarray:
    """(K, 2) world metres from the agent down the geodesic field to the goal."""
    from goal_core.planning.local import descend
    from goal_core.planning.planner import distance_field
    try:
        field = distance_field(g.traversible, goal_mask, g.geometry, cfg)
        cells = descend(field, g.agent_cell, max_cells)
    except ValueError:  # no goal boundary scikit-fmm can march from
        cells = np.asarray([g.agent_cell])
    x, y = g.geometry.cell_to_world(cells[:, 0], cells[:, 1])
    return np.stack([x, y], -1)


def field_path(g: Grids, field: np.ndarray, max_cells: int = 4000,
               spacing_cells: int = 1) -> np.ndarray:
    """(K, 2) world metres from the agent down ``field`` (the field the action descends);
    ``spacing_cells`` as in ``cells_to_xy``."""
    from goal_core.planning.local import descend
    return cells_to_xy(g, descend(field, g.agent_cell, max_cells), spacing_cells)


def cells_to_xy(g: Grids, cells: np.ndarray, spacing_cells: int = 1) -> np.ndarray:
    """(K, 2) world metres of an (N, 2) int cell path on ``g``'s grid. ``spacing_cells``
    > 1 keeps only the cells where the path turns, its two ends, and one cell every
    ``spacing_cells`` steps along straight runs (``path_corners``): drawn as a polyline
    it is the same line, in a fraction of the poses."""
    cells = path_corners(cells, spacing_cells)
    x, y = g.geometry.cell_to_world(cells[:, 0], cells[:, 1])
    return np.stack([x, y], -1)


def path_corners(cells: np.ndarray, spacing_cells: int) -> np.ndarray:
    """The rows of an 8-connected (K, 2) int cell path where it changes direction, its
    first and last cells, and every ``spacing_cells``-th cell after a kept one along a
    straight run (1: every cell)."""
    cells = np.asarray(cells)
    if spacing_cells <= 1 or len(cells) <= 2:
        return cells
    step = np.diff(cells, axis=0)
    keep = np.zeros(len(cells), bool)
    keep[[0, -1]] = True
    keep[1:-1] = (step[1:] != step[:-1]).any(axis=1)       # the path turns at this cell
    idx = np.arange(len(cells))
    since = idx - np.maximum.accumulate(np.where(keep, idx, 0))
    keep |= (since > 0) & (since % spacing_cells == 0)
    return cells[keep]


class MapView:
    """One map pair as the planner uses it, converted once: every decision on the same
    map (a timer ticking faster than maps arrive) reuses the grids, masks and walls.

    ``values``/``geometry`` come from the OccupancyGrid; ``convert_semantic()`` (called
    once per goal) gives the semantic map (anything with ``category(name)`` -> (H, W), e.g.
    ``SemanticMap`` or ``convert.SemanticImage``) that ``wall_mask_of`` turns into the
    (H, W) bool walls; ``grids`` and ``frontier`` keep their last
    answers keyed by everything they depend on.
    """

    def __init__(self, values: np.ndarray, geometry: MapGeometry, convert_semantic,
                 wall_mask_of, dilation=None):
        self.values = values
        self.geometry = geometry
        self._dilation = dilation          # e.g. a DilationCache shared by successive maps
        self._convert = convert_semantic
        self._wall_mask_of = wall_mask_of
        self._walls = None
        self._targets = {}
        self._grids = {}
        self._frontier = {}

    def _semantic(self, goal: str, threshold: float):
        smap = self._convert()
        if self._walls is None:
            self._walls = self._wall_mask_of(smap)
        self._targets = {(goal, threshold): smap.category(goal) > threshold}

    def target(self, goal: str, threshold: float) -> np.ndarray:
        """(H, W) bool cells of ``goal`` above ``threshold``."""
        if (goal, threshold) not in self._targets:
            self._semantic(goal, threshold)
        return self._targets[(goal, threshold)]

    def walls(self, goal: str, threshold: float) -> np.ndarray:
        """(H, W) bool obstacle cells of no object category (``core.wall_mask``)."""
        if self._walls is None:
            self._semantic(goal, threshold)
        return self._walls

    def grids(self, pose, cfg, blocked: List[Tuple[float, float, float]], walls) -> Grids:
        """``grids_from_values`` with the collision disks ``blocked`` and ``walls`` (masked
        by the occupied cells); the same agent cell and inputs give the same object."""
        key = (agent_cell(pose, self.geometry), cfg, tuple(blocked))
        g = self._grids.get(key)
        if g is None:
            g = grids_from_values(self.values, self.geometry, pose, cfg,
                                  invalid_mask(self.geometry, blocked), self._dilation)
            g.walls = walls & g.occupied
            for a in (g.occupied, g.known, g.free, g.traversible, g.walls):
                a.setflags(write=False)         # shared by every decision on this map
            self._grids = {key: g}
        return g

    def frontier(self, g: Grids, min_cluster_cells: int, min_distance_m: float,
                 invalid: List[Tuple[float, float, float]]):
        """(frontier goal, forbidden) masks for ``g`` (see ``frontier_goal``)."""
        key = (min_cluster_cells, min_distance_m, tuple(invalid))
        hit = self._frontier.get(key)
        if hit is not None and hit[0] is g:     # holding g: its id cannot be reused
            return hit[1]
        forbidden = invalid_mask(g.geometry, invalid)
        out = (frontier_goal(g, min_cluster_cells, min_distance_m, forbidden), forbidden)
        for a in out:
            a.setflags(write=False)
        self._frontier = {key: (g, out)}
        return out
