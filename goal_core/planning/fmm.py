"""Geodesic distance fields by the fast marching method (scikit-fmm).

The one place that calls scikit-fmm. Inputs are plain boolean grids in the map
convention (row 0 = lowest y); distances are returned in metres, ``inf`` where the goal
cannot be reached through traversible cells.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from goal_core.maps import CELL_SIZE_M


def geodesic_distance(traversible: np.ndarray, goal_mask: np.ndarray,
                      cell_size_m: float = CELL_SIZE_M,
                      band_cells: Optional[float] = None) -> np.ndarray:
    """Distance in metres from every cell to the nearest goal cell, moving through
    ``traversible`` cells.

    Args:
        traversible: (H, W) bool, True where the agent may be.
        goal_mask: (H, W) bool, True on goal cells (goal cells count as traversible).
        cell_size_m: metres per cell.
        band_cells: march only this far (cells; scikit-fmm's narrow band): cells nearer
            than ``band_cells - 1`` get the very values of the whole march, farther ones
            may be ``inf``. None: the whole grid.

    Returns:
        (H, W) float64 metres; ``inf`` on non-traversible or unreachable cells, and
        everywhere when ``goal_mask`` is empty.
    """
    import skfmm
    traversible = np.asarray(traversible, dtype=bool)
    goal_mask = np.asarray(goal_mask, dtype=bool)
    if traversible.shape != goal_mask.shape or traversible.ndim != 2:
        raise ValueError(f'traversible {traversible.shape} and goal {goal_mask.shape} '
                         'must be the same 2-D shape')
    out = np.full(traversible.shape, np.inf)
    if not goal_mask.any():
        return out
    free = traversible | goal_mask
    if not (free & ~goal_mask).any():  # nothing but goal cells: no front to march
        out[goal_mask] = 0.0
        return out
    # skfmm measures from the zero level set; a goal cell's centre has phi < 0.
    phi = np.ma.MaskedArray(np.where(goal_mask, -0.5, 0.5), mask=~free)
    try:
        dist = skfmm.distance(phi, dx=1.0) if band_cells is None else \
            skfmm.distance(phi, dx=1.0, narrow=float(band_cells))
    except ValueError:  # every goal cell is walled in by blocked cells: nothing reaches it
        out[goal_mask] = 0.0
        return out
    d = np.ma.filled(dist, np.inf).astype(np.float64)
    d = np.where(goal_mask, 0.0, np.maximum(d + 0.5, 0.0))
    # Regions disconnected from every goal come back unmasked with garbage or masked; clear them.
    d[~free] = np.inf
    d = _drop_unreachable(d, free, goal_mask)
    return d * cell_size_m


def _drop_unreachable(d: np.ndarray, free: np.ndarray, goal_mask: np.ndarray) -> np.ndarray:
    """Set ``inf`` on free cells not 8-connected to a goal (skfmm leaves them finite)."""
    from scipy import ndimage
    labels, n = ndimage.label(free, structure=np.ones((3, 3), bool))
    keep = np.zeros(n + 1, bool)            # label -> holds a goal cell (0 = blocked)
    keep[labels[goal_mask]] = True
    keep[0] = False
    d = d.copy()
    d[~keep[labels]] = np.inf
    return d


def coarse_geodesic_distance(traversible: np.ndarray, goal_mask: np.ndarray,
                             cell_size_m: float = CELL_SIZE_M, factor: int = 2) -> np.ndarray:
    """``geodesic_distance`` on a grid ``factor`` times coarser, upsampled back (metres).

    A coarse cell is traversible if any of its fine cells is, so narrow passages stay
    open; good for ranking far-away candidates (frontiers, waypoints), not for stepping.
    """
    traversible = np.asarray(traversible, dtype=bool)
    goal_mask = np.asarray(goal_mask, dtype=bool)
    if factor <= 1:
        return geodesic_distance(traversible, goal_mask, cell_size_m)
    h, w = traversible.shape
    hp, wp = -(-h // factor) * factor, -(-w // factor) * factor

    def pool(a):
        padded = np.zeros((hp, wp), bool)
        padded[:h, :w] = a
        return padded.reshape(hp // factor, factor, wp // factor, factor).any(axis=(1, 3))

    coarse = geodesic_distance(pool(traversible), pool(goal_mask), cell_size_m * factor)
    fine = np.repeat(np.repeat(coarse, factor, axis=0), factor, axis=1)[:h, :w]
    return np.where(traversible | goal_mask, fine, np.inf)
