"""The receiving side of an incremental cloud: voxels keyed by their 5 cm cell, replaced by a
full cloud, updated by the new/changed voxels of each frame (``goal/cloud/updates``).

An update costs O(voxels in the message): rows are appended and found through a hash index
over the store's own key column (``goal_core.perception.voxel_map.RowIndex``: 4 bytes a
slot), never re-sorted; a whole cloud rebuilds the store (O(cloud)). Pure numpy, no ROS
types. A voxel's mean position lies inside its cell, so the key of a published point is the
key of its voxel on the mapper's side.

Sightings (the detection rule's "observed in k frames", ``goal_core.agent.detection``): a
voxel is sighted by a message when the message says it was observed in that frame (an
update: every voxel in it) or when its value is new or changed (a whole cloud), at most
once per stamp: a whole cloud that repeats what an update of the same frame said, an
update replayed after an older whole cloud, or a copy of a message, adds nothing.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Optional

import numpy as np

from goal_core.perception.labels import NUM_CLASSES
from goal_core.perception.projection import xy_extent
from goal_core.perception.voxel_map import RowIndex
from goal_core.rows import reserve_rows

_OFFSET = 1 << 20


def voxel_keys(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(N,) int64 keys of the cells of (N, 3) points (+-52 km range at 5 cm)."""
    return cell_keys(np.floor(np.asarray(points, np.float64) / voxel_m).astype(np.int64))


def cell_keys(ijk: np.ndarray) -> np.ndarray:
    """(N,) int64 keys of (N, 3) integer cell indices (``floor(point / voxel_m)``)."""
    q = np.asarray(ijk, np.int64).reshape(-1, 3) + _OFFSET
    return (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]


@dataclass
class CloudSnapshot:
    """The store's content (copies, in the store's row order).

    Attributes:
        points: (N, 3) float32 metres.
        colors: (N, 3) uint8.
        labels: (N,) int64 or None when no message carried labels.
    """

    points: np.ndarray
    colors: np.ndarray
    labels: Optional[np.ndarray]
    sightings: Optional[np.ndarray] = None


@dataclass
class Changes:
    """The voxels of one message that were new or whose position or colour changed
    (de-duplicated; the input of an incremental segmenter): ``points`` (M, 3) float32
    metres, ``colors`` (M, 3) uint8; ``n_sighted``: voxels whose sightings went up;
    ``n_rows``: the store's rows after it (new rows are appended); ``rebuilt_from``: set
    when the message rebuilt the store (rows start over: ``RowSegmenter.remap``)."""

    points: np.ndarray
    colors: np.ndarray
    n_sighted: int = 0
    n_rows: int = 0                         # rows the store holds after the message
    rebuilt_from: Optional[np.ndarray] = None   # a rebuild: (n_rows,) int64 old row of
                                                # each new row, -1 for new voxels


SIGHTED = ('all', 'changed', 'none')


