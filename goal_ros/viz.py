"""Colours for viewers: a fixed palette per semantic-map channel and the top-down picture."""

from __future__ import annotations

import colorsys

import numpy as np

from goal_core.maps import FIRST_CATEGORY_CHANNEL, SemanticMap

UNKNOWN_RGB = (40, 40, 40)
FREE_RGB = (235, 235, 235)
OBSTACLE_RGB = (110, 110, 110)


def category_palette(n: int) -> np.ndarray:
    """(n, 3) uint8 well-separated colours (golden-ratio hues)."""
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    return np.array([[int(255 * c) for c in colorsys.hsv_to_rgb(h, 0.75, 0.95)] for h in hues],
                    dtype=np.uint8).reshape(n, 3)


def channel_palette(n_channels: int) -> np.ndarray:
    """(C, 3) uint8: free, obstacle, then one colour per category."""
    return np.vstack([np.array([FREE_RGB, OBSTACLE_RGB], np.uint8),
                      category_palette(n_channels - FIRST_CATEGORY_CHANNEL)])


def semantic_map_picture(smap: SemanticMap, threshold: float = 0.5) -> np.ndarray:
    """(H, W, 3) uint8 picture with north up (rows flipped from the map convention)."""
    data = smap.data
    pal = channel_palette(data.shape[0])
    out = np.empty(smap.geometry.shape + (3,), np.uint8)
    out[:] = UNKNOWN_RGB
    out[data[0] > threshold] = FREE_RGB
    out[data[1] > threshold] = OBSTACLE_RGB
    objects = data[FIRST_CATEGORY_CHANNEL:]
    if objects.shape[0]:
        best = objects.argmax(axis=0)
        has = objects.max(axis=0) > threshold
        out[has] = pal[FIRST_CATEGORY_CHANNEL + best[has]]
    return np.ascontiguousarray(np.flipud(out))
