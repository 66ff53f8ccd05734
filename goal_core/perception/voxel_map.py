"""A bounded voxel hash over coloured points, vectorised with numpy.

Voxels are keyed by their integer grid index ``(i, j, k) = floor(p / voxel_size)``, packed
into one int64 (21 bits per axis, offset so negative indices fit: +-52 km at 5 cm). The
key -> row lookup is an open-addressing hash table (linear probing, Fibonacci hashing) at a
load of at most 1/2, probed for a whole batch of keys at a time. A frame therefore costs
O(points in the frame), independent of the map size. The table starts small and doubles
with the voxels (one O(n) rehash each time, so O(1) amortised per voxel): memory follows
the voxels stored, not ``max_voxels`` (a table sized for the default 1.5 M voxels holds 4 M
slots, 48 MiB, before the first frame).

Per-voxel rows (compact, ``0..n-1``): key, observation count (points), running mean
position (metres) and colour, the frame indices it was first and last observed in, the
number of frames it was observed in (``frames_seen``), an optional label histogram, the
segmentation label/confidence, the number of times it was labelled (``seg_count``:
segmentation passes, or frames with a per-pixel label) and, when ``n_prob_classes`` > 0, the
fused class probabilities (``seg_prob``, uint8: ``goal_core.perception.fused``).

Eviction policy: when a frame would take the map past ``max_voxels``, the least recently
observed voxels (smallest ``last_seen``; among equals, an arbitrary but deterministic
order) are dropped in one block, enough to fit the frame plus ``evict_fraction *
max_voxels`` of headroom, and the table is rebuilt. That O(n) rebuild happens at most
once per ``evict_fraction * max_voxels`` new voxels, so its cost per frame stays bounded.
If one frame alone holds more new voxels than ``max_voxels``, only the first
``max_voxels`` (in key order) are kept.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Optional

import numpy as np

from goal_core.perception.fused import FUSED_DTYPE

logger = logging.getLogger(__name__)

_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_MASK = (1 << _BITS) - 1
_EMPTY = np.int64(-1)          # packed keys are always >= 0
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)


class VoxelRangeError(ValueError):
    """A point too far from the origin for the packed voxel keys (+-2^20 voxels)."""


def pack_keys(ijk: np.ndarray) -> np.ndarray:
    """(N, 3) int voxel indices -> (N,) int64 keys. Raises ``VoxelRangeError`` outside +-2^20."""
    ijk = np.asarray(ijk, dtype=np.int64) + _OFFSET
    if ijk.size and (ijk.min() < 0 or ijk.max() > _MASK):
        raise VoxelRangeError(f'voxel index outside the packable range +-{_OFFSET}')
    return (ijk[:, 0] << (2 * _BITS)) | (ijk[:, 1] << _BITS) | ijk[:, 2]


def unpack_keys(keys: np.ndarray) -> np.ndarray:
    """(N,) int64 keys -> (N, 3) int64 voxel indices."""
    keys = np.asarray(keys, dtype=np.int64)
    out = np.stack([(keys >> (2 * _BITS)) & _MASK, (keys >> _BITS) & _MASK, keys & _MASK], 1)
    return out - _OFFSET


@dataclass(frozen=True)
class MergeStats:
    """What one ``VoxelHashMap.merge`` did."""

    n_input_voxels: int
    n_new_voxels: int
    n_evicted: int


class _ProbeTable:
    """What ``KeyIndex`` and ``RowIndex`` share: a power-of-two table of slots probed
    linearly from a Fibonacci hash of the key, at a load of at most 1/2."""

    def __init__(self, capacity: int = 1024):
        self._alloc(max(4, int(np.ceil(np.log2(2 * max(1, int(capacity)) + 1)))))

    def _alloc(self, bits: int) -> None:
        """A table of ``2**bits`` empty slots (subclasses allocate their arrays too)."""
        self._bits = bits
        self._shift = np.uint64(64 - bits)
        self._mask = (1 << bits) - 1
        self.size = 0

    def _bits_for(self, n_keys: int) -> int:
        """The table size (bits) that holds ``n_keys`` at a load of at most 1/2."""
        bits = self._bits
        while (1 << bits) // 2 < n_keys:
            bits += 1
        return bits

    @property
    def capacity(self) -> int:
        """Keys the table holds before it grows (half its slots)."""
        return (1 << self._bits) // 2

    def _probe(self, keys: np.ndarray, match) -> np.ndarray:
        """(N,) int64 rows of (N,) ``keys``, -1 where absent, by linear probing from each
        key's slot. ``match(slots, keys)`` -> (hit (M,) bool, the rows of the hits (K,) int64,
        occupied (M,) bool) for ``keys`` at ``slots``; a key whose slot is occupied by
        another key moves on to the next slot, one at an empty slot is absent."""
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        rows = np.full(len(keys), -1, dtype=np.int64)
        slots = self._slots(keys)
        pending = np.arange(len(keys))
        while pending.size:
            s = slots[pending]
            hit, found, occupied = match(s, keys[pending])
            rows[pending[hit]] = found
            probe = occupied & ~hit
            pending = pending[probe]
            slots[pending] = (s[probe] + 1) & self._mask
        return rows

    def _slots(self, keys: np.ndarray) -> np.ndarray:
        with np.errstate(over='ignore'):
            return ((keys.astype(np.uint64) * _GOLDEN) >> self._shift).astype(np.int64)


class KeyIndex(_ProbeTable):
    """Open-addressing hash index from int64 keys (>= 0, e.g. ``pack_keys``) to int64 rows.

    Linear probing with Fibonacci hashing, probed for a whole batch of keys at a time, so a
    lookup or an insertion costs O(keys in the batch), not O(keys stored). The table holds
    ``capacity`` keys at a load of at most 1/2 and doubles (one O(n) rehash) when an
    insertion would pass that.
    """

    def _alloc(self, bits: int) -> None:
        super()._alloc(bits)
        self._keys = np.full(1 << bits, _EMPTY, dtype=np.int64)
        self._rows = np.zeros(1 << bits, dtype=np.int32)     # rows < 2^31

    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """(N,) int64 rows of (N,) ``keys``, -1 where absent."""
        def match(s, k):
            held = self._keys[s]
            hit = held == k
            return hit, self._rows[s[hit]], held != _EMPTY
        return self._probe(keys, match)

    def insert_absent(self, keys: np.ndarray, rows: np.ndarray) -> None:
        """Insert distinct ``keys`` known to be absent, pointing at ``rows``."""
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if self.size + len(keys) > self.capacity:
            self._grow(self.size + len(keys))
        self._place(keys, rows)
        self.size += len(keys)

    def _place(self, keys: np.ndarray, rows: np.ndarray) -> None:
        # Every pending key writes itself into its slot if that slot is empty; reading the
        # slots back tells who got each one (one writer per slot survives), the others
        # probe the next slot. No sort per round: O(pending) each.
        slots = self._slots(keys)
        pending = np.arange(len(keys))
        while pending.size:
            s = slots[pending]
            free = self._keys[s] == _EMPTY
            self._keys[s[free]] = keys[pending[free]]
            won = free & (self._keys[s] == keys[pending])
            self._rows[s[won]] = rows[pending[won]]
            lost = ~won
            pending = pending[lost]
            slots[pending] = (s[lost] + 1) & self._mask

    def _grow(self, n_keys: int) -> None:
        used = self._keys != _EMPTY
        keys, rows = self._keys[used], self._rows[used]
        self._alloc(self._bits_for(n_keys))
        self._place(keys, rows)
        self.size = len(keys)

    def items(self):
        """(keys (N,) int64, rows (N,) int64) of every key held, in table order."""
        used = self._keys != _EMPTY
        return self._keys[used], self._rows[used].astype(np.int64)

    def clear(self) -> None:
        """Forget every key (the table keeps its size)."""
        self._keys[:] = _EMPTY
        self.size = 0


class RowIndex(_ProbeTable):
    """``KeyIndex`` for keys that the caller already keeps per row (a voxel store's key
    column): the table holds ``row + 1`` only (int32, 0 = empty) and a probe compares the
    caller's key of that row, so a slot costs 4 bytes instead of 12 (at a load of 1/4 to
    1/2: 8 to 16 bytes per key instead of 24 to 48) and growing the table allocates a third
    of what ``KeyIndex`` allocates. ``row_keys`` is the caller's (R,) int64 key column: the
    key of every row in the table must be written there before the row is inserted, and
    stay there while the row is in it.
    """

    def _alloc(self, bits: int) -> None:
        super()._alloc(bits)
        self._table = np.zeros(1 << bits, dtype=np.int32)      # row + 1; rows < 2^31 - 1

    def lookup(self, keys: np.ndarray, row_keys: np.ndarray) -> np.ndarray:
        """(N,) int64 rows of (N,) ``keys``, -1 where absent."""
        def match(s, k):
            r = self._table[s].astype(np.int64) - 1
            used = r >= 0
            hit = np.zeros(len(s), bool)
            hit[used] = row_keys[r[used]] == k[used]
            return hit, r[hit], used
        return self._probe(keys, match)

    def insert_absent(self, rows: np.ndarray, row_keys: np.ndarray) -> None:
        """Insert ``rows`` (distinct, their keys absent and already in ``row_keys``)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if self.size + len(rows) > self.capacity:
            old = self._table[self._table > 0].astype(np.int64) - 1
            self._alloc(self._bits_for(self.size + len(rows)))
            self._place(old, row_keys)
            self.size = len(old)
        self._place(rows, row_keys)
        self.size += len(rows)

    def _place(self, rows: np.ndarray, row_keys: np.ndarray) -> None:
        # KeyIndex._place's protocol: every pending row claims its slot if empty, the slot
        # read back names the one writer that won, the others probe the next slot.
        slots = self._slots(row_keys[rows])
        mark = (rows + 1).astype(np.int32)
        pending = np.arange(len(rows))
        while pending.size:
            s = slots[pending]
            free = self._table[s] == 0
            self._table[s[free]] = mark[pending[free]]
            won = free & (self._table[s] == mark[pending])
            lost = ~won
            pending = pending[lost]
            slots[pending] = (s[lost] + 1) & self._mask

    def clear(self) -> None:
        """Forget every row (the table keeps its size)."""
        self._table[:] = 0
        self.size = 0


