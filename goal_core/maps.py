"""The map convention, defined once for the whole project.

* Cells are ``CELL_SIZE_M`` = 0.05 m squares.
* A semantic map is a float32 array of shape ``(C, H, W)``:
  channel 0 = free (navigable and observed), channel 1 = obstacle, channels 2.. = the
  object categories of a ``CategorySet`` in its order. Channels may overlap (a cushion
  on a sofa). Values are in [0, 1] (binary for ground truth, soft for built or imagined
  maps). A cell whose channels are all zero is *unknown*.
* Row 0 is the lowest y, column 0 the lowest x, exactly like ``nav_msgs/OccupancyGrid``
  (``index = row * W + col``). Flip rows (``np.flipud``) only when drawing a picture.
* ``MapGeometry.origin_xy_m`` is the world position (metres, map frame) of the
  bottom-left corner of cell (0, 0). Cell ``(r, c)`` covers
  ``x in [ox + c*res, ox + (c+1)*res)`` and ``y in [oy + r*res, oy + (r+1)*res)``.

``msgs_doc/map_convention.md`` documents the same for ROS users.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Tuple

import numpy as np

from goal_core.categories import CategorySet, get_category_set
from goal_core.channels import (FIRST_CATEGORY_CHANNEL, FREE_CHANNEL,  # noqa: F401 (re-exported)
                                NON_CATEGORY_CHANNELS, OBSTACLE_CHANNEL)

CELL_SIZE_M = 0.05


@dataclass(frozen=True)
class MapGeometry:
    """Where a ``(H, W)`` grid lies in the world.

    Attributes:
        height: rows (cells along +y).
        width: columns (cells along +x).
        origin_xy_m: world (x, y) in metres of the bottom-left corner of cell (0, 0).
        resolution_m: cell side in metres.
    """

    height: int
    width: int
    origin_xy_m: Tuple[float, float] = (0.0, 0.0)
    resolution_m: float = CELL_SIZE_M

    def __post_init__(self):
        if self.height <= 0 or self.width <= 0:
            raise ValueError(f'map size must be positive, got {self.height}x{self.width}')
        if not self.resolution_m > 0:
            raise ValueError(f'resolution must be positive, got {self.resolution_m}')

    @property
    def shape(self) -> Tuple[int, int]:
        return (self.height, self.width)

    @property
    def extent_m(self) -> Tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) in metres."""
        ox, oy = self.origin_xy_m
        return (ox, ox + self.width * self.resolution_m, oy, oy + self.height * self.resolution_m)

    def world_to_cell(self, x_m, y_m):
        """World metres -> integer (row, col) arrays (floor division; may lie outside)."""
        ox, oy = self.origin_xy_m
        col = np.floor((np.asarray(x_m, dtype=np.float64) - ox) / self.resolution_m)
        row = np.floor((np.asarray(y_m, dtype=np.float64) - oy) / self.resolution_m)
        return row.astype(np.int64), col.astype(np.int64)

    def cell_to_world(self, row, col):
        """(row, col) -> world (x, y) metres of the cell centre."""
        ox, oy = self.origin_xy_m
        x = ox + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution_m
        y = oy + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution_m
        return x, y

    def contains(self, row, col) -> np.ndarray:
        row = np.asarray(row)
        col = np.asarray(col)
        return (row >= 0) & (row < self.height) & (col >= 0) & (col < self.width)


@dataclass
class SemanticMap:
    """A ``(C, H, W)`` float32 semantic map with its geometry and category set.

    ``C == 2 + len(categories)``. See the module docstring for the convention.
    """

    data: np.ndarray
    geometry: MapGeometry
    categories: CategorySet = field(default_factory=get_category_set)

    def __post_init__(self):
        self.data = np.asarray(self.data, dtype=np.float32)
        expected = (FIRST_CATEGORY_CHANNEL + len(self.categories),) + self.geometry.shape
        if self.data.shape != expected:
            raise ValueError(
                f'semantic map has shape {self.data.shape}, expected {expected} '
                f'(2 + {len(self.categories)} {self.categories.name} channels, '
                f'{self.geometry.height}x{self.geometry.width} cells)')

    @classmethod
    def empty(cls, geometry: MapGeometry, categories: CategorySet = None) -> 'SemanticMap':
        cats = categories or get_category_set()
        data = np.zeros((FIRST_CATEGORY_CHANNEL + len(cats),) + geometry.shape, np.float32)
        return cls(data, geometry, cats)

    @property
    def channel_names(self) -> Tuple[str, ...]:
        return NON_CATEGORY_CHANNELS + self.categories.names

    @property
    def free(self) -> np.ndarray:
        return self.data[FREE_CHANNEL]

    @property
    def obstacle(self) -> np.ndarray:
        return self.data[OBSTACLE_CHANNEL]

    @property
    def objects(self) -> np.ndarray:
        """(K, H, W) view of the category channels."""
        return self.data[FIRST_CATEGORY_CHANNEL:]

    def category(self, name: str) -> np.ndarray:
        """(H, W) view of one category channel."""
        return self.data[self.categories.channel(name)]

    def known_mask(self, threshold: float = 0.5) -> np.ndarray:
        """(H, W) bool: cells with any channel above ``threshold`` (observed)."""
        return self.data.max(axis=0) > threshold

    def copy(self) -> 'SemanticMap':
        return replace(self, data=self.data.copy())


def channel_names(categories: CategorySet) -> Tuple[str, ...]:
    """Channel names of a map over ``categories``, in channel order."""
    return NON_CATEGORY_CHANNELS + categories.names
