"""The one target-detection rule: when does a category count as seen in a map cell?

Every policy and every observation mode goes through this module, so no policy can see
more than another. The ground-truth-label mode follows the official GOAL / SemExp code
(`docs/benchmark.md`): object points above ``max_object_height_m`` (0.85 m) are dropped
before projection, the remaining points are de-duplicated into 5 cm voxels, and a
(category, cell) is marked once at least ``min_points_per_cell`` (5) distinct voxels of
that category have been seen in its column (accumulated over the episode, as the
official code accumulates its point cloud). The 2-D visibility mode (``gt2d``) has no
points: an object cell counts once a ray reaches it, and only objects with a part at or
below ``max_object_height_m`` can be detected (the same height band).

The learned mode adds two filters: ``min_confidence`` (a point's class probability) and
``min_sightings``. Its labels live on a voxel cloud and change as the segmentation sees more
context, so the learned rule is evaluated on the current labelled cloud each time a map is
made (``detect_voxel_cells``, ``confirm_objects``): a voxel counts for its category when its
confidence is at least ``min_confidence``, it lies in the height band and it was observed in
at least ``min_sightings`` frames (a voxel seen once, e.g. a flying pixel at a depth edge,
never counts); a (category, cell) is detected while at least ``min_points_per_cell`` such
voxels are in its column. Detections are not sticky: a relabelled voxel withdraws its vote,
and a target that no longer passes is no longer in the map (the stop re-check,
``target_within``, relies on that). ``LEARNED_DETECTION`` holds the learned mode's defaults;
the in-process agent (``goal eval --mode learned``) and segmentation_node both use it. The
per-frame ``ObjectDetector`` (ground-truth labels) counts sightings of a cell in the last
``window_frames`` frames instead; the ground-truth mode runs it with
``min_sightings = window_frames = 1``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Deque, Optional, Tuple

import numpy as np

from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry, SemanticMap
from goal_core.rows import reserve_rows


@dataclass(frozen=True)
class DetectionConfig:
    """Attributes:
        max_object_height_m: object points above this height are dropped (official 0.85 m).
        min_object_height_m: and below this (floor noise).
        voxel_m: points are de-duplicated into cubes of this side (5 cm, as the map cells).
        min_points_per_cell: distinct voxels of a category a cell needs (official 5).
        min_confidence: learned mode: points below this class probability are ignored
            (official ``seg_pred_thr`` 0.7; gt labels have confidence 1).
        min_sightings: voxel rule (learned mode): a voxel counts once it was observed in at
            least this many frames; per-frame rule (``ObjectDetector``): a cell is confirmed
            once it was detected in at least this many of the last ``window_frames`` frames.
        window_frames: the per-frame rule's window (frames); the voxel rule does not use it.
        tentative_confidence: voxel rule: a (category, cell) that passes every condition
            with this lower confidence (but not with ``min_confidence``) is *tentative*: the
            agent goes to look at it from close by, where the segmentation sees it with more
            context, but never stops on it (0 = no tentative cells; must not exceed
            ``min_confidence``; ``ObjectNavConfig.inspect_steps`` says how long it looks).
    """

    max_object_height_m: float = 0.85
    min_object_height_m: float = 0.0
    voxel_m: float = 0.05
    min_points_per_cell: int = 5
    min_confidence: float = 0.0
    min_sightings: int = 1
    window_frames: int = 1
    tentative_confidence: float = 0.0

    def __post_init__(self):
        if self.max_object_height_m <= self.min_object_height_m:
            raise ValueError('max_object_height_m must exceed min_object_height_m')
        if self.voxel_m <= 0 or self.min_points_per_cell < 1:
            raise ValueError('voxel_m must be > 0 and min_points_per_cell >= 1')
        if not 1 <= self.min_sightings <= self.window_frames:
            raise ValueError(f'need 1 <= min_sightings ({self.min_sightings}) <= '
                             f'window_frames ({self.window_frames})')
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ValueError(f'min_confidence must be in [0, 1], got {self.min_confidence}')
        if not 0.0 <= self.tentative_confidence <= self.min_confidence:
            raise ValueError(f'tentative_confidence must be in [0, min_confidence '
                             f'({self.min_confidence})], got {self.tentative_confidence}')


#: The learned mode's rule (``goal eval --mode learned``, segmentation_node): the official
#: 5 voxels per cell and 0.85 m band, confidence >= 0.8 and voxels seen in at least 3 frames.
#: Chosen on 12 val houses with the session-17 UNet and the incremental segmentation's
#: context fusion (``IncrementalConfig.fuse_context``; ``benchmarks/detection_rule.py``,
#: ``benchmarks/results/detection_rule_val.md``, session 18): the setting with the most
#: targets found (66 % of the detectable ones) among those with <= 5 % of the detected
#: (house, category) pairs >= 2 m from any true instance (2/71, 2.8 %); 0.75 finds 68 % with
#: 7 %, 0.85 61 % with 2 %.
LEARNED_DETECTION = DetectionConfig(min_confidence=0.8, min_sightings=3, window_frames=3)


def in_height_band(z_m: np.ndarray, cfg: DetectionConfig) -> np.ndarray:
    """(N,) bool: object points whose height may be used for detection."""
    z = np.asarray(z_m)
    return (z >= cfg.min_object_height_m) & (z <= cfg.max_object_height_m)


def instance_detectable(bottom_m: float, cfg: DetectionConfig) -> bool:
    """Whether an object whose lowest point is at ``bottom_m`` can ever be detected."""
    return bottom_m <= cfg.max_object_height_m


def column_levels(bottom_m: float, top_m: float, cfg: DetectionConfig = DetectionConfig()) -> int:
    """Distinct voxel levels an object spanning heights [bottom_m, top_m] can put into one
    map cell's column inside the height band (0 when it lies outside the band).

    The point rules need ``cfg.min_points_per_cell`` distinct voxels in one column, so an
    object with fewer levels than that (a cushion on a sofa, clothes on a bed, a towel
    hung mostly above the band) is never detected from points, whatever the policy does;
    the 2-D mode, which has no points, detects it once a ray reaches it."""
    lo, hi = max(bottom_m, cfg.min_object_height_m), min(top_m, cfg.max_object_height_m)
    if hi < lo:
        return 0
    base = cfg.min_object_height_m
    return int(np.floor((hi - base) / cfg.voxel_m)) - int(np.floor((lo - base) / cfg.voxel_m)) + 1


class ObjectDetector:
    """Accumulates object points of one episode and says which (category, cell) are detected.

    ``update`` takes one frame's object points (category index, row, col, height, and an
    optional confidence) and returns the flat indices into (K, H, W) of the cells newly
    detected in this frame; ``detected`` holds every detection so far.
    """

    def __init__(self, n_categories: int, shape, cfg: DetectionConfig = DetectionConfig()):
        self.cfg = cfg
        self.k = int(n_categories)
        self.shape = (int(shape[0]), int(shape[1]))
        self.counts = np.zeros((self.k,) + self.shape, np.uint8)
        self.detected = np.zeros((self.k,) + self.shape, bool)
        self._seen = np.zeros(0, np.int64)          # sorted voxel keys seen so far
        self._recent: Deque[np.ndarray] = deque(maxlen=cfg.window_frames)
        self._levels = int(np.ceil((cfg.max_object_height_m - cfg.min_object_height_m)
                                   / cfg.voxel_m)) + 1

    def update(self, category: np.ndarray, rows: np.ndarray, cols: np.ndarray,
               z_m: np.ndarray, confidence: Optional[np.ndarray] = None) -> np.ndarray:
        """Fuse one frame; returns the flat (K*H*W) indices of newly detected cells."""
        cfg = self.cfg
        category = np.asarray(category, np.int64)
        ok = in_height_band(z_m, cfg) & (category >= 0) & (category < self.k)
        ok &= (rows >= 0) & (rows < self.shape[0]) & (cols >= 0) & (cols < self.shape[1])
        if confidence is not None:
            ok &= np.asarray(confidence) >= cfg.min_confidence
        cat, r, c = category[ok], np.asarray(rows)[ok], np.asarray(cols)[ok]
        z = np.floor((np.asarray(z_m)[ok] - cfg.min_object_height_m) / cfg.voxel_m)
        z = np.clip(z.astype(np.int64), 0, self._levels - 1)
        cell = (cat * self.shape[0] + r) * self.shape[1] + c
        keys = np.unique(cell * self._levels + z)
        # Cells that already passed the point rule need no more voxels: skip their keys, so
        # the voxel set stays small over a long episode (same result).
        keys = keys[self.counts.reshape(-1)[keys // self._levels] < cfg.min_points_per_cell]
        if self._seen.size:
            pos = np.searchsorted(self._seen, keys)
            pos = np.minimum(pos, self._seen.size - 1)
            new = keys[self._seen[pos] != keys]
        else:
            new = keys
        if new.size:
            self._seen = np.union1d(self._seen, new)
            flat = new // self._levels
            np.add.at(self.counts.reshape(-1), flat, 1)
        # Cells that pass the point rule in this frame (sighting = the cell is in view and
        # has enough evidence so far).
        frame_cells = np.unique(cell)
        passing = frame_cells[self.counts.reshape(-1)[frame_cells] >= cfg.min_points_per_cell]
        self._recent.append(passing)
        if cfg.min_sightings <= 1:
            confirmed = passing
        else:
            allc = np.concatenate(list(self._recent))
            ids, n = np.unique(allc, return_counts=True)
            confirmed = ids[n >= cfg.min_sightings]
        flat_det = self.detected.reshape(-1)
        newly = confirmed[~flat_det[confirmed]]
        flat_det[newly] = True
        return newly


@dataclass(frozen=True)
class VoxelDetections:
    """What the voxel rule found, sparse (flat indices into the (K, H, W) category stack).

    Attributes:
        shape: (K, H, W).
        cells: sorted flat indices of the detected (category, cell) pairs.
        candidates: sorted flat indices of every (category, cell) holding at least one voxel
            labelled with that category (whatever its confidence, height or sightings): the
            only cells a projection of the same voxels can have marked.
        tentative: sorted flat indices of the (category, cell) pairs that pass the rule at
            ``tentative_confidence`` but are not in ``cells`` (empty when it is 0).
    """

    shape: tuple
    cells: np.ndarray
    candidates: np.ndarray
    tentative: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    def mask(self) -> np.ndarray:
        """(K, H, W) bool of the detected cells."""
        out = np.zeros(self.shape, bool)
        out.reshape(-1)[self.cells] = True
        return out


def _rule_inputs(points_m, category, confidence, sightings):
    """The rule's per-voxel inputs as (N, 3) and three (N,) arrays, or a ValueError."""
    pts = np.asarray(points_m).reshape(-1, 3)
    n = len(pts)
    category = np.asarray(category).reshape(-1)
    confidence = np.asarray(confidence).reshape(-1)
    sightings = np.asarray(sightings).reshape(-1)
    if not category.shape == confidence.shape == sightings.shape == (n,):
        raise ValueError(f'{n} points but {category.shape} categories, {confidence.shape} '
                         f'confidences and {sightings.shape} sightings')
    return pts, category, confidence, sightings


