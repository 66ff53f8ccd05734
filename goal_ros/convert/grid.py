"""numpy <-> nav_msgs/OccupancyGrid and the semantic map <-> ``8UC<C>`` / ``32FC<C>`` Image.

Both follow ``goal_core.maps``: row 0 = lowest y, ``index = row * width + col``,
``info.origin`` = bottom-left corner of cell (0, 0) (yaw 0), ``frame_id`` = map. The
semantic Image keeps that row order (row 0 is *not* the top of a picture) and stores
channel ``c`` of cell ``(r, col)`` at ``data[(r * W + col) * C + c]``: a float32 value
(``32FC<C>``, lossless) or a byte ``b`` meaning ``b / 255`` (``8UC<C>``, a quarter of the
size, within 1/510 of the float).
"""

from __future__ import annotations

import array
import math
from dataclasses import dataclass

import numpy as np
from nav_msgs.msg import MapMetaData, OccupancyGrid
from sensor_msgs.msg import Image

from goal_core.categories import CategorySet
from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry, SemanticMap
from goal_ros.convert.errors import MAX_GRID_CELLS, GridError, ImageError
from goal_ros.convert.image import array_to_image, image_to_array
from goal_ros.convert.stamps import make_header

UNKNOWN = -1
FREE = 0
OCCUPIED = 100
#: (unknown, free, obstacle): the codes ``semantic_to_occupancy`` writes, in that order
OCCUPANCY_CODES = (UNKNOWN, FREE, OCCUPIED)
#: an OccupancyGrid value at or above this reads as an obstacle, below it (and >= 0) as free
OCCUPIED_FROM = 50


@dataclass
class GridArrays:
    """An OccupancyGrid as arrays: ``values`` (H, W) int8 (-1 unknown, 0..100)."""

    values: np.ndarray
    geometry: MapGeometry


def geometry_to_info(geometry: MapGeometry, stamp=None) -> MapMetaData:
    info = MapMetaData(resolution=float(geometry.resolution_m), width=geometry.width,
                       height=geometry.height)
    info.origin.position.x = float(geometry.origin_xy_m[0])
    info.origin.position.y = float(geometry.origin_xy_m[1])
    info.origin.orientation.w = 1.0
    if stamp is not None:
        info.map_load_time = make_header('', stamp).stamp
    return info


def info_to_geometry(info: MapMetaData) -> MapGeometry:
    """MapGeometry of a MapMetaData; rotated origins and absurd sizes raise ``GridError``."""
    h, w, res = int(info.height), int(info.width), float(info.resolution)
    if not (math.isfinite(res) and res > 0):
        raise GridError(f'map resolution must be positive, got {res}')
    if h <= 0 or w <= 0 or h * w > MAX_GRID_CELLS:
        raise GridError(f'absurd map size {w}x{h} cells')
    o = info.origin
    q = o.orientation
    if abs(q.x) > 1e-6 or abs(q.y) > 1e-6 or abs(q.z) > 1e-6:
        raise GridError('rotated map origins are not supported (origin yaw must be 0)')
    if not (math.isfinite(o.position.x) and math.isfinite(o.position.y)):
        raise GridError('map origin is not finite')
    return MapGeometry(h, w, (float(o.position.x), float(o.position.y)), res)


def array_to_grid(values: np.ndarray, geometry: MapGeometry, frame_id: str = 'map',
                  stamp=None) -> OccupancyGrid:
    """(H, W) int values in -1..100 -> OccupancyGrid."""
    v = np.asarray(values)
    if v.shape != geometry.shape:
        raise GridError(f'grid values {v.shape} do not match geometry {geometry.shape}')
    if v.size and (v.min() < -1 or v.max() > 100):
        raise GridError(f'grid values must lie in -1..100, got {v.min()}..{v.max()}')
    msg = OccupancyGrid(header=make_header(frame_id, stamp),
                        info=geometry_to_info(geometry, stamp))
    msg.data = array.array('b', np.ascontiguousarray(v, dtype=np.int8).tobytes())
    return msg


