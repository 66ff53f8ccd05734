"""Planner-node helpers on plain arrays: masks, waypoint choice, full paths (core calls only)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from goal_core.maps import MapGeometry
from goal_ros import core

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
                      collision_mask: Optional[np.ndarray] = None) -> Grids:
    """OccupancyGrid values (-1/0..100) + agent pose -> planning grids."""
    occupied = values >= 50
    known = values >= 0
    free = known & ~occupied
    cell = agent_cell(pose, geometry)
    trav = core.traversible(occupied, known, cfg, cell, geometry.resolution_m,
                            collision_mask).traversible
    return Grids(geometry, occupied, known, free, trav, cell)


def agent_cell(pose, geometry: MapGeometry) -> Cell:
    r, c = geometry.world_to_cell(pose.x, pose.y)
    return (int(np.clip(r, 0, geometry.height - 1)), int(np.clip(c, 0, geometry.width - 1)))


def disk_mask(geometry: MapGeometry, xy, radius_m: float) -> np.ndarray:
    """(H, W) bool cells whose centre lies within ``radius_m`` of ``xy`` (at least its cell)."""
    rows = np.arange(geometry.height)[:, None]
    cols = np.arange(geometry.width)[None, :]
    x, y = geometry.cell_to_world(rows, cols)
    mask = (x - xy[0]) ** 2 + (y - xy[1]) ** 2 <= radius_m ** 2
    r, c = geometry.world_to_cell(xy[0], xy[1])
    if geometry.contains(r, c):
        mask[int(r), int(c)] = True
    return mask


def invalid_mask(geometry: MapGeometry, invalid: List[Tuple[float, float, float]]) -> np.ndarray:
    out = np.zeros(geometry.shape, bool)
    for x, y, radius in invalid:
        out |= disk_mask(geometry, (x, y), radius)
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