def detect_voxel_cells(points_m: np.ndarray, category: np.ndarray, confidence: np.ndarray,
                       sightings: np.ndarray, geometry: MapGeometry, n_categories: int,
                       cfg: DetectionConfig = LEARNED_DETECTION) -> VoxelDetections:
    """The voxel rule (module doc) on a labelled voxel cloud; O(voxels), not O(map).

    ``points_m`` (N,3) voxel positions in the map frame (metres, z above the floor; one row
    per distinct voxel of side ``cfg.voxel_m``), ``category`` (N,) index into the map's
    category channels (-1: no object category), ``confidence`` (N,) in [0, 1], ``sightings``
    (N,) frames each voxel was observed in.
    """
    pts, category, confidence, sightings = _rule_inputs(points_m, category, confidence,
                                                        sightings)
    n = len(pts)
    H, W = geometry.shape
    shape = (int(n_categories), H, W)
    empty = np.zeros(0, np.int64)
    if n == 0:
        return VoxelDetections(shape, empty, empty)
    # Only voxels of an object category can count (most of a cloud is floor and walls):
    # they are selected first, and only they are converted.
    sel = np.flatnonzero((category >= 0) & (category < n_categories))
    pts, category = pts[sel].astype(np.float64), category[sel].astype(np.int64)
    confidence = confidence[sel].astype(np.float64)
    sightings = sightings[sel].astype(np.int64)
    rows, cols = geometry.world_to_cell(pts[:, 0], pts[:, 1])
    labelled = geometry.contains(rows, cols) & np.isfinite(pts).all(axis=1)
    flat = (category * H + rows) * W + cols
    base = labelled & in_height_band(pts[:, 2], cfg) & (sightings >= cfg.min_sightings)
    ids, counts = np.unique(flat[base & (confidence >= cfg.min_confidence)], return_counts=True)
    cells = ids[counts >= cfg.min_points_per_cell]
    tentative = empty
    if cfg.tentative_confidence > 0:
        ids, counts = np.unique(flat[base & (confidence >= cfg.tentative_confidence)],
                                return_counts=True)
        tentative = np.setdiff1d(ids[counts >= cfg.min_points_per_cell], cells,
                                 assume_unique=True)
    return VoxelDetections(shape, cells, np.unique(flat[labelled]), tentative)