class CloudStore:
    """Voxel cloud kept up to date from full clouds and per-frame updates.

    ``version`` goes up with every message applied and every clear; ``rows_written_since``
    names the rows the messages after a version wrote, so a reader that keeps something per
    row (``LiveProjection``, ``LiveDetections``) looks at those rows only.
    """

    LOG_MESSAGES = 16    # messages whose written rows ``rows_written_since`` remembers

    def __init__(self, voxel_m: float = 0.05):
        self.voxel_m = float(voxel_m)
        self.version = 0
        # (version after a message, (M,) int32 rows it wrote, or None when its change cannot
        # be named per row: a clear or a rebuild)
        self._written = deque(maxlen=self.LOG_MESSAGES)
        self.clear()

    def _log(self, rows: Optional[np.ndarray]) -> None:
        self.version += 1
        self._written.append((self.version, None if rows is None else rows.astype(np.int32)))

    def rows_written_since(self, version: int) -> Optional[np.ndarray]:
        """(M,) int64 rows (a row may appear more than once) whose position, colour, label
        or sightings a message after ``version`` may have changed, new rows included, up to
        the current ``version``; ``None`` when that cannot be said (a clear or a rebuild
        came since, or the messages are older than the last ``LOG_MESSAGES``): then every
        row may differ. Empty when nothing was written."""
        if version == self.version:
            return np.zeros(0, np.int64)
        if version > self.version:
            return None
        entries = [rows for v, rows in self._written if v > version]
        if len(entries) != self.version - version or any(r is None for r in entries):
            return None
        return np.concatenate(entries).astype(np.int64)

    def clear(self) -> None:
        self._log(None)
        self._n = 0
        self.generation = getattr(self, 'generation', -1) + 1   # row order starts over
        self._extent = None
        self._index = RowIndex(1024)
        self._keys = np.zeros(0, np.int64)
        self._points = np.zeros((0, 3), np.float32)
        self._colors = np.zeros((0, 3), np.uint8)
        self._labels: Optional[np.ndarray] = None
        self._sightings = np.zeros(0, np.uint16)    # frames each voxel was sighted in
        self._sighted_ns = np.zeros(0, np.int64)    # stamp of its latest sighting

    def __len__(self) -> int:
        return self._n

    # Views of the stored rows (valid until the next update).
    @property
    def keys(self) -> np.ndarray:
        return self._keys[:self._n]

    @property
    def points(self) -> np.ndarray:
        return self._points[:self._n]

    @property
    def colors(self) -> np.ndarray:
        return self._colors[:self._n]

    @property
    def labels(self) -> Optional[np.ndarray]:
        return None if self._labels is None else self._labels[:self._n]

    @property
    def sightings(self) -> np.ndarray:
        return self._sightings[:self._n]

    def rows_of_cells(self, ijk: np.ndarray) -> np.ndarray:
        """(N,) int64 rows holding the voxels of (N, 3) integer cell indices, -1 where none
        (cells outside the key range are none)."""
        ijk = np.asarray(ijk, np.int64).reshape(-1, 3)
        rows = np.full(len(ijk), -1, np.int64)
        ok = np.flatnonzero((np.abs(ijk) < _OFFSET).all(axis=1))
        if len(ok):
            rows[ok] = self._index.lookup(cell_keys(ijk[ok]), self._keys)
        return rows

    def view(self) -> CloudSnapshot:
        """The stored rows as views, not copies (valid until the next update or clear)."""
        return CloudSnapshot(self.points, self.colors, self.labels, self.sightings)

    def xy_extent(self):
        """((2,) min, (2,) max) float64 metres of the x, y the store's points have held since
        the last whole cloud or clear, or ``None``: O(1), kept up to date per message. A
        voxel's position is the mean of its points and moves only inside its 5 cm cell, so
        this is the exact extent of the rows after a whole cloud and at most one voxel
        wider after updates. ``generation`` counts the times rows started over (a clear or
        a rebuild), so row ``i`` names the same voxel while it stays the same."""
        return self._extent

    @staticmethod
    def _defaults(n, colors, labels):
        colors = np.full((n, 3), 128, np.uint8) if colors is None else np.asarray(colors,
                                                                                 np.uint8)
        return colors, None if labels is None else np.asarray(labels, np.int64)

    def replace(self, points, colors=None, labels=None, stamp_ns: int = 0,
                sighted: str = 'changed') -> Changes:
        """The whole cloud (a full ``goal/cloud`` message): voxels it lacks are dropped, the
        others keep their sightings."""
        return self._apply(points, colors, labels, stamp_ns, sighted, replace=True)

    def update(self, points, colors=None, labels=None, stamp_ns: int = 0,
               sighted: str = 'all') -> Changes:
        """New or changed voxels: each replaces the stored voxel of its cell."""
        return self._apply(points, colors, labels, stamp_ns, sighted, replace=False)

    def _reserve(self, n_total: int) -> None:
        reserve_rows(self, ('_keys', '_points', '_colors', '_sightings', '_sighted_ns',
                            '_labels'), self._n, n_total, fills={'_labels': -1})

    def _apply(self, points, colors, labels, stamp_ns, sighted, replace) -> Changes:
        if sighted not in SIGHTED:
            raise ValueError(f'sighted must be one of {SIGHTED}, got {sighted!r}')
        pts = np.asarray(points, np.float32).reshape(-1, 3)
        colors, labels = self._defaults(len(pts), colors, labels)
        keys = voxel_keys(pts, self.voxel_m)
        rows, rebuild, rebuilt_from = None, False, None
        if replace:
            # The usual whole cloud holds every stored voxel once, plus new ones: merged in
            # place, O(cloud) without a sort. Anything else rebuilds the store.
            rows = self._rows_of_whole_cloud(keys)
            if not self._holds_store_once(keys, rows):
                _, first = np.unique(keys[::-1], return_index=True)   # last copy wins,
                idx = np.sort(len(pts) - 1 - first)                   # in message order
                rebuilt_from = rows[idx]
                rows, rebuild = None, True
                keys, pts, colors = keys[idx], pts[idx], colors[idx]
                labels = None if labels is None else labels[idx]
        else:
            keys, first = np.unique(keys[::-1], return_index=True)    # last copy of a key wins
            idx = len(pts) - 1 - first
            pts, colors = pts[idx], colors[idx]
            labels = None if labels is None else labels[idx]
        if replace and labels is None:
            self._labels = None             # a whole cloud without labels: none any more
        if labels is not None and self._labels is None:
            self._labels = np.full(len(self._keys), -1, np.int64)
        if labels is None and self._labels is not None:
            labels = np.full(len(pts), -1, np.int64)
        if rows is None:
            rows = self._index.lookup(keys, self._keys)
        hit = rows >= 0
        old = rows[hit]
        changed = ~hit
        moved = self._points[old] != pts[hit]           # (M, 3); column by column below:
        recoloured = self._colors[old] != colors[hit]   # any(axis=1) is ~10x slower
        changed[hit] = (moved[:, 0] | moved[:, 1] | moved[:, 2]
                        | recoloured[:, 0] | recoloured[:, 1] | recoloured[:, 2])
        sightings = np.zeros(len(keys), np.int64)
        sighted_ns = np.full(len(keys), np.iinfo(np.int64).min)
        sightings[hit] = self._sightings[old]
        sighted_ns[hit] = self._sighted_ns[old]
        sight = (np.ones(len(keys), bool) if sighted == 'all' else changed.copy()
                 if sighted == 'changed' else np.zeros(len(keys), bool))
        sight &= sighted_ns < int(stamp_ns)
        sightings[sight] += 1
        sighted_ns[sight] = int(stamp_ns)
        sightings = np.minimum(sightings, 2 ** 16 - 1).astype(np.uint16)
        if rebuild:                         # stored voxels the cloud lacks are dropped
            self._n = 0
            self.generation += 1
            self._index.clear()
            hit[:] = False
            rows = np.full(len(keys), -1, np.int64)
        new = ~hit
        rows[new] = np.arange(self._n, self._n + int(new.sum()))
        self._log(None if rebuild else rows)
        self._reserve(self._n + int(new.sum()))
        self._keys[rows] = keys             # the index reads the keys of the rows it holds
        self._index.insert_absent(rows[new], self._keys)
        self._n += int(new.sum())
        self._points[rows] = pts
        self._colors[rows] = colors
        self._sightings[rows] = sightings
        self._sighted_ns[rows] = sighted_ns
        if self._labels is not None:
            self._labels[rows] = labels
        written = xy_extent(pts)            # a whole cloud names every row: its own extent
        if replace or self._extent is None:
            self._extent = written
        elif written is not None:
            self._extent = (np.minimum(self._extent[0], written[0]),
                            np.maximum(self._extent[1], written[1]))
        return Changes(pts[changed], colors[changed], int(sight.sum()), self._n,
                       rebuilt_from.astype(np.int64) if rebuild else None)

    def _rows_of_whole_cloud(self, keys: np.ndarray) -> np.ndarray:
        """(N,) int64 stored rows of a whole cloud's keys, -1 for new voxels. A cloud from
        mapping_node lists the voxels in the order this store appended them (both append
        new voxels at the end), so a prefix equal to the stored keys needs no hashing."""
        n = self._n
        if 0 < n <= len(keys) and np.array_equal(keys[:n], self._keys[:n]):
            rows = np.empty(len(keys), np.int64)
            rows[:n] = np.arange(n)
            rows[n:] = self._index.lookup(keys[n:], self._keys)
            return rows
        return self._index.lookup(keys, self._keys)

    def _holds_store_once(self, keys: np.ndarray, rows: np.ndarray) -> bool:
        """Whether a whole cloud (``keys``, their stored ``rows`` or -1) names every stored
        voxel exactly once and its new voxels once each (then it can be merged in place)."""
        hit = rows >= 0
        if int(hit.sum()) != self._n:
            return False
        if self._n and np.bincount(rows[hit], minlength=self._n).max() > 1:
            return False
        fresh = keys[~hit]
        return len(np.unique(fresh)) == len(fresh)

    def snapshot(self) -> CloudSnapshot:
        labels = self.labels
        return CloudSnapshot(self.points.copy(), self.colors.copy(),
                             None if labels is None else labels.copy(), self.sightings.copy())


