"""Frontiers (free cells next to unknown ones) and nearest-frontier selection."""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
from scipy import ndimage

_CROSS = ndimage.generate_binary_structure(2, 1)


def frontier_mask(free: np.ndarray, known: np.ndarray, min_cluster_cells: int = 1) -> np.ndarray:
    """(H, W) bool: free cells with at least one unknown 4-neighbour (PONI/SemExp rule).

    Args:
        free: (H, W) bool observed free cells.
        known: (H, W) bool cells with any evidence.
        min_cluster_cells: drop 8-connected frontier pieces smaller than this (noise).
    """
    free = np.asarray(free, dtype=bool)
    unknown = ~np.asarray(known, dtype=bool)
    touches = np.zeros_like(free)
    touches[1:, :] |= unknown[:-1, :]
    touches[:-1, :] |= unknown[1:, :]
    touches[:, 1:] |= unknown[:, :-1]
    touches[:, :-1] |= unknown[:, 1:]
    front = free & touches
    if min_cluster_cells > 1 and front.any():
        labels, n = ndimage.label(front, structure=np.ones((3, 3), bool))
        keep = np.bincount(labels.ravel(), minlength=n + 1) >= min_cluster_cells
        keep[0] = False                       # label 0: not a frontier cell
        front = keep[labels]
    return front


def nearest_cell(candidates: np.ndarray, distance_m: np.ndarray,
                 min_distance_m: float = 0.0) -> Optional[Tuple[int, int]]:
    """The candidate cell with the smallest finite ``distance_m`` >= ``min_distance_m``.

    Falls back to the nearest candidate at any distance when none lies beyond the minimum.
    Returns ``None`` when no candidate is reachable.
    """
    d = np.where(np.asarray(candidates, dtype=bool), distance_m, np.inf)
    far = np.where(d >= min_distance_m, d, np.inf)
    for field in (far, d):
        k = int(np.argmin(field))
        if np.isfinite(field.flat[k]):
            return tuple(int(v) for v in np.unravel_index(k, d.shape))
    return None


def near_mask(mask: np.ndarray, cell: Tuple[int, int], radius_cells: int) -> bool:
    """Whether any ``mask`` cell lies within a square of ``radius_cells`` around ``cell``."""
    r, c = cell
    h, w = mask.shape
    win = mask[max(r - radius_cells, 0):min(r + radius_cells + 1, h),
               max(c - radius_cells, 0):min(c + radius_cells + 1, w)]
    return bool(win.any())


def frontier_targets(front: np.ndarray, min_cluster_cells: int = 1) -> np.ndarray:
    """(H, W) bool: one cell per 8-connected frontier cluster, the member closest to the
    cluster's centroid (PONI keeps contour mid-points); clusters under the size are dropped."""
    out = np.zeros_like(front, dtype=bool)
    _, _, targets = frontier_segments(front, min_cluster_cells)
    out[targets[:, 0], targets[:, 1]] = True
    return out


def close_explored(free: np.ndarray, known: np.ndarray, occupied: Optional[np.ndarray] = None,
                   size_cells: int = 5) -> Tuple[np.ndarray, np.ndarray]:
    """(free, known) after a ``size_cells`` square morphological closing (SemExp / PONI).

    Sparse depth leaves striping holes inside seen floor; without the closing those holes
    are "frontiers". Closed free space never covers an ``occupied`` cell (a closing must
    not open a wall)."""
    free = np.asarray(free, dtype=bool)
    known = np.asarray(known, dtype=bool) | free
    if size_cells <= 1:
        return free, known
    st = np.ones((size_cells, size_cells), bool)
    pad = size_cells
    closed_free = ndimage.binary_closing(np.pad(free, pad), structure=st)[pad:-pad, pad:-pad]
    closed_known = ndimage.binary_closing(np.pad(known, pad), structure=st)[pad:-pad, pad:-pad]
    if occupied is not None:
        closed_free &= ~np.asarray(occupied, dtype=bool)
    return closed_free | free, closed_known | known


def fill_pockets(known: np.ndarray, max_cells: int) -> np.ndarray:
    """``known`` with every enclosed unknown pocket of fewer than ``max_cells`` cells filled.

    A pocket is a 4-connected unknown region that does not touch the array's border, i.e.
    one that observed cells surround on every side: the floor a depth camera could not see
    behind a sofa or under a bed. Such a pocket cannot lead anywhere new, so its rim is not
    worth a frontier; unknown space that reaches the border (the unexplored rest of the map,
    the agent's window being the explored part plus a margin) is never filled.
    """
    known = np.asarray(known, dtype=bool)
    if max_cells <= 0:
        return known
    labels, n = ndimage.label(~known, structure=_CROSS)
    if n == 0:                              # nothing unknown
        return known
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    small = sizes < max_cells
    small[0] = False
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    small[edge] = False
    return known | small[labels]


def frontier_segments(front: np.ndarray, min_cells: int = 1):
    """8-connected frontier segments: ``(labels, sizes, targets)`` with ``labels`` (H, W)
    int (0 = none), ``sizes[k]`` the cell count of segment ``k + 1`` and ``targets[k]`` its
    member closest to the centroid as (row, col); segments under ``min_cells`` are
    dropped (their label set to 0)."""
    labels, n = ndimage.label(np.asarray(front, bool), structure=np.ones((3, 3), bool))
    if n == 0:
        return labels, np.zeros(0, np.int64), np.zeros((0, 2), np.int64)
    rows, cols = np.nonzero(labels)
    ids = labels[rows, cols]
    counts = np.bincount(ids, minlength=n + 1)
    mean_r = np.bincount(ids, weights=rows, minlength=n + 1) / np.maximum(counts, 1)
    mean_c = np.bincount(ids, weights=cols, minlength=n + 1) / np.maximum(counts, 1)
    d2 = (rows - mean_r[ids]) ** 2 + (cols - mean_c[ids]) ** 2
    order = np.lexsort((d2, ids))
    first = np.ones(order.size, bool)
    first[1:] = ids[order][1:] != ids[order][:-1]
    pick = order[first]                       # one per label, in label order 1..n
    keep_label = np.zeros(n + 1, bool)
    keep_label[1:] = counts[1:] >= min_cells
    relabel = np.zeros(n + 1, np.int64)
    relabel[keep_label] = np.arange(1, int(keep_label.sum()) + 1)
    ok = keep_label[ids[pick]]
    targets = np.stack([rows[pick[ok]], cols[pick[ok]]], axis=1)
    return relabel[labels], counts[1:][keep_label[1:]], targets
