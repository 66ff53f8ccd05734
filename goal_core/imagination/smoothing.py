"""Gaussian smoothing of a sparse field, as fast as its support allows (numpy/scipy only).

An imagined target map is non-zero only inside the model's crop window, a fraction of a
large agent map; the waypoint rule smooths it with a metre-scale Gaussian
(``ImaginationConfig.waypoint_smoothing_m``). Filtering only the window, grown by the
kernel radius, gives the whole-map result bit for bit at a fraction of the cost.
"""

from __future__ import annotations

import numpy as np


def smooth_sparse(prob: np.ndarray, sigma_cells: float, truncate: float = 4.0) -> np.ndarray:
    """``scipy.ndimage.gaussian_filter(prob, sigma_cells, truncate=truncate)`` of a (H, W)
    array, bit for bit, computed only on the bounding box of its non-zero cells grown by
    the kernel radius: outside that box the filter gives 0, and inside it the reflected
    border reads zeros either way (the default ``mode='reflect'``)."""
    from scipy import ndimage
    rows = np.flatnonzero(prob.any(axis=1))
    out = np.zeros_like(prob)
    if rows.size == 0:
        return out
    cols = np.flatnonzero(prob.any(axis=0))
    radius = int(truncate * float(sigma_cells) + 0.5)
    h, w = prob.shape
    r0, r1 = max(rows[0] - radius, 0), min(rows[-1] + 1 + radius, h)
    c0, c1 = max(cols[0] - radius, 0), min(cols[-1] + 1 + radius, w)
    out[r0:r1, c0:c1] = ndimage.gaussian_filter(prob[r0:r1, c0:c1], sigma_cells,
                                                truncate=truncate)
    return out
