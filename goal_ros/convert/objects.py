"""The semantic map as ``goal/map`` + ``goal/semantic_map/objects``: a dense OccupancyGrid for
free/obstacle and a sparse PointCloud2 of the object cells, paired by stamp.

A built semantic map (``goal_core.maps``) has binary, exclusive free and obstacle channels,
exactly what the OccupancyGrid of the same stamp says (``semantic_to_occupancy``), and
category channels that are almost all zero (0.1-1 % of the (category, cell) pairs of a
house are set). So the category channels travel as one point per (cell, category) with a
value above zero:

* ``x``, ``y`` float32: the cell centre, metres, in the grid's frame; ``z`` = 0 (so rviz2 and
  Foxglove draw the cells flat on the map);
* ``channel`` uint16: the semantic map channel (``2 + category index``, the order of the
  ``channel_names`` parameter of segmentation_node);
* ``value`` float32 in (0, 1]: the channel's value (lossless, unlike the 8-bit Image).

Reading the cells back needs the geometry of the OccupancyGrid with the same stamp
(``SemanticCells``). Back from the grid: obstacle = value >= 50, free = 0 <= value < 50 (the
planner's reading of an OccupancyGrid), unknown = -1.

A 369 x 633 map of 21 categories is 5.4 MB as an ``8UC23`` Image and ~0.2 MB as grid + cells
(a few thousand object cells); ``msgs_doc/transport.md`` has the measurements.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sensor_msgs.msg import PointCloud2

from goal_core.categories import CategorySet
from goal_core.maps import FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL, MapGeometry, \
    SemanticMap
from goal_ros.convert.errors import GridError, PointCloudError
from goal_ros.convert.grid import OCCUPIED_FROM, SemanticImage
from goal_ros.convert.pointcloud import array_to_cloud, cloud_to_array
from goal_ros.convert.raw_image import as_image

#: the point layout of ``goal/semantic_map/objects``
OBJECT_CELL_DTYPE = np.dtype({'names': ['x', 'y', 'z', 'channel', 'value'],
                              'formats': ['<f4', '<f4', '<f4', '<u2', '<f4'],
                              'offsets': [0, 4, 8, 12, 16], 'itemsize': 20})


def object_cells_to_cloud(geometry: MapGeometry, flat: np.ndarray, values: np.ndarray,
                          frame_id: str = 'map', stamp=None) -> PointCloud2:
    """The sparse PointCloud2 of object cells given as (M,) flat indices into the (K, H, W)
    category stack of a map on ``geometry`` and their (M,) values (the layout in the module
    docstring)."""
    flat = np.asarray(flat, np.int64).reshape(-1)
    hw = geometry.height * geometry.width
    category, cell = np.divmod(flat, hw)
    row, col = np.divmod(cell, geometry.width)
    x, y = geometry.cell_to_world(row, col)
    arr = np.zeros(len(flat), OBJECT_CELL_DTYPE)
    arr['x'], arr['y'] = x, y
    arr['channel'] = category + FIRST_CATEGORY_CHANNEL
    arr['value'] = np.asarray(values, np.float32).reshape(-1)
    return array_to_cloud(arr, frame_id, stamp, is_dense=True)


def semantic_to_object_cells(smap: SemanticMap, frame_id: str = 'map',
                             stamp=None) -> PointCloud2:
    """The category channels of ``smap`` -> the sparse PointCloud2 of its object cells (one
    point per (cell, category) with a value > 0)."""
    objects = smap.data[FIRST_CATEGORY_CHANNEL:].reshape(-1)
    flat = np.flatnonzero(objects > 0)
    return object_cells_to_cloud(smap.geometry, flat, objects[flat], frame_id, stamp)


@dataclass
class ObjectCells:
    """The points of an object-cell cloud: ``x``, ``y`` (N,) float64 metres, ``channel`` (N,)
    int64 semantic map channels, ``value`` (N,) float32 in [0, 1]."""

    x: np.ndarray
    y: np.ndarray
    channel: np.ndarray
    value: np.ndarray


def object_cells(msg: PointCloud2, categories: CategorySet) -> ObjectCells:
    """Reads an object-cell cloud over ``categories`` (``GridError`` for a missing field, a
    channel outside the category set, a position that is not finite or a value outside
    [0, 1]: refused, not clipped). Where the cells lie needs the grid (``SemanticCells``)."""
    try:
        arr = cloud_to_array(msg).reshape(-1)
    except PointCloudError as exc:
        raise GridError(f'semantic_map/objects: {exc}') from None
    names = arr.dtype.names or ()
    missing = [n for n in ('x', 'y', 'channel', 'value') if n not in names]
    if missing:
        raise GridError(f'semantic_map/objects: no field {", ".join(missing)} (fields: '
                        f'{", ".join(names) or "none"})')
    x = arr['x'].astype(np.float64)
    y = arr['y'].astype(np.float64)
    channel = arr['channel'].astype(np.int64)
    value = arr['value'].astype(np.float32)
    n_channels = FIRST_CATEGORY_CHANNEL + len(categories)
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise GridError('semantic_map/objects: a cell position is NaN or inf')
    bad = (channel < FIRST_CATEGORY_CHANNEL) | (channel >= n_channels)
    if bad.any():
        raise GridError(f'semantic_map/objects: channel {int(channel[bad][0])} is no '
                        f'category channel of {categories.name} '
                        f'({FIRST_CATEGORY_CHANNEL}..{n_channels - 1})')
    if not np.isfinite(value).all() or (value < 0).any() or (value > 1).any():
        raise GridError('semantic_map/objects: values must be finite and in [0, 1]')
    return ObjectCells(x, y, channel, value)


class SemanticCells:
    """A semantic map read from an OccupancyGrid's values + the object-cell cloud of the same
    stamp, with the channel reads of ``convert.SemanticImage`` (``channel``, ``category``,
    ``objects_max``, ``semantic_map``). The cloud is checked on creation (``object_cells``;
    a cell outside the grid is refused too: ``GridError``)."""

    def __init__(self, msg: PointCloud2, values: np.ndarray, geometry: MapGeometry,
                 categories: CategorySet):
        if values.shape != geometry.shape:
            raise GridError(f'grid values {values.shape} do not match the geometry '
                            f'{geometry.height}x{geometry.width}')
        cells = object_cells(msg, categories)
        row, col = geometry.world_to_cell(cells.x, cells.y)
        inside = geometry.contains(row, col)
        if not inside.all():
            raise GridError(f'semantic_map/objects: {int((~inside).sum())} of {len(row)} cells '
                            'lie outside the map of the same stamp')
        self.values, self.geometry, self.categories = values, geometry, categories
        self.n_channels = FIRST_CATEGORY_CHANNEL + len(categories)
        self._row, self._col, self._channel, self._value = row, col, cells.channel, cells.value

    def __len__(self) -> int:
        """The number of (cell, category) points."""
        return len(self._value)

    def channel(self, c: int) -> np.ndarray:
        """(H, W) float32 values of channel ``c``."""
        if c == OBSTACLE_CHANNEL:
            return (self.values >= OCCUPIED_FROM).astype(np.float32)
        if c == FREE_CHANNEL:
            return ((self.values >= 0) & (self.values < OCCUPIED_FROM)).astype(np.float32)
        if not 0 <= c < self.n_channels:
            raise GridError(f'channel {c} outside 0..{self.n_channels - 1}')
        out = np.zeros(self.geometry.shape, np.float32)
        sel = self._channel == c
        out[self._row[sel], self._col[sel]] = self._value[sel]
        return out

    def category(self, name: str) -> np.ndarray:
        """(H, W) float32 values of category ``name``."""
        return self.channel(self.categories.channel(name))

    def objects_max(self) -> np.ndarray:
        """(H, W) float32 maximum over the category channels."""
        out = np.zeros(self.geometry.shape, np.float32)
        np.maximum.at(out, (self._row, self._col), self._value)
        return out

    def semantic_map(self) -> SemanticMap:
        """The whole map as a SemanticMap (float32 (C, H, W))."""
        out = SemanticMap.empty(self.geometry, self.categories)
        out.data[FREE_CHANNEL] = self.channel(FREE_CHANNEL)
        out.data[OBSTACLE_CHANNEL] = self.channel(OBSTACLE_CHANNEL)
        out.data[self._channel, self._row, self._col] = self._value
        return out


#: where planner_node and imagination_node take the object channels from (``semantic_input``):
#: 'objects' = ``goal/semantic_map/objects`` (PointCloud2, with ``goal/map``), 'image' =
#: the dense ``goal/semantic_map`` Image (a map from another mapper)
SEMANTIC_INPUTS = ('objects', 'image')
SEMANTIC_TOPICS = {'objects': 'goal/semantic_map/objects', 'image': 'goal/semantic_map'}


def check_semantic_input(name: str) -> None:
    """``ValueError`` unless ``name`` is one of ``SEMANTIC_INPUTS``."""
    if name not in SEMANTIC_INPUTS:
        raise ValueError(f"semantic_input must be one of {', '.join(SEMANTIC_INPUTS)}, "
                         f'got {name!r}')


def semantic_view(sem, values: np.ndarray, geometry: MapGeometry, categories: CategorySet):
    """The semantic map of one stamp from the OccupancyGrid's (H, W) ``values`` and
    ``geometry`` and ``sem``: the object-cell PointCloud2 (``SemanticCells``) or a dense
    ``8UC<C>``/``32FC<C>`` Image, also raw (``SemanticImage``). Both read channels without
    building the whole map; ``.semantic_map()`` builds it."""
    if isinstance(sem, PointCloud2):
        return SemanticCells(sem, values, geometry, categories)
    return SemanticImage(as_image(sem), geometry, categories)
