"""Short-term goal: a few cells down the geodesic distance field from the agent."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
_STEP_LEN = np.hypot(_NEIGHBOURS[:, 0], _NEIGHBOURS[:, 1])
_STEPS = tuple((int(dr), int(dc)) for dr, dc in _NEIGHBOURS)
_STEP_LENGTHS = tuple(float(v) for v in _STEP_LEN)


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

    The slope of a diagonal move is its drop divided by sqrt(2), so paths do not zig-zag;
    of equal slopes the first neighbour in ``_NEIGHBOURS`` order wins. Stops early at a
    local minimum (the goal). Returns (K+1, 2) int cells, start first. (Plain Python per
    step, ~3 us: the planner descends whole paths several times a decision.)
    """
    h, w = distance_m.shape
    r, c = int(start[0]), int(start[1])
    path = [(r, c)]
    value = distance_m.item
    for _ in range(n_steps):
        here = value(r, c)
        if here <= 0:
            break
        best, k = math.inf, -1
        for j, (dr, dc) in enumerate(_STEPS):
            rr, cc = r + dr, c + dc
            if 0 <= rr < h and 0 <= cc < w:
                v = value(rr, cc)
                if v - v == 0.0:                    # finite (NaN and inf are not)
                    slope = (v - here) / _STEP_LENGTHS[j]
                    if slope < best:
                        best, k = slope, j
        if k < 0 or not best < 0:
            break
        r, c = r + _STEPS[k][0], c + _STEPS[k][1]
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