def category_cells(flat: np.ndarray, shape, channel: int) -> Tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the cells of category ``channel`` (0-based among the categories)
    among ``flat``, sorted flat indices into the (K, H, W) stack ``shape``."""
    _, H, W = shape
    flat = np.asarray(flat, np.int64)
    lo, hi = np.searchsorted(flat, [channel * H * W, (channel + 1) * H * W])
    return np.divmod(flat[lo:hi] - channel * H * W, W)


def confirm_objects(semantic: SemanticMap, detections: VoxelDetections) -> SemanticMap:
    """``semantic`` (the projection of the same voxels) with every category cell that is not
    detected zeroed, in place (returned for chaining); O(voxels). Free space and obstacles
    are untouched."""
    objects = semantic.data[FIRST_CATEGORY_CHANNEL:]
    if tuple(detections.shape) != objects.shape:
        raise ValueError(f'detections {detections.shape} do not match the map {objects.shape}')
    drop = np.setdiff1d(detections.candidates, detections.cells, assume_unique=True)
    if objects.flags.c_contiguous:
        objects.reshape(-1)[drop] = 0.0
    else:                                   # a window view of a larger map
        objects.flat[drop] = 0.0
    return semantic


def confirmed_cells(semantic, detections: VoxelDetections):
    """The object cells ``confirm_objects`` would leave set, without touching the map:
    ``(flat, values)``, the sorted flat indices into the (K, H, W) category stack of the
    detected (category, cell) pairs whose value in ``semantic`` is > 0, and those (M,)
    float32 values. O(detections), not O(map). ``semantic``: a ``SemanticMap``, or a
    ``LiveProjection`` (its ``category_values``: no dense map needed)."""
    flat = np.asarray(detections.cells, np.int64)
    if hasattr(semantic, 'category_values'):
        shape = (len(semantic.categories),) + tuple(semantic.geometry.shape)
        if tuple(detections.shape) != shape:
            raise ValueError(f'detections {detections.shape} do not match the map {shape}')
        values = semantic.category_values(flat)
        keep = values > 0
        return flat[keep], values[keep]
    objects = semantic.data[FIRST_CATEGORY_CHANNEL:]
    if tuple(detections.shape) != objects.shape:
        raise ValueError(f'detections {detections.shape} do not match the map {objects.shape}')
    values = (objects.reshape(-1)[flat] if objects.flags.c_contiguous
              else objects.flat[flat]).astype(np.float32)
    keep = values > 0
    return flat[keep], values[keep]


def target_within(semantic: SemanticMap, target: str, xy_m, radius_m: float,
                  threshold: float = 0.5) -> bool:
    """Whether ``semantic`` holds a ``target`` cell (value > ``threshold``) within
    ``radius_m`` (Euclidean, cell centres) of ``xy_m``: the re-check before a stop."""
    rr, cc = np.nonzero(semantic.category(target) > threshold)
    if rr.size == 0:
        return False
    x, y = semantic.geometry.cell_to_world(rr, cc)
    d2 = (np.asarray(x) - xy_m[0]) ** 2 + (np.asarray(y) - xy_m[1]) ** 2
    return bool(d2.min() <= radius_m ** 2)


class LiveDetections:
    """``detect_voxel_cells`` of a voxel cloud whose rows change a few at a time, kept up to
    date in O(rows changed) instead of O(cloud) per call (segmentation_node, the learned
    mapper).

    ``sync(points_m, category, confidence, sightings, geometry, rows=None)`` takes the whole
    cloud (row ``i`` the same voxel as at the previous call, new voxels appended) and returns
    what ``detect_voxel_cells`` returns for the same arguments. Each row is reduced to what
    the rule reads of it: the flat (category, cell) key it votes for (-1: none) and a level
    (0: a candidate only, 1: passes at ``tentative_confidence``, 2: passes), and per key the
    voxels of each level are counted. ``rows`` names the rows below the previous call's row
    count that may have changed since that call (any superset will do; new rows are always
    read); ``None`` re-reads every row (an O(N) pass, still only the changed rows are
    recounted). A new geometry, fewer rows than before or ``reset()`` start from scratch.
    ``category_of``: a callable from (M,) ints to (M,) category indices (e.g.
    ``category_index`` of a category set); with it, ``sync`` takes the raw segmentation
    labels and converts only the rows it reads.
    """

    def __init__(self, n_categories: int, cfg: DetectionConfig = LEARNED_DETECTION,
                 category_of: Optional[Callable[[np.ndarray], np.ndarray]] = None):
        from goal_core.perception.voxel_map import KeyIndex
        self._index_type = KeyIndex
        self.k = int(n_categories)
        self.cfg = cfg
        self.category_of = category_of
        self.rebuilds = 0
        self.reset()

    def reset(self) -> None:
        self.geometry: Optional[MapGeometry] = None
        self._n = 0

    def _rebuild(self, geometry: MapGeometry) -> None:
        self.geometry = geometry
        H, W = geometry.shape                       # per row: flat (category, cell) or -1
        self._key = np.zeros(0, np.int32 if self.k * H * W < 2 ** 31 else np.int64)
        self._level = np.zeros(0, np.uint8)
        self._index = self._index_type(1024)        # key -> slot
        self._slot_keys = np.zeros(0, np.int64)
        self._counts = np.zeros((3, 0), np.int32)   # per slot: voxels at level >= 0, 1, 2
        self._order = np.zeros(0, np.int64)         # slots sorted by key
        self._n = 0
        self.rebuilds += 1

    def _read(self, points_m, category, confidence, sightings, rows):
        """(key, level) of ``rows`` (the rule of ``detect_voxel_cells``)."""
        cfg, (H, W) = self.cfg, self.geometry.shape
        key = np.full(len(rows), -1, np.int64)
        level = np.zeros(len(rows), np.uint8)
        cat = category[rows]
        if self.category_of is not None:
            cat = np.asarray(self.category_of(cat))
        obj = np.flatnonzero((cat >= 0) & (cat < self.k))
        if not obj.size:
            return key, level
        r = rows[obj]
        pts = points_m[r].astype(np.float64)
        prow, pcol = self.geometry.world_to_cell(pts[:, 0], pts[:, 1])
        ok = self.geometry.contains(prow, pcol) & np.isfinite(pts).all(axis=1)
        flat = (cat[obj].astype(np.int64) * H + prow) * W + pcol
        key[obj[ok]] = flat[ok]
        base = ok & in_height_band(pts[:, 2], cfg) & (sightings[r] >= cfg.min_sightings)
        conf = confidence[r].astype(np.float64)
        lvl = np.where(base & (conf >= cfg.min_confidence), 2,
                       np.where(base & (cfg.tentative_confidence > 0)
                                & (conf >= cfg.tentative_confidence), 1, 0))
        level[obj] = lvl
        return key, level

    def _count(self, key: np.ndarray, level: np.ndarray, sign: int) -> None:
        sel = key >= 0
        key, level = key[sel], level[sel]
        if not key.size:
            return
        slots = self._index.lookup(key)
        fresh = np.unique(key[slots < 0])
        if fresh.size:
            s0 = len(self._slot_keys)
            new_slots = np.arange(s0, s0 + fresh.size)
            self._index.insert_absent(fresh, new_slots)
            sorted_keys = self._slot_keys[self._order]
            self._order = np.insert(self._order, np.searchsorted(sorted_keys, fresh), new_slots)
            self._slot_keys = np.concatenate([self._slot_keys, fresh])
            self._counts = np.concatenate([self._counts, np.zeros((3, fresh.size), np.int32)],
                                          axis=1)
            slots = self._index.lookup(key)
        for lv in range(3):
            at = slots[level >= lv] if lv else slots
            np.add.at(self._counts[lv], at, sign)

    def sync(self, points_m: np.ndarray, category: np.ndarray, confidence: np.ndarray,
             sightings: np.ndarray, geometry: MapGeometry,
             rows: Optional[np.ndarray] = None) -> VoxelDetections:
        pts, category, confidence, sightings = _rule_inputs(points_m, category, confidence,
                                                            sightings)
        n = len(pts)
        if self.geometry is None or self.geometry != geometry or n < self._n:
            self._rebuild(geometry)
            rows = None
        m = self._n
        if rows is None:
            look = np.arange(m)
        else:
            look = np.asarray(rows, np.int64).reshape(-1)
            look = np.unique(look[(look >= 0) & (look < m)])
        key, level = self._read(pts, category, confidence, sightings, look)
        moved = (key != self._key[look]) | (level != self._level[look])
        look, key, level = look[moved], key[moved], level[moved]
        self._count(self._key[look], self._level[look], -1)
        self._key[look], self._level[look] = key, level
        self._count(key, level, +1)
        if n > m:
            key, level = self._read(pts, category, confidence, sightings, np.arange(m, n))
            self._count(key, level, +1)
            reserve_rows(self, ('_key', '_level'), m, n)
            self._key[m:n], self._level[m:n] = key, level
        self._n = n
        return self.detections()

    def detections(self) -> VoxelDetections:
        """``VoxelDetections`` of the rows synced last."""
        H, W = self.geometry.shape
        keys = self._slot_keys[self._order]
        counts = self._counts[:, self._order]
        need = self.cfg.min_points_per_cell
        cells = keys[counts[2] >= need]
        tentative = np.zeros(0, np.int64)
        if self.cfg.tentative_confidence > 0:
            tentative = keys[(counts[1] >= need) & (counts[2] < need)]
        return VoxelDetections((self.k, H, W), cells, keys[counts[0] > 0], tentative)
