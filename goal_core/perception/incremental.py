"""Bounded-cost segmentation of a growing voxel cloud: only windows around unlabelled voxels.

GOAL re-segments the whole accumulated cloud every few steps, so its cost grows with the
explored area. Here a segmentation *pass* works on a window instead:

1. the cloud's voxels are binned into vertical xy columns of ``cell_m`` (all heights);
2. *dirty* columns hold at least one voxel that has never been labelled (a voxel that
   appeared since the last pass);
3. the *update* set is every voxel of the chosen dirty columns (older voxels there are
   re-labelled too, now with more context); the *context* set adds the columns within
   ``context_m`` around them, so the network sees the neighbourhood it was trained on;
4. the network runs on the context set only and its softmax is fused into the update set
   (running mean of the class probabilities, the newest pass weighing at least
   ``1 / max_fusion_weight``).

When the context of all dirty columns exceeds ``max_context_voxels`` the pass takes the
dirty columns around the newest voxel and leaves the rest for the next pass, so the cost
of one pass is bounded by the budget (plus one column ring), not by the map size.

Numpy only; the segmenter is anything with ``probabilities(points, colors) -> (N, C)``
or, failing that, ``segment(points, colors) -> Segmentation`` (its labels become one-hot
probabilities scaled by the confidence).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable, Optional, Tuple

import numpy as np

from goal_core.perception.fused import FUSED_DTYPE, decode_fused, encode_fused
from goal_core.perception.labels import NUM_CLASSES
from goal_core.rows import reserve_rows


@dataclass(frozen=True)
class IncrementalConfig:
    """Defaults were chosen on a val house (1000001, 200 agent steps, 320x240 points):
    about 3.6k voxels through the network per agent step (segmenting every 5 frames, one
    pass per call), flat along the trajectory, i.e. ~21 ms of one idle CPU core at the
    UNet's ~6 us per voxel; the budget caps a pass at 24k voxels whatever the map size.

    Attributes:
        cell_m: xy size of the columns that windows are made of (metres).
        context_m: ring of context columns around the updated ones (metres; the sparse
            UNet's receptive field is about a metre).
        max_context_voxels: budget of one pass (voxels fed to the network).
        max_fusion_weight: a voxel's stored probability counts as at most this many
            passes, so later passes (with more context) keep changing it.
        min_new_voxels: a column is segmented once it holds this many unlabelled voxels
            (a few stray voxels at the edge of the view do not cost a window) ...
        max_wait_frames: ... or once its oldest unlabelled voxel is this many frames old
            (``newest`` units; the newest voxel of the cloud defines "now").
        fuse_context: fuse the network's output into every voxel of the context set, not
            only the updated columns: voxels labelled early (from a partial view) are then
            re-labelled whenever a later window reaches them, at no extra network cost
            (VAL, 12 houses: 66 % of the detectable targets found at 3 % false-target
            pairs against 60 % at 5 % without it; ~15 % more CPU per pass for the larger
            fusion; ``benchmarks/results/detection_rule_val.md``, session 18).
    """

    cell_m: float = 0.5
    context_m: float = 0.5
    max_context_voxels: int = 24_000
    max_fusion_weight: int = 4
    min_new_voxels: int = 32
    max_wait_frames: int = 25
    fuse_context: bool = True

    def __post_init__(self):
        if not self.cell_m > 0 or self.context_m < 0:
            raise ValueError('cell_m must be > 0 and context_m >= 0')
        if self.min_new_voxels < 1 or self.max_wait_frames < 0:
            raise ValueError('min_new_voxels must be >= 1 and max_wait_frames >= 0')
        if self.max_context_voxels < 1 or self.max_fusion_weight < 1:
            raise ValueError('max_context_voxels and max_fusion_weight must be >= 1')

    def changed_settings(self) -> dict:
        """The fields that differ from ``FIRST_PASS_SETTINGS`` (sorted; empty when none):
        what keys learned-mode records and benchmark caches by the passes that made them."""
        import dataclasses
        return {k: v for k, v in sorted(dataclasses.asdict(self).items())
                if FIRST_PASS_SETTINGS.get(k) != v}

    @classmethod
    def from_strings(cls, items) -> 'IncrementalConfig':
        """The defaults with ``KEY=VALUE`` overrides (benchmark command lines), e.g.
        ``['context_m=1.0', 'fuse_context=true']``; an unknown key or bad value raises."""
        import dataclasses
        kinds = {f.name: str(f.type) for f in dataclasses.fields(cls)}
        over = {}
        for item in items:
            key, sep, value = str(item).partition('=')
            if not sep or key not in kinds:
                raise ValueError(f'{item!r}: expected KEY=VALUE with KEY one of {sorted(kinds)}')
            if 'bool' in kinds[key]:
                if value.lower() not in ('0', '1', 'true', 'false'):
                    raise ValueError(f'{item!r}: expected true/false')
                over[key] = value.lower() in ('1', 'true')
            else:
                over[key] = (float if 'float' in kinds[key] else int)(value)
        return cls(**over)


#: The incremental passes every learned-mode record and benchmark cache was made with
#: before session 18 (a field added since then appears at the value that reproduces them).
FIRST_PASS_SETTINGS = {'cell_m': 0.5, 'context_m': 0.5, 'max_context_voxels': 24_000,
                       'max_fusion_weight': 4, 'min_new_voxels': 32, 'max_wait_frames': 25,
                       'fuse_context': False}


@dataclass(frozen=True)
class Window:
    """Row indices of one pass: ``context`` (fed to the network, sorted) and ``update``
    (fused; a subset of ``context``), plus ``n_dirty_left``: unlabelled voxels left over."""

    context: np.ndarray
    update: np.ndarray
    n_dirty_left: int


@dataclass(frozen=True)
class PassStats:
    """What one ``segment_pass`` did (``elapsed_s``: wall time, network included)."""

    n_context: int
    n_updated: int
    n_dirty_left: int
    elapsed_s: float
    updated: np.ndarray = None   # rows fused (``Window.update``)


def _columns(xyz: np.ndarray, cell_m: float) -> np.ndarray:
    """(N,) int64 column key of each point (xy cell, packed)."""
    c = np.floor(np.asarray(xyz)[:, :2] / cell_m).astype(np.int64) + (1 << 30)
    return (c[:, 0] << 31) | c[:, 1]


def _dilate(keys: np.ndarray, r: int) -> np.ndarray:
    """Column keys within Chebyshev distance ``r`` of ``keys`` (unique)."""
    if r <= 0:
        return np.unique(keys)
    d = np.arange(-r, r + 1, dtype=np.int64)
    off = ((d[:, None] << 31) + d[None, :]).ravel()
    return np.unique((keys[:, None] + off[None, :]).ravel())


def plan_window(xyz: np.ndarray, dirty: np.ndarray, newest: np.ndarray,
                cfg: IncrementalConfig = IncrementalConfig(),
                force: bool = False) -> Optional[Window]:
    """The next pass over a cloud, or None when no column is due (``force``: every column
    with a dirty voxel is due, whatever ``min_new_voxels`` and ``max_wait_frames`` say).

    ``xyz`` (N,3) voxel positions (metres), ``dirty`` (N,) bool never-labelled voxels,
    ``newest`` (N,) int priority (e.g. the frame a voxel first appeared in; the window
    grows around the largest value when the budget forces a choice).
    """
    dirty_rows = np.flatnonzero(dirty)
    if len(dirty_rows) == 0:
        return None
    col = _columns(xyz, cfg.cell_m)
    r = int(np.ceil(cfg.context_m / cfg.cell_m - 1e-9))
    dirty_cols, inv, n_new = np.unique(col[dirty_rows], return_inverse=True,
                                       return_counts=True)
    if not force and (cfg.min_new_voxels > 1):
        oldest = np.full(len(dirty_cols), np.iinfo(np.int64).max)
        np.minimum.at(oldest, inv.reshape(-1), newest[dirty_rows].astype(np.int64))
        now = int(np.max(newest))
        due = (n_new >= cfg.min_new_voxels) | (oldest <= now - cfg.max_wait_frames)
        dirty_cols = dirty_cols[due]
        if len(dirty_cols) == 0:
            return None
    chosen = dirty_cols
    context_cols = _dilate(chosen, r)
    in_ctx = np.isin(col, context_cols)
    if in_ctx.sum() > cfg.max_context_voxels:
        seed = col[dirty_rows[np.argmax(newest[dirty_rows])]]
        sx, sy = seed >> 31, seed & ((1 << 31) - 1)
        dx = np.abs((dirty_cols >> 31) - sx)
        dy = np.abs((dirty_cols & ((1 << 31) - 1)) - sy)
        cheb = np.maximum(dx, dy)
        for h in (8, 6, 4, 3, 2, 1, 0):
            chosen = dirty_cols[cheb <= h]
            context_cols = _dilate(chosen, r)
            in_ctx = np.isin(col, context_cols)
            if in_ctx.sum() <= cfg.max_context_voxels:
                break
    context = np.flatnonzero(in_ctx)
    update = context if cfg.fuse_context else context[np.isin(col[context], chosen)]
    left = int(len(dirty_rows) - np.count_nonzero(dirty[update]))
    return Window(context, update, left)


def segmenter_probabilities(segmenter, points: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """(N, NUM_CLASSES) float32 class probabilities from any segmenter (see module doc)."""
    if hasattr(segmenter, 'probabilities'):
        return np.asarray(segmenter.probabilities(points, colors), dtype=np.float32)
    seg = segmenter.segment(points, colors)
    lab = np.asarray(seg.labels, np.int64)
    conf = np.clip(np.asarray(seg.confidence, np.float32), 0.0, 1.0)
    rest = (1.0 - conf) / (NUM_CLASSES - 1)
    prob = np.repeat(rest[:, None], NUM_CLASSES, axis=1)
    ok = (lab >= 0) & (lab < NUM_CLASSES)
    prob[np.flatnonzero(ok), lab[ok]] = conf[ok]
    prob[~ok] = 0.0
    return prob


def fuse(prob_store: np.ndarray, count_store: np.ndarray, rows: np.ndarray,
         prob: np.ndarray, max_weight: int) -> None:
    """Running mean of ``prob`` (len(rows), C) into ``prob_store[rows]`` (in place);
    ``count_store[rows]`` (passes that labelled the voxel) goes up by one."""
    n = np.minimum(count_store[rows].astype(np.float32), max_weight)[:, None]
    prob_store[rows] = encode_fused((decode_fused(prob_store[rows]) * n + prob) / (n + 1.0),
                                    prob_store.dtype)
    count_store[rows] = np.minimum(count_store[rows].astype(np.int64) + 1,
                                   np.iinfo(count_store.dtype).max)


def segment_pass(segmenter, xyz: np.ndarray, rgb: np.ndarray, prob_store: np.ndarray,
                 count_store: np.ndarray, newest: np.ndarray,
                 cfg: IncrementalConfig = IncrementalConfig(),
                 force: bool = False) -> Optional[PassStats]:
    """One bounded pass: plan a window over the never-labelled voxels (``count_store == 0``),
    run ``segmenter`` on its context and fuse into its update rows. None if nothing to do.

    ``xyz`` (N,3) metres and ``rgb`` (N,3) uint8 per voxel; ``prob_store`` (N, C) and
    ``count_store`` (N,) are updated in place (views into the caller's storage).
    """
    t0 = time.perf_counter()
    win = plan_window(xyz, count_store == 0, newest, cfg, force)
    if win is None:
        return None
    prob = segmenter_probabilities(segmenter, xyz[win.context], rgb[win.context])
    pos = np.searchsorted(win.context, win.update)
    fuse(prob_store, count_store, win.update, prob[pos], cfg.max_fusion_weight)
    return PassStats(len(win.context), len(win.update), win.n_dirty_left,
                     time.perf_counter() - t0, win.update)


class IncrementalSegmenter:
    """Bounded-cost labels for a stream of growing clouds.

    Two ways to feed it:

    * ``observe(points, colors)`` with only the voxels a frame added or changed (e.g.
      ``goal/cloud/updates``), then ``run_pass()`` whenever there is time, and
      ``lookup(points)`` for the labels; the network only ever sees windows around voxels
      not labelled before (``segment_pass``), so a pass costs at most the budget whatever
      the cloud size. The three are thread-safe: ``run_pass`` may run in a worker thread
      while ``observe`` and ``lookup`` go on (the network runs outside the lock, and its
      result is fused into the voxels by key, so voxels added meanwhile wait for the next
      pass);
    * ``segment(points, colors)`` with the whole accumulated cloud (a drop-in for
      ``Segmenter.segment``): observe + up to ``max_passes`` passes + lookup.

    Every point gets its voxel's fused label and confidence (-1 / 0 for voxels still
    waiting for a pass). ``n_passes`` / ``n_segmented`` count the passes and the voxels fed
    to the network so far. ``label_version`` goes up whenever a voxel that had a label may
    have a different one (a pass, an eviction, a reset): between two changes of it, a voxel's
    label and confidence stay what ``lookup`` gave. ``relabelled_since(version)`` names the
    voxels whose labels the passes after ``version`` set, so a reader can look up only those.
    """

    LOG_PASSES = 32      # passes whose relabelled voxels ``relabelled_since`` remembers

    def __init__(self, segmenter, cfg: IncrementalConfig = IncrementalConfig(),
                 voxel_size_m: float = 0.05, max_voxels: int = 1_500_000, max_passes: int = 1):
        from goal_core.perception.voxel_map import VoxelHashMap
        if max_passes < 1:
            raise ValueError('max_passes must be >= 1')
        self.segmenter = segmenter
        self.cfg = cfg
        self.max_passes = int(max_passes)
        self.voxels = VoxelHashMap(voxel_size_m, max_voxels, n_prob_classes=NUM_CLASSES)
        self.calls = 0
        self.n_passes = 0
        self.n_segmented = 0
        self.label_version = 0
        self._lock = threading.Lock()
        # (label_version after a change, (K,3) int64 voxel indices it relabelled, or None
        # when the change cannot be named per voxel: a reset or an eviction)
        self._log = deque(maxlen=self.LOG_PASSES)

    def _bump(self, relabelled: Optional[np.ndarray]) -> None:
        """A label change (under the lock): ``label_version`` up, logged."""
        self.label_version += 1
        self._log.append((self.label_version, relabelled))

    def reset(self) -> None:
        with self._lock:
            self.voxels.clear()
            self.calls = 0
            self._bump(None)

    def relabelled_since(self, version: int) -> Optional[np.ndarray]:
        """(K, 3) int64 voxel indices (``floor(point / voxel_size_m)``) of every voxel whose
        label or confidence a change after ``version`` may have set (a voxel may appear more
        than once), up to the current ``label_version``; ``None`` when that cannot be said
        (a reset or an eviction came since, or the change is older than the last
        ``LOG_PASSES``): then every voxel may differ. Empty when nothing changed."""
        with self._lock:
            now = self.label_version
            if version == now:
                return np.zeros((0, 3), np.int64)
            if version > now:
                return None
            entries = [(v, ijk) for v, ijk in self._log if v > version]
        if len(entries) != now - version or \
                any(ijk is None for _, ijk in entries):
            return None
        return np.concatenate([ijk for _, ijk in entries])

    def __len__(self) -> int:
        return self.voxels.n

    def observe(self, points: np.ndarray, colors: np.ndarray) -> int:
        """Merge (N,3) map-frame points (metres) with (N,3) uint8 colours as one frame;
        returns how many voxels are still waiting for their first label."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        colors = np.asarray(colors).reshape(-1, 3)
        if len(points) != len(colors):
            raise ValueError(f'{len(points)} points but {len(colors)} colours')
        finite = np.isfinite(points).all(axis=1)
        with self._lock:
            if finite.any():
                merged = self.voxels.merge(points[finite], colors[finite].astype(np.float64),
                                           self.calls)
                if merged.n_evicted:
                    self._bump(None)            # rows moved and evicted voxels lost labels
            self.calls += 1
            return int(np.count_nonzero(self.voxels.seg_count[:self.voxels.n] == 0))

    def run_pass(self, force: bool = False) -> Optional[PassStats]:
        """One bounded pass (``segment_pass``'s window rule); None when nothing is due."""
        from goal_core.perception.voxel_map import unpack_keys
        t0 = time.perf_counter()
        with self._lock:
            vox = self.voxels
            n = vox.n
            xyz = vox.xyz[:n]
            win = plan_window(xyz, vox.seg_count[:n] == 0, vox.first_seen[:n], self.cfg, force)
            if win is None:
                return None
            pts = xyz[win.context]
            rgb = np.clip(np.rint(vox.rgb[win.context]), 0, 255).astype(np.uint8)
            keys = vox.keys[win.update].copy()
            pos = np.searchsorted(win.context, win.update)
        prob = segmenter_probabilities(self.segmenter, pts, rgb)[pos]
        with self._lock:
            vox = self.voxels
            rows = vox.lookup(keys)          # rows may have moved (eviction) or gone
            ok = rows >= 0
            rows, prob = rows[ok], prob[ok]
            fuse(vox.seg_prob, vox.seg_count, rows, prob, self.cfg.max_fusion_weight)
            fused = decode_fused(vox.seg_prob[rows])
            best = fused.max(axis=1)
            vox.seg_label[rows] = np.where(best > 0, fused.argmax(axis=1), -1).astype(np.int16)
            vox.seg_conf[rows] = best
            self._bump(unpack_keys(vox.keys[rows]))
            self.n_passes += 1
            self.n_segmented += len(pts)
        return PassStats(len(pts), len(rows), win.n_dirty_left, time.perf_counter() - t0, rows)

    def lookup(self, points: np.ndarray):
        """(labels (N,) int64, confidence (N,) float32) of the voxels of (N,3) points."""
        from goal_core.perception.voxel_map import pack_keys
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        labels = np.full(len(points), -1, np.int64)
        conf = np.zeros(len(points), np.float32)
        finite = np.flatnonzero(np.isfinite(points).all(axis=1))
        if len(finite) == 0:
            return labels, conf
        with self._lock:
            vox = self.voxels
            rows = vox.lookup(pack_keys(np.floor(points[finite] / vox.voxel_size_m)
                                        .astype(np.int64)))
            ok = rows >= 0
            labels[finite[ok]] = vox.seg_label[rows[ok]]
            conf[finite[ok]] = vox.seg_conf[rows[ok]]
        return labels, conf

    def segment(self, points: np.ndarray, colors: np.ndarray):
        """Label (N,3) map-frame points (metres) with (N,3) uint8 colours -> ``Segmentation``."""
        from goal_core.perception.segmenter import Segmentation
        t0 = time.perf_counter()
        self.observe(points, colors)
        for _ in range(self.max_passes):
            stats = self.run_pass()
            if stats is None or stats.n_dirty_left == 0:
                break
        labels, conf = self.lookup(points)
        return Segmentation(labels.astype(np.int16), conf, time.perf_counter() - t0)


class RowSegmenter:
    """Bounded-cost labels for the rows of a voxel store that the caller keeps (e.g.
    segmentation_node's ``CloudStore``): ``IncrementalSegmenter``'s passes without a voxel
    map of its own.

    ``IncrementalSegmenter`` merges every update into its own hash map of voxels (key,
    running-mean position and colour, frame counters, hash index: ~110 B per voxel besides
    the fused probabilities), a second copy of what the store already holds. Here row ``i``
    *is* the store's row ``i``: positions and colours are read from the store when a pass
    runs (``rows_of``), and only the labelling state is kept per row: the fused class
    probabilities (``NUM_CLASSES`` bytes, ``goal_core.perception.fused``), the passes that
    labelled the row and the message it appeared in (the window's priority): 30 bytes.
    Labels and confidences are derived from the probabilities when read (``labels_of``).

    The store's rows must only be appended (``observe(n_rows)`` after each message); a
    rebuild that moves rows is told with ``remap`` (labels follow their voxels), a clear
    with ``reset``. Thread-safe in the node's pattern: a worker runs ``run_pass`` while the
    executor changes the store. Whoever changes the rows ``rows_of`` reads holds ``lock``
    while doing it and while telling this segmenter; ``rows_of`` is called under it, the
    network outside it, and a pass whose rows were remapped or reset meanwhile is dropped.

    ``label_version`` and ``relabelled_since`` play the part they play in
    ``IncrementalSegmenter``, with store rows instead of voxel indices.
    """

    LOG_PASSES = 32
    CHUNK_ROWS = 65_536      # rows converted per block in ``labels_of`` (bounded temporaries)

    def __init__(self, segmenter, cfg: IncrementalConfig = IncrementalConfig()):
        self.segmenter = segmenter
        self.cfg = cfg
        self.lock = threading.RLock()
        self.label_version = 0
        self.generation = 0          # goes up with every reset and remap
        self.n_passes = 0
        self.n_segmented = 0
        self._log = deque(maxlen=self.LOG_PASSES)    # (label_version, rows or None)
        self.reset()

    def reset(self) -> None:
        """Forget every row (the store was cleared)."""
        with self.lock:
            self._n = 0
            self.calls = 0
            self._prob = np.zeros((0, NUM_CLASSES), FUSED_DTYPE)
            self._count = np.zeros(0, np.uint16)      # passes that labelled the row
            self._first = np.zeros(0, np.int32)       # message the row appeared in
            self.generation += 1
            self._bump(None)

    def __len__(self) -> int:
        return self._n

    def _bump(self, rows: Optional[np.ndarray]) -> None:
        self.label_version += 1
        self._log.append((self.label_version, rows))

    def observe(self, n_rows: int) -> None:
        """The store now holds ``n_rows`` rows; those beyond the previous count are new
        voxels, unlabelled, first seen in this message."""
        n_rows = int(n_rows)
        with self.lock:
            if n_rows < self._n:
                raise ValueError(f'{n_rows} rows after {self._n}: rows are only appended '
                                 '(tell a rebuild with remap, a clear with reset)')
            reserve_rows(self, ('_prob', '_count', '_first'), self._n, n_rows)
            self._first[self._n:n_rows] = min(self.calls, np.iinfo(np.int32).max)
            self._n = n_rows
            self.calls += 1

    def remap(self, old_rows: np.ndarray) -> None:
        """The store was rebuilt: its new row ``i`` holds the voxel of old row
        ``old_rows[i]`` (-1: a voxel new in this message). Labels follow their voxels."""
        old_rows = np.asarray(old_rows, np.int64).reshape(-1)
        with self.lock:
            keep = (old_rows >= 0) & (old_rows < self._n)
            src = old_rows[keep]
            n = len(old_rows)
            prob = np.zeros((n, NUM_CLASSES), FUSED_DTYPE)
            count = np.zeros(n, np.uint16)
            first = np.full(n, min(self.calls, np.iinfo(np.int32).max), np.int32)
            prob[keep], count[keep], first[keep] = self._prob[src], self._count[src], \
                self._first[src]
            self._prob, self._count, self._first, self._n = prob, count, first, n
            self.calls += 1
            self.generation += 1
            self._bump(None)

    def relabelled_since(self, version: int) -> Optional[np.ndarray]:
        """(K,) int64 rows (a row may appear more than once) whose label or confidence a
        change after ``version`` may have set, up to the current ``label_version``; ``None``
        when that cannot be said (a reset or remap came since, or the change is older than
        the last ``LOG_PASSES``). Empty when nothing changed."""
        with self.lock:
            now = self.label_version
            if version == now:
                return np.zeros(0, np.int64)
            if version > now:
                return None
            entries = [rows for v, rows in self._log if v > version]
        if len(entries) != now - version or any(r is None for r in entries):
            return None
        return np.concatenate(entries).astype(np.int64)

    def run_pass(self, rows_of: Callable[[], Tuple[np.ndarray, np.ndarray]],
                 force: bool = False) -> Optional[PassStats]:
        """One bounded pass (``plan_window``'s rule over the rows never labelled); None when
        nothing is due. ``rows_of()`` -> (xyz (N, 3) float32 metres, rgb (N, 3) uint8) of
        the store's rows (views will do), called under ``lock``; rows beyond what
        ``observe`` was told are not read."""
        t0 = time.perf_counter()
        with self.lock:
            xyz, rgb = rows_of()
            n = min(self._n, len(xyz), len(rgb))
            if n == 0:
                return None
            win = plan_window(xyz[:n], self._count[:n] == 0, self._first[:n], self.cfg, force)
            if win is None:
                return None
            pts = np.asarray(xyz[win.context], np.float32)
            cols = np.asarray(rgb[win.context], np.uint8)
            rows = win.update.astype(np.int64)
            pos = np.searchsorted(win.context, win.update)
            generation = self.generation
        prob = segmenter_probabilities(self.segmenter, pts, cols)[pos]
        with self.lock:
            if self.generation != generation:     # rows moved meanwhile: labels dropped
                return PassStats(len(pts), 0, win.n_dirty_left, time.perf_counter() - t0,
                                 np.zeros(0, np.int64))
            fuse(self._prob, self._count, rows, prob, self.cfg.max_fusion_weight)
            self._bump(rows)
            self.n_passes += 1
            self.n_segmented += len(pts)
        return PassStats(len(pts), len(rows), win.n_dirty_left, time.perf_counter() - t0, rows)

    def labels_of(self, rows: Optional[np.ndarray] = None):
        """(labels (K,) int16, confidence (K,) float32) of ``rows`` (every row by default):
        the most probable class of the fused probabilities and its probability, -1 / 0 for
        rows no pass has labelled yet (and rows beyond the store's)."""
        with self.lock:
            n = self._n
            rows = np.arange(n) if rows is None else np.asarray(rows, np.int64).reshape(-1)
            labels = np.full(len(rows), -1, np.int16)
            conf = np.zeros(len(rows), np.float32)
            ok = np.flatnonzero((rows >= 0) & (rows < n))
            for i in range(0, len(ok), self.CHUNK_ROWS):
                at = ok[i:i + self.CHUNK_ROWS]
                r = rows[at]
                prob = decode_fused(self._prob[r])
                best = prob.max(axis=1)
                good = (best > 0) & (self._count[r] > 0)
                labels[at] = np.where(good, prob.argmax(axis=1), -1)
                conf[at] = np.where(good, best, 0.0)
        return labels, conf