class VoxelHashMap:
    """Voxel storage with a growing hash index, at most ``max_voxels`` rows; see the
    module docstring."""

    def __init__(self, voxel_size_m: float, max_voxels: int, evict_fraction: float = 0.1,
                 mean_window: int = 64, n_label_classes: int = 0, n_prob_classes: int = 0):
        self.voxel_size_m = float(voxel_size_m)
        self.max_voxels = int(max_voxels)
        self.evict_fraction = float(evict_fraction)
        self.mean_window = int(mean_window)
        self.n_label_classes = int(n_label_classes)
        self.n_prob_classes = int(n_prob_classes)
        self._index = KeyIndex(min(self.max_voxels, 4096))   # doubles as voxels arrive
        self.n = 0
        self._alloc(min(self.max_voxels, 4096))

    # ----------------------------------------------------------------- storage
    def _alloc(self, capacity: int) -> None:
        old = getattr(self, 'keys', None)
        fields = {
            'keys': ((), np.int64), 'count': ((), np.uint32), 'xyz': ((3,), np.float32),
            'rgb': ((3,), np.float32), 'last_seen': ((), np.int64),
            'seg_label': ((), np.int16), 'seg_conf': ((), np.float32),
            'first_seen': ((), np.int64), 'frames_seen': ((), np.uint16),
            'seg_count': ((), np.uint16),
        }
        if self.n_label_classes:
            fields['label_hist'] = ((self.n_label_classes,), np.uint16)
        if self.n_prob_classes:
            fields['seg_prob'] = ((self.n_prob_classes,), FUSED_DTYPE)
        for name, (shape, dtype) in fields.items():
            arr = np.zeros((capacity,) + shape, dtype=dtype)
            if name == 'seg_label':
                arr[:] = -1
            if old is not None:
                arr[:self.n] = getattr(self, name)[:self.n]
            setattr(self, name, arr)
        self._fields = tuple(fields)

    def _reserve(self, n_total: int) -> None:
        if n_total > len(self.keys):
            self._alloc(min(self.max_voxels, max(n_total, 2 * len(self.keys))))

    # ------------------------------------------------------------------- hashing
    def lookup(self, keys: np.ndarray) -> np.ndarray:
        """Rows of ``keys`` (int64), -1 where absent."""
        return self._index.lookup(keys)

    def _insert_absent(self, keys: np.ndarray, rows: np.ndarray) -> None:
        """Insert distinct keys known to be absent, pointing at ``rows``."""
        self._index.insert_absent(keys, rows)

    def _rebuild_table(self) -> None:
        self._index.clear()
        self._index.insert_absent(self.keys[:self.n], np.arange(self.n, dtype=np.int64))

    # ------------------------------------------------------------------ eviction
    def _evict(self, n_needed: int) -> int:
        """Drop the least recently seen voxels so ``n_needed`` more fit (plus headroom)."""
        headroom = int(self.evict_fraction * self.max_voxels)
        keep = max(0, min(self.n, self.max_voxels - n_needed - headroom))
        if keep >= self.n:
            return 0
        order = np.argsort(-self.last_seen[:self.n], kind='stable')[:keep]
        order.sort()
        for name in self._fields:
            arr = getattr(self, name)
            arr[:keep] = arr[order]
        evicted = self.n - keep
        self.n = keep
        if self.n_label_classes:
            self.label_hist[keep:keep + evicted] = 0
        self.seg_label[keep:keep + evicted] = -1
        self._rebuild_table()
        logger.info('voxel map full (%d): evicted %d least recently seen voxels',
                    self.max_voxels, evicted)
        return evicted

    # --------------------------------------------------------------------- merge
    def merge(self, points: np.ndarray, colors: np.ndarray, frame_index: int,
              labels: Optional[np.ndarray] = None) -> MergeStats:
        """Add one frame's points (N,3 metres), colours (N,3 0..255) and optional labels (N,).

        Points falling in one voxel are averaged first; re-observing a voxel updates its
        running means and never adds a row.
        """
        idx = np.floor(points / self.voxel_size_m)
        if idx.size and not (np.abs(idx).max() < _OFFSET):
            raise VoxelRangeError(f'points beyond +-{_OFFSET * self.voxel_size_m:.0f} m of the origin')
        keys = pack_keys(idx.astype(np.int64))
        ukeys, inv, cnt = np.unique(keys, return_inverse=True, return_counts=True)
        sums_xyz = np.stack([np.bincount(inv, points[:, a], len(ukeys)) for a in range(3)], 1)
        sums_rgb = np.stack([np.bincount(inv, colors[:, a], len(ukeys)) for a in range(3)], 1)
        rows = self.lookup(ukeys)
        absent = np.flatnonzero(rows < 0)
        evicted = 0
        if self.n + len(absent) > self.max_voxels:
            evicted = self._evict(len(absent))
            rows = self.lookup(ukeys)
            absent = np.flatnonzero(rows < 0)
            room = self.max_voxels - self.n
            if len(absent) > room:
                logger.warning('frame has %d new voxels but only %d fit; dropping the rest',
                               len(absent), room)
                drop = absent[room:]
                absent = absent[:room]
                keep_mask = np.ones(len(ukeys), dtype=bool)
                keep_mask[drop] = False
                ukeys, cnt, rows = ukeys[keep_mask], cnt[keep_mask], rows[keep_mask]
                sums_xyz, sums_rgb = sums_xyz[keep_mask], sums_rgb[keep_mask]
                remap = np.cumsum(keep_mask) - 1
                point_ok = keep_mask[inv]
                inv = remap[inv[point_ok]]
                if labels is not None:
                    labels = labels[point_ok]
                absent = np.flatnonzero(rows < 0)
        new_rows = np.arange(self.n, self.n + len(absent))
        self._reserve(self.n + len(absent))
        self._reset_rows(new_rows)
        self.first_seen[new_rows] = frame_index
        self.keys[new_rows] = ukeys[absent]
        self._insert_absent(ukeys[absent], new_rows.astype(np.int32))
        rows[absent] = new_rows
        self.n += len(absent)
        self._update_means(rows, cnt, sums_xyz, sums_rgb, frame_index)
        if labels is not None and self.n_label_classes:
            self._add_labels(rows, inv, labels)
        return MergeStats(len(ukeys), len(absent), evicted)

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Blank rows about to hold new voxels (they may hold an evicted voxel's values)."""
        for name in self._fields:
            getattr(self, name)[rows] = -1 if name == 'seg_label' else 0

    def _update_means(self, rows, cnt, sums_xyz, sums_rgb, frame_index) -> None:
        old = np.minimum(self.count[rows], self.mean_window).astype(np.float64)
        total = old + cnt
        w_old = (old / total)[:, None]
        self.xyz[rows] = w_old * self.xyz[rows] + sums_xyz / total[:, None]
        self.rgb[rows] = w_old * self.rgb[rows] + sums_rgb / total[:, None]
        self.count[rows] = np.minimum(self.count[rows].astype(np.int64) + cnt, 2 ** 32 - 1)
        self.last_seen[rows] = frame_index
        self.frames_seen[rows] = np.minimum(self.frames_seen[rows].astype(np.int64) + 1,
                                            2 ** 16 - 1)

    def _add_labels(self, rows, inv, labels) -> None:
        labels = np.asarray(labels, dtype=np.int64)
        ok = (labels >= 0) & (labels < self.n_label_classes)
        flat = rows[inv[ok]] * self.n_label_classes + labels[ok]
        uflat, c = np.unique(flat, return_counts=True)
        hist = self.label_hist.reshape(-1)
        hist[uflat] = np.minimum(hist[uflat].astype(np.int64) + c, 2 ** 16 - 1)
        labelled = np.unique(uflat // self.n_label_classes)   # voxels labelled this frame
        self.seg_count[labelled] = np.minimum(self.seg_count[labelled].astype(np.int64) + 1,
                                              2 ** 16 - 1)

    # ------------------------------------------------------------------- queries
    def majority_labels(self) -> np.ndarray:
        """(n,) int16 most frequent label per voxel, -1 where none was seen."""
        if not self.n_label_classes:
            raise ValueError('this map keeps no label histogram (n_label_classes = 0)')
        hist = self.label_hist[:self.n]
        out = hist.argmax(axis=1).astype(np.int16)
        out[hist.max(axis=1) == 0] = -1
        return out

    def clear(self) -> None:
        self._index.clear()
        self.n = 0
        self._alloc(min(self.max_voxels, 4096))
