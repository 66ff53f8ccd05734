"""Labelled 3-D points -> a top-down ``SemanticMap`` (SemExp/PONI-style height bands).

Per cell (``goal_core.maps`` convention, heights = map z above the floor at z = 0):

* explored: any point falls in the cell;
* obstacle: at least one point in the obstacle band (default 0.25-0.85 m);
* free: a floor point (any point in the floor band, or a floor-labelled point just
  outside it) and no obstacle;
* category k: points labelled k with confidence >= threshold, inside the category band,
  at least ``min_points_per_cell`` of them; value ``clip(count / count_saturation, 0, 1)``.

``map_geometry_for`` gives a grid that covers a cloud and only ever grows (so cell
coordinates of earlier maps stay valid), or a fixed window re-centred on the agent.
Numpy only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from goal_core.categories import CategorySet, get_category_set
from goal_core.maps import (CELL_SIZE_M, FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL,
                            MapGeometry, SemanticMap)
from goal_core.perception.config import ProjectionConfig
from goal_core.perception.labels import FLOOR_LABEL, IGNORE_LABEL, NUM_CATEGORIES, OTHER_LABEL
from goal_core.perception.voxel_map import KeyIndex
from goal_core.rows import reserve_rows


@dataclass
class ProjectedMap:
    """``semantic``: the map; ``explored``: (H,W) bool cells with any point;
    ``point_count``: (H,W) int32 points per cell."""

    semantic: SemanticMap
    explored: np.ndarray
    point_count: np.ndarray


def _category_channels(categories: CategorySet) -> np.ndarray:
    """For each mp3d21 label id, its channel in a map over ``categories`` (-1 if absent)."""
    lut = np.full(NUM_CATEGORIES, -1, dtype=np.int64)
    for k, m in enumerate(categories.to_mp3d21):
        if m is not None:
            lut[m] = FIRST_CATEGORY_CHANNEL + k
    return lut


def category_index(labels: np.ndarray, categories: CategorySet = None) -> np.ndarray:
    """(N,) segmentation label ids -> (N,) int64 index into ``categories`` (0..K-1), -1
    for labels that are no category of the set (none, wall, floor, other, unmapped)."""
    cats = categories or get_category_set()
    lab = np.asarray(labels, np.int64).reshape(-1)
    lut = _category_channels(cats) - FIRST_CATEGORY_CHANNEL
    lut[lut < 0] = -1
    ok = (lab >= 0) & (lab < NUM_CATEGORIES)
    return np.where(ok, lut[np.clip(lab, 0, NUM_CATEGORIES - 1)], -1)


@dataclass
class _Contributions:
    """What each point adds to a map (the rules of the module docstring), for points inside
    the grid: ``cell`` (M,) flat cell index, ``obstacle`` / ``floor`` (M,) bool, ``cat_key``
    (M,) flat index ``channel * H * W + cell`` of the category count it adds to (-1: none)."""

    cell: np.ndarray
    obstacle: np.ndarray
    floor: np.ndarray
    cat_key: np.ndarray
    inside: Optional[np.ndarray] = None     # (N,) bool: which input points these are


def _contributions(points, labels, confidence, geometry: MapGeometry, cfg: ProjectionConfig,
                   lut: np.ndarray) -> _Contributions:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(points)
    labels = np.full(n, IGNORE_LABEL, np.int64) if labels is None else np.asarray(labels, np.int64)
    confidence = np.ones(n) if confidence is None else np.asarray(confidence, np.float64)
    if labels.shape != (n,) or confidence.shape != (n,):
        raise ValueError(f'labels {labels.shape} and confidence {confidence.shape} must be ({n},)')
    H, W = geometry.shape
    row, col = geometry.world_to_cell(points[:, 0], points[:, 1])
    inside = geometry.contains(row, col) & np.isfinite(points).all(axis=1)
    cell = (row * W + col)[inside]
    z, lab, conf = points[inside, 2], labels[inside], confidence[inside]
    in_obs = (z >= cfg.obstacle_min_height_m) & (z <= cfg.obstacle_max_height_m)
    is_floor = (z >= cfg.floor_min_height_m) & (z <= cfg.floor_max_height_m)
    if cfg.floor_requires_label:
        is_floor = is_floor & ((lab == IGNORE_LABEL) | (lab == FLOOR_LABEL) | (lab == OTHER_LABEL))
    if cfg.floor_label_counts_as_free:
        slack = cfg.floor_label_slack_m
        is_floor |= (lab == FLOOR_LABEL) & (z >= cfg.floor_min_height_m - slack) & (
            z <= cfg.floor_max_height_m + slack)
    is_cat = ((lab >= 0) & (lab < NUM_CATEGORIES) & (conf >= cfg.confidence_threshold)
              & (z >= cfg.category_min_height_m) & (z <= cfg.category_max_height_m))
    ch = np.where(is_cat, lut[np.clip(lab, 0, NUM_CATEGORIES - 1)], -1)
    cat_key = np.where(ch >= 0, ch * (H * W) + cell, -1)
    return _Contributions(cell, in_obs, is_floor, cat_key, inside)


def _category_value(counts: np.ndarray, cfg: ProjectionConfig) -> np.ndarray:
    return np.where(counts >= cfg.min_points_per_cell,
                    np.minimum(counts / cfg.count_saturation, 1.0), 0.0)


def project_to_map(points: np.ndarray, labels: Optional[np.ndarray],
                   confidence: Optional[np.ndarray], geometry: MapGeometry,
                   cfg: ProjectionConfig = ProjectionConfig(),
                   categories: CategorySet = None) -> ProjectedMap:
    """Project (N,3) map-frame points with (N,) labels (segmentation ids, -1 none) and (N,)
    confidences onto ``geometry``. ``labels=None`` projects geometry only (free/obstacle)."""
    cats = categories or get_category_set()
    c = _contributions(points, labels, confidence, geometry, cfg, _category_channels(cats))
    out = SemanticMap.empty(geometry, cats)
    H, W = geometry.shape
    count = np.bincount(c.cell, minlength=H * W).reshape(H, W).astype(np.int32)
    obstacle = np.bincount(c.cell[c.obstacle], minlength=H * W).reshape(H, W) > 0
    floor = np.bincount(c.cell[c.floor], minlength=H * W).reshape(H, W) > 0
    out.data[OBSTACLE_CHANNEL] = obstacle
    out.data[FREE_CHANNEL] = floor & ~obstacle
    sel = c.cat_key >= 0
    if sel.any():
        # Counts of the occupied (channel, cell) pairs only: a dense count over every
        # channel and cell (and its float copies) cost ~80 ms per map on a 30 m cloud.
        keys, counts = np.unique(c.cat_key[sel], return_counts=True)
        np.put(out.data, keys, _category_value(counts, cfg))
    return ProjectedMap(out, count > 0, count)


class LiveProjection:
    """``project_to_map`` of a cloud whose rows change a few at a time, kept up to date in
    O(rows changed) instead of O(cloud) per map.

    ``sync(points, labels, confidence, geometry)`` takes the whole cloud (row ``i`` must be
    the same voxel as at the previous call, new voxels appended at the end; the position,
    label or confidence of any row may change) and returns the map, equal to
    ``project_to_map`` of the same arguments. Each row's contribution (its cell, height
    bands and category channel: 6 bytes a row) is compared with the last call's (O(N), or
    O(rows named) when the caller names the rows that may have changed); only the rows whose
    contribution differs and the new rows are taken out and put back. A new geometry, fewer
    rows than before or ``reset()`` rebuild it from scratch. Per-cell counts of points,
    obstacle and floor points (H, W) are uint16, widened to int32 if one ever overflows;
    category points are counted sparsely per (channel, cell) pair that ever held one
    (``SparseCounts``). The returned map is the live one: copy it before changing it.

    ``dense_categories=False`` keeps no dense map at all: free/obstacle follow from the
    per-cell counts (and ``occupancy``), category values from the sparse counts
    (``category_values``), and ``semantic_map()`` builds the dense map on demand in
    O(cells + object pairs). A (C, H, W) float32 map is 36 MiB for a 30 x 35 m house, which
    becomes resident page by page as objects are seen in new places; a reader that needs
    only the object cells (segmentation_node) should not pay for it. ``update`` then
    returns ``None``.
    """

    def __init__(self, cfg: ProjectionConfig = ProjectionConfig(), categories: CategorySet = None,
                 occupancy_codes: Optional[Tuple[int, int, int]] = None,
                 dense_categories: bool = True):
        self.cfg = cfg
        self.categories = categories or get_category_set()
        self._lut = _category_channels(self.categories)
        self.occupancy_codes = occupancy_codes
        self.dense_categories = bool(dense_categories)
        self.map: Optional[SemanticMap] = None
        self.occupancy: Optional[np.ndarray] = None
        self.rebuilds = 0
        self.reset()

    def reset(self) -> None:
        self.geometry: Optional[MapGeometry] = None
        self._n = 0

    def _rebuild(self, geometry: MapGeometry) -> None:
        """Empty counts and map on ``geometry``; no rows projected yet."""
        self.geometry = geometry
        self.map = SemanticMap.empty(geometry, self.categories) if self.dense_categories \
            else None
        H, W = geometry.shape
        self._count = np.zeros(H * W, np.uint16)
        self._obstacle = np.zeros(H * W, np.uint16)
        self._floor = np.zeros(H * W, np.uint16)
        self._cat = SparseCounts()       # (channel, cell) pairs holding category points
        self._cell = np.zeros(0, np.int32)      # per row: its contribution (update)
        self._band = np.zeros(0, np.uint8)
        self._chan = np.zeros(0, np.int8 if self._lut.max() < 127 else np.int16)
        self._n = 0
        if self.occupancy_codes is not None:
            self.occupancy = np.full((H, W), self.occupancy_codes[0], np.int8)
        self.rebuilds += 1

    def sync(self, points: np.ndarray, labels: Optional[np.ndarray],
             confidence: Optional[np.ndarray], geometry: MapGeometry,
             rows: Optional[np.ndarray] = None) -> ProjectedMap:
        """The map of the cloud (see the class doc) with its explored cells and point
        counts (O(cells) to build: ``update`` gives the map alone)."""
        self.update(points, labels, confidence, geometry, rows)
        H, W = geometry.shape
        count = self._count.reshape(H, W)
        return ProjectedMap(self.semantic_map(copy=False), count > 0, count.astype(np.int32))

    def semantic_map(self, copy: bool = True) -> SemanticMap:
        """The dense map of the last ``update``: the live one (``copy=False``) or a copy
        with ``dense_categories``; built from the counts otherwise (always a new map)."""
        if self.geometry is None:
            raise ValueError('no map yet: call update first')
        if self.map is not None:
            return self.map.copy() if copy else self.map
        out = SemanticMap.empty(self.geometry, self.categories)
        H, W = self.geometry.shape
        obstacle = self._obstacle.reshape(H, W) > 0
        out.data[OBSTACLE_CHANNEL] = obstacle
        out.data[FREE_CHANNEL] = (self._floor.reshape(H, W) > 0) & ~obstacle
        keys, counts = self._cat.items()
        if len(keys):
            np.put(out.data, keys, _category_value(counts, self.cfg))
        return out

    def category_values(self, flat: np.ndarray) -> np.ndarray:
        """(M,) float32 values of (M,) flat indices into the (K, H, W) category stack (0
        where no point counts), as the dense map holds them; O(M)."""
        if self.geometry is None:
            raise ValueError('no map yet: call update first')
        flat = np.asarray(flat, np.int64).reshape(-1)
        if self.map is not None:
            return self.map.data[FIRST_CATEGORY_CHANNEL:].reshape(-1)[flat].astype(np.float32)
        H, W = self.geometry.shape
        counts = self._cat.get(flat + FIRST_CATEGORY_CHANNEL * H * W)
        return _category_value(counts, self.cfg).astype(np.float32)

    def update(self, points: np.ndarray, labels: Optional[np.ndarray],
               confidence: Optional[np.ndarray], geometry: MapGeometry,
               rows: Optional[np.ndarray] = None) -> Optional[SemanticMap]:
        """The live ``SemanticMap`` of the cloud, in O(rows changed). ``rows``: the rows
        below the previous call's row count that may have changed since that call (a
        superset will do; new rows are always read); only they are compared. ``None``
        compares every row. With ``occupancy_codes`` (unknown, free, obstacle), e.g. the
        OccupancyGrid's (-1, 0, 100), ``occupancy`` holds the (H, W) int8 codes of the same
        map (obstacle wins over free), kept up to date with it. Returns ``None`` without
        ``dense_categories``."""
        # Each row's contribution (cell, height bands, category channel: 6 bytes) is kept
        # from the last call, not its position, label and confidence (24): a row counts as
        # changed when its contribution does. Buffers grow by doubling, so only the changed
        # and new rows are written.
        points = np.asarray(points).reshape(-1, 3)
        n = len(points)
        labels = (np.full(n, IGNORE_LABEL, np.int64) if labels is None
                  else np.asarray(labels).reshape(-1))
        conf = (np.ones(n, np.float32) if confidence is None
                else np.asarray(confidence).reshape(-1))
        if labels.shape != (n,) or conf.shape != (n,):
            raise ValueError(f'labels {labels.shape} and confidence {conf.shape} must be ({n},)')
        if self.geometry is None or self.geometry != geometry or n < self._n:
            self._rebuild(geometry)
            rows = None
        m = self._n
        rows = np.arange(m) if rows is None else np.asarray(rows, np.int64).reshape(-1)
        rows = np.unique(rows[(rows >= 0) & (rows < m)])
        read = np.concatenate([rows, np.arange(m, n)])
        cell, band, chan = self._row_contributions(points[read], labels[read], conf[read])
        old = len(rows)
        differ = np.ones(len(read), bool)
        differ[:old] = ((cell[:old] != self._cell[rows]) | (band[:old] != self._band[rows])
                        | (chan[:old] != self._chan[rows]))
        gone = rows[differ[:old]]
        if gone.size:
            self._apply(self._cell[gone], self._band[gone], self._chan[gone], -1)
        put = read[differ]
        cell, band, chan = cell[differ], band[differ], chan[differ]
        self._apply(cell, band, chan, +1)
        reserve_rows(self, ('_cell', '_band', '_chan'), self._n, n)
        self._cell[put], self._band[put], self._chan[put] = cell, band, chan
        self._n = n
        return self.map

    def _row_contributions(self, points, labels, conf):
        """Per row: (cell (N,) int32 flat index, -1 outside the grid; band (N,) uint8, bit 0
        obstacle band, bit 1 floor; chan (N,) int8 map channel of the category count, -1
        none)."""
        n = len(points)
        c = _contributions(points, labels, conf, self.geometry, self.cfg, self._lut)
        cell = np.full(n, -1, np.int32)
        band = np.zeros(n, np.uint8)
        chan = np.full(n, -1, self._chan.dtype)
        cell[c.inside] = c.cell
        band[c.inside] = c.obstacle.astype(np.uint8) | (c.floor.astype(np.uint8) << 1)
        hw = self.geometry.shape[0] * self.geometry.shape[1]
        chan[c.inside] = np.where(c.cat_key >= 0, c.cat_key // hw, -1)
        return cell, band, chan

    def _apply(self, cell, band, chan, sign: int) -> None:
        """Add (``sign`` +1) or take out (-1) the contributions of rows (``_row_contributions``)."""
        inside = cell >= 0
        if not inside.any():
            return
        cell = cell[inside].astype(np.int64)
        band, chan = band[inside], chan[inside].astype(np.int64)
        hw = self.geometry.shape[0] * self.geometry.shape[1]
        c = _Contributions(cell, (band & 1) > 0, (band & 2) > 0,
                           np.where(chan >= 0, chan * hw + cell, -1))
        touched, inverse = np.unique(c.cell, return_inverse=True)    # one sort for the three
        for name, sel in (('_count', None), ('_obstacle', c.obstacle), ('_floor', c.floor)):
            k = np.bincount(inverse if sel is None else inverse[sel], minlength=len(touched))
            some = np.flatnonzero(k)
            self._add(name, touched[some], sign * k[some])
        obstacle = self._obstacle[touched] > 0
        free = (self._floor[touched] > 0) & ~obstacle
        if self.map is not None:
            data = self.map.data.reshape(self.map.data.shape[0], -1)
            data[OBSTACLE_CHANNEL, touched] = obstacle
            data[FREE_CHANNEL, touched] = free
        if self.occupancy is not None:
            unknown, free_code, obstacle_code = self.occupancy_codes
            self.occupancy.reshape(-1)[touched] = np.where(
                obstacle, obstacle_code, np.where(free, free_code, unknown))
        keys = c.cat_key[c.cat_key >= 0]
        if keys.size:
            u, k = np.unique(keys, return_counts=True)
            counts = self._cat.add(u, sign * k)
            if self.map is not None:
                self.map.data.reshape(-1)[u] = _category_value(counts, self.cfg)

    def _add(self, name: str, index: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """counts[index] += delta for the count array ``name``; the counts start as uint16
        (half the memory) and widen to int32 the first time one would overflow. Returns the
        new counts at ``index`` (int64)."""
        counts = getattr(self, name)
        new = counts[index].astype(np.int64) + delta
        if new.size and new.max() > np.iinfo(counts.dtype).max:
            counts = counts.astype(np.int32)
            setattr(self, name, counts)
        counts[index] = new
        return new


class SparseCounts:
    """int32 counts of int64 keys (>= 0) held in a ``KeyIndex``: memory grows with the keys
    ever counted, not with the key range (a category count per channel and cell of a dense
    (C, H, W) grid would be C*H*W entries for the few cells objects occupy)."""

    def __init__(self, capacity: int = 1024):
        self._index = KeyIndex(capacity)
        self._counts = np.zeros(max(1, capacity), np.int32)

    def __len__(self) -> int:
        return self._index.size

    def add(self, keys: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """counts[keys] += delta for distinct (N,) ``keys``; returns the new counts (int64)."""
        keys = np.asarray(keys, np.int64).reshape(-1)
        rows = self._index.lookup(keys)
        new = np.flatnonzero(rows < 0)
        if len(new):
            n = self._index.size
            rows[new] = np.arange(n, n + len(new))
            if n + len(new) > len(self._counts):
                grown = np.zeros(max(2 * len(self._counts), n + len(new)), np.int32)
                grown[:n] = self._counts[:n]
                self._counts = grown
            self._index.insert_absent(keys[new], rows[new])
        counts = self._counts[rows].astype(np.int64) + delta
        self._counts[rows] = counts
        return counts

    def items(self):
        """(keys (M,) int64, counts (M,) int64) of every key ever counted (in table order;
        counts may be 0)."""
        keys, rows = self._index.items()
        return keys, self._counts[rows].astype(np.int64)

    def get(self, keys: np.ndarray) -> np.ndarray:
        """(N,) int64 counts of ``keys`` (0 for keys never counted)."""
        rows = self._index.lookup(np.asarray(keys, np.int64).reshape(-1))
        return np.where(rows >= 0, self._counts[np.maximum(rows, 0)], 0).astype(np.int64)


def _snap_down(v: float, res: float) -> float:
    return math.floor(v / res) * res


def xy_extent(points: np.ndarray):
    """((2,) min, (2,) max) float64 of the x, y of the finite rows of (N, 3) ``points``, or
    ``None`` when there are none. One pass in the points' own precision when every value is
    finite (the usual case: a NaN or inf anywhere shows in the minima or maxima), the
    filtered float64 copy only otherwise."""
    pts = np.asarray(points).reshape(-1, 3)
    if not len(pts):
        return None
    # per column: a reduction over axis 0 of an (N, 3) array is ~25x slower in numpy
    lo, hi = _column_min_max(pts)
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        pts = np.asarray(pts, dtype=np.float64)
        pts = pts[np.isfinite(pts).all(axis=1)]
        if not len(pts):
            return None
        lo, hi = _column_min_max(pts)
    return lo[:2].astype(np.float64), hi[:2].astype(np.float64)


def _column_min_max(pts: np.ndarray):
    lo = np.array([pts[:, k].min() for k in range(pts.shape[1])])
    hi = np.array([pts[:, k].max() for k in range(pts.shape[1])])
    return lo, hi


def map_geometry_for(points: np.ndarray, previous: Optional[MapGeometry] = None,
                     margin_m: float = 1.0, resolution_m: float = CELL_SIZE_M,
                     min_size_m: float = 4.0) -> MapGeometry:
    """A grid covering the xy extent of ``points`` plus ``margin_m``, never smaller than
    ``previous`` (it grows, keeping the same cell lattice so old cells keep their place)."""
    return geometry_for_extent(xy_extent(points), previous, margin_m, resolution_m, min_size_m)


def geometry_for_extent(extent, previous: Optional[MapGeometry] = None, margin_m: float = 1.0,
                        resolution_m: float = CELL_SIZE_M,
                        min_size_m: float = 4.0) -> MapGeometry:
    """``map_geometry_for`` from an extent already known (``xy_extent``'s ((2,) min, (2,)
    max) metres, or ``None`` for no points), e.g. one a cloud store keeps up to date."""
    res = previous.resolution_m if previous is not None else resolution_m
    if extent is not None:
        lo, hi = extent[0] - margin_m, extent[1] + margin_m
    else:
        lo = hi = np.zeros(2)
    if previous is not None:
        x0, x1, y0, y1 = previous.extent_m
        lo = np.minimum(lo, [x0, y0])
        hi = np.maximum(hi, [x1, y1])
    centre = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, min_size_m / 2)
    lo, hi = centre - half, centre + half
    if previous is not None:  # stay on the previous lattice
        ox, oy = previous.origin_xy_m
        lo = np.array([ox - math.ceil((ox - lo[0]) / res - 1e-9) * res,
                       oy - math.ceil((oy - lo[1]) / res - 1e-9) * res])
    else:
        lo = np.array([_snap_down(lo[0], res), _snap_down(lo[1], res)])
    width = int(math.ceil((hi[0] - lo[0]) / res - 1e-9))
    height = int(math.ceil((hi[1] - lo[1]) / res - 1e-9))
    return MapGeometry(height, width, (float(lo[0]), float(lo[1])), res)


def window_geometry(centre_xy_m, size_m: float, previous: Optional[MapGeometry] = None,
                    recentre_fraction: float = 0.2,
                    resolution_m: float = CELL_SIZE_M) -> MapGeometry:
    """A ``size_m`` square window (SemExp/GOAL local map) that is re-centred on
    ``centre_xy_m`` only when the agent enters the outer ``recentre_fraction`` band."""
    n = int(round(size_m / resolution_m))
    if previous is not None and previous.height == n and previous.width == n:
        x0, x1, y0, y1 = previous.extent_m
        band = recentre_fraction * size_m
        cx, cy = centre_xy_m
        if x0 + band <= cx <= x1 - band and y0 + band <= cy <= y1 - band:
            return previous
    ox = _snap_down(centre_xy_m[0] - size_m / 2, resolution_m)
    oy = _snap_down(centre_xy_m[1] - size_m / 2, resolution_m)
    return MapGeometry(n, n, (ox, oy), resolution_m)