def grid_to_arrays(msg: OccupancyGrid) -> GridArrays:
    geometry = info_to_geometry(msg.info)
    n = geometry.height * geometry.width
    if len(msg.data) != n:
        raise GridError(f'OccupancyGrid has {len(msg.data)} cells, info says '
                        f'{geometry.width}x{geometry.height} = {n}')
    v = np.frombuffer(memoryview(msg.data).cast('B') if not isinstance(msg.data, bytes)
                      else msg.data, dtype=np.int8).reshape(geometry.shape)
    return GridArrays(values=v, geometry=geometry)


def probability_to_grid_values(prob: np.ndarray) -> np.ndarray:
    """(H, W) probability in [0, 1] -> int8 percent 0..100 (NaN -> -1 unknown)."""
    p = np.asarray(prob, dtype=np.float32)
    out = np.clip(np.round(np.nan_to_num(p, nan=0.0) * 100.0), 0, 100).astype(np.int8)
    out[np.isnan(p)] = UNKNOWN
    return out


def semantic_to_occupancy(smap: SemanticMap, threshold: float = 0.5) -> np.ndarray:
    """(H, W) int8: 100 obstacle, 0 free, -1 unknown (obstacle wins over free)."""
    out = np.full(smap.geometry.shape, UNKNOWN, np.int8)
    out[smap.free > threshold] = FREE
    out[smap.obstacle > threshold] = OCCUPIED
    return out


_ROWS_PER_BLOCK = 16

#: the semantic map encodings (``<kind><channels>``): 8-bit (value = byte / 255) or float32
SEMANTIC_KINDS = ('8UC', '32FC')
_BYTE_MAX = np.float32(255.0)               # an 8UC byte b stands for b / _BYTE_MAX


def _moveaxis_copy(a: np.ndarray, source: int, destination: int, row_axis: int,
                   dtype=np.float32, block=None) -> np.ndarray:
    """``np.ascontiguousarray(np.moveaxis(a, source, destination))`` as ``dtype``, copied a
    block of rows at a time (the channel transposition of a whole map thrashes the cache: 5x
    slower), each block passed through ``block`` (a function of the block) if given.
    ``row_axis`` is the rows' axis of the output."""
    view = np.moveaxis(np.asarray(a), source, destination)
    out = np.empty(view.shape, dtype)
    n = view.shape[row_axis]
    index = [slice(None)] * view.ndim
    for r0 in range(0, n, _ROWS_PER_BLOCK):
        index[row_axis] = slice(r0, r0 + _ROWS_PER_BLOCK)
        part = view[tuple(index)]
        out[tuple(index)] = part if block is None else block(part)
    return out


def _to_byte(v: np.ndarray) -> np.ndarray:
    """[0, 1] values -> uint8 ``floor(v * 255 + 0.5)`` (NaN -> 0, outside [0, 1] clipped),
    in place on one float32 buffer."""
    b = np.multiply(v, _BYTE_MAX, dtype=np.float32)
    np.fmax(b, 0.0, out=b)                       # fmax drops NaN: NaN -> 0
    np.minimum(b, _BYTE_MAX, out=b)
    b += 0.5
    return b.astype(np.uint8)


def semantic_encoding(kind: str, categories: CategorySet) -> str:
    """The Image encoding of a semantic map over ``categories``: ``kind`` ('8UC' or '32FC')
    + the channel count (``2 + len(categories)``)."""
    if kind not in SEMANTIC_KINDS:
        raise GridError(f'semantic map encoding kind must be one of {SEMANTIC_KINDS}, '
                        f'got {kind!r}')
    return f'{kind}{FIRST_CATEGORY_CHANNEL + len(categories)}'


def check_semantic_encoding(encoding: str, categories: CategorySet) -> None:
    """``GridError`` unless ``encoding`` is a semantic map encoding of ``categories``."""
    allowed = [semantic_encoding(k, categories) for k in SEMANTIC_KINDS]
    if encoding not in allowed:
        raise GridError(f'semantic_map encoding {encoding!r}, expected '
                        f'{" or ".join(allowed)} for {categories.name}')