class RowLabels:
    """Labels and confidences of a ``CloudStore``'s rows from the ``RowSegmenter`` that
    labels them (``labels_of``), read again only where they may have changed: the rows added
    since the previous call and the rows the passes relabelled since then
    (``relabelled_since``); every row after a reset, a remap or another segmenter. A copy
    of its own (int8 labels, float32 confidences: 5 bytes per row, the segmenter's values
    exactly), so the map built from it stays consistent while a pass fuses on the worker
    thread. Returns views of its buffers (grown by doubling), valid until the next call.
    ``changed_rows`` names the rows whose labels the last call may have changed (new rows
    included), or is ``None`` after a call that read every row.
    """

    def __init__(self):
        self._key, self._version = None, -1
        self._labels = np.zeros(0, np.int8 if NUM_CLASSES < 128 else np.int16)
        self._conf = np.zeros(0, np.float32)     # k / 255: not exact in float16
        self._n = 0
        self.full_lookups = 0
        self.rows_looked_up = 0
        self.changed_rows: Optional[np.ndarray] = None

    @property
    def labels(self) -> np.ndarray:
        return self._labels[:self._n]

    @property
    def conf(self) -> np.ndarray:
        return self._conf[:self._n]

    def get(self, segmenter, n: int):
        """(labels (n,) int8, confidence (n,) float32) of the store's first ``n`` rows."""
        m = self._n
        version = segmenter.label_version               # read before any lookup
        key = (id(segmenter), segmenter.generation)
        relabelled = None
        if key == self._key and n >= m:
            relabelled = segmenter.relabelled_since(self._version)
        if relabelled is None:
            labels, conf = segmenter.labels_of(np.arange(n))
            self._n = 0
            reserve_rows(self, ('_labels', '_conf'), 0, n)
            self._labels[:n], self._conf[:n] = labels, conf
            self.full_lookups += 1
            self.rows_looked_up += n
            self.changed_rows = None
        else:
            rows = np.unique(relabelled[(relabelled >= 0) & (relabelled < m)])
            self.changed_rows = np.concatenate([rows, np.arange(m, n)])
            reserve_rows(self, ('_labels', '_conf'), m, n)
            if len(self.changed_rows):
                self._labels[self.changed_rows], self._conf[self.changed_rows] = \
                    segmenter.labels_of(self.changed_rows)
            self.rows_looked_up += len(self.changed_rows)
        self._n = n
        self._key, self._version = key, version
        return self.labels, self.conf
