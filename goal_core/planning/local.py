"""Short-term goal: a few cells down the geodesic distance field from the agent."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
_STEP_LEN = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1])


@dataclass(frozen=True)
class ShortTermGoal:
    """Where to head next.

    Attributes:
        cell: (row, col) of the short-term goal (the agent's own cell if stuck).
        distance_m: geodesic distance from the agent's cell to the goal (inf if unreachable).
        reachable: the goal can be reached from the agent's cell.
        path_cells: (K+1, 2) int cells followed from the agent (K <= step_cells).
    """

    cell: Tuple[int, int]
    distance_m: float
    reachable: bool
    path_cells: np.ndarray


def descend(distance_m: np.ndarray, start: Tuple[int, int], n_steps: int) -> np.ndarray:
    """Follow the steepest 8-neighbour descent of ``distance_m`` for up to ``n_steps`` cells.

    The slope of a diagonal move is its drop divided by sqrt(2), so paths do not zig-zag.
    Stops early at a local minimum (the goal). Returns (K+1, 2) int cells, start first.
    """
    h, w = distance_m.shape
    path = [(int(start[0]), int(start[1]))]
    r, c = path[0]
    for _ in range(n_steps):
        here = distance_m[r, c]
        if here <= 0:
            break
        nb = _NEIGHBOURS + (r, c)
        ok = (nb[:, 0] >= 0) & (nb[:, 0] < h) & (nb[:, 1] >= 0) & (nb[:, 1] < w)
        vals = np.full(len(nb), np.inf)
        vals[ok] = distance_m[nb[ok, 0], nb[ok, 1]]
        slope = np.where(np.isfinite(vals), (vals - here) / _STEP_LEN, np.inf)
        k = int(np.argmin(slope))
        if not slope[k] < 0:
            break
        r, c = int(nb[k, 0]), int(nb[k, 1])
        path.append((r, c))
    return np.asarray(path, dtype=np.int64)


def short_term_goal(distance_m: np.ndarray, agent_cell: Tuple[int, int],
                    step_cells: int = 5) -> ShortTermGoal:
    """The cell ``step_cells`` along the descent of ``distance_m`` from ``agent_cell``.

    ``distance_m`` is a (H, W) geodesic field to the goal (``geodesic_distance``).
    """
    r, c = int(agent_cell[0]), int(agent_cell[1])
    h, w = distance_m.shape
    if not (0 <= r < h and 0 <= c < w):
        raise ValueError(f'agent cell {(r, c)} is outside the {h}x{w} map')
    here = float(distance_m[r, c])
    if not np.isfinite(here):
        return ShortTermGoal((r, c), np.inf, False, np.asarray([(r, c)], dtype=np.int64))
    path = descend(distance_m, (r, c), step_cells)
    end = path[-1]
    return ShortTermGoal((int(end[0]), int(end[1])), here, True, path)