def semantic_map_to_image(smap: SemanticMap, frame_id: str = 'map', stamp=None,
                          kind: str = '32FC') -> Image:
    """SemanticMap (C, H, W) -> ``<kind><C>`` Image (H rows in OccupancyGrid order, W, C):
    '32FC' float32 (lossless), '8UC' bytes ``round(v * 255)`` (values clipped to [0, 1])."""
    encoding = semantic_encoding(kind, smap.categories)
    if kind == '8UC':      # quantised a block of rows at a time, while the block is in cache
        hwc = _moveaxis_copy(smap.data, 0, -1, 0, np.uint8, block=_to_byte)
    else:
        hwc = _moveaxis_copy(smap.data, 0, -1, 0)
    return array_to_image(hwc, encoding, frame_id, stamp)


class SemanticImage:
    """Channel reads from an ``8UC<C>`` or ``32FC<C>`` semantic map Image without converting
    the whole map (the planner reads the obstacle channel, the objects' maximum and one
    category: 3 of 23 channels). Encoding, channel count and size are checked on creation
    (``GridError``); a float channel with NaN or inf raises when it is read."""

    def __init__(self, msg: Image, geometry: MapGeometry, categories: CategorySet):
        c = FIRST_CATEGORY_CHANNEL + len(categories)
        try:
            hwc = image_to_array(msg, tuple(semantic_encoding(k, categories)
                                            for k in SEMANTIC_KINDS))
        except ImageError as exc:
            raise GridError(f'semantic map: {exc} ({c} channels for {categories.name})') \
                from None
        if hwc.ndim == 2:
            hwc = hwc[:, :, None]
        if hwc.shape[:2] != geometry.shape:
            raise GridError(f'semantic map is {hwc.shape[0]}x{hwc.shape[1]}, its geometry '
                            f'{geometry.height}x{geometry.width}')
        self.hwc = hwc                  # (H, W, C) view of the message's bytes
        self.geometry, self.categories = geometry, categories
        self.quantised = hwc.dtype == np.uint8

    def _values(self, a: np.ndarray) -> np.ndarray:
        if self.quantised:
            return np.divide(a, _BYTE_MAX, dtype=np.float32)
        out = np.ascontiguousarray(a, dtype=np.float32)
        if not np.isfinite(out).all():
            raise GridError('semantic map contains NaN or inf')
        return out

    def channel(self, c: int) -> np.ndarray:
        """(H, W) float32 values of channel ``c``."""
        return self._values(self.hwc[:, :, c])

    def category(self, name: str) -> np.ndarray:
        """(H, W) float32 values of category ``name``."""
        return self.channel(self.categories.channel(name))

    def objects_max(self) -> np.ndarray:
        """(H, W) float32 maximum over the category channels (zeros without categories)."""
        if self.hwc.shape[2] <= FIRST_CATEGORY_CHANNEL:
            return np.zeros(self.geometry.shape, np.float32)
        return self._values(self.hwc[:, :, FIRST_CATEGORY_CHANNEL:].max(axis=2))

    def semantic_map(self) -> SemanticMap:
        """The whole map as a SemanticMap (float32 (C, H, W))."""
        if self.quantised:
            data = _moveaxis_copy(self.hwc, -1, 0, 1,
                                  block=lambda b: np.divide(b, _BYTE_MAX, dtype=np.float32))
        else:
            data = _moveaxis_copy(self.hwc, -1, 0, 1)
            if not np.isfinite(data).all():
                raise GridError('semantic map contains NaN or inf')
        return SemanticMap(data, self.geometry, self.categories)


def image_to_semantic_map(msg: Image, geometry: MapGeometry,
                          categories: CategorySet) -> SemanticMap:
    """``8UC<C>`` or ``32FC<C>`` Image + its geometry -> SemanticMap (float32 values in
    [0, 1] for 8UC); channel count and size are checked."""
    return SemanticImage(msg, geometry, categories).semantic_map()
