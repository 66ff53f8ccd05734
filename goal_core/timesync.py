"""Time handling for streams of stamped sensor data (no ROS types; all stamps in integer ns).

* ``ApproximateSync``: pairs messages of several topics whose stamps lie within ``slop``
  of each other, with the semantics of message_filters' ApproximateTimeSynchronizer: a set
  is emitted as soon as every topic has a message close enough to the newest one; each
  message is used at most once; what is older than an emitted set is dropped (counted).
* ``PoseBuffer``: a short history of poses (4x4) looked up at an arbitrary stamp: linear
  interpolation of the translation and slerp of the rotation between the two samples around
  the stamp, the nearest sample within ``max_age`` outside them, nothing otherwise (the
  tf2 buffer's lookup, without the tree).
* ``StampWatch``: says when one topic's own stamps jump back (a new simulator episode, a
  bag that loops), which is the only reason to reset a map; stamps of different topics are
  never compared with each other.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np


@dataclass
class SyncCounts:
    """What happened to the messages given to an ``ApproximateSync``.

    Attributes:
        matched: complete sets emitted.
        unmatched: messages dropped without a partner (pushed out of a full queue, or older
            than an emitted set).
        late: messages that arrived after a set with a newer stamp had been emitted on
            their topic.
        duplicates: messages with the stamp of one already queued or used (re-publications).
    """

    matched: int = 0
    unmatched: int = 0
    late: int = 0
    duplicates: int = 0


@dataclass
class SyncMatch:
    """One synchronised set: ``values`` in slot order, ``stamps_ns`` likewise.

    Attributes:
        values: the payloads, one per slot, in the synchroniser's slot order.
        stamps_ns: their stamps (int ns).
        stamp_ns: the reference stamp of the set (the first slot's).
        spread_ns: newest minus oldest stamp in the set.
    """

    values: Tuple[Any, ...]
    stamps_ns: Tuple[int, ...]
    stamp_ns: int
    spread_ns: int


class ApproximateSync:
    """Approximate-time synchroniser for a fixed list of slots (topics).

    Args:
        slots: names of the topics, in the order of ``SyncMatch.values``.
        slop_ns: largest allowed stamp difference within a set (0 = exact stamps).
        queue_size: messages kept per slot while waiting for partners.
    """

    def __init__(self, slots: Sequence[str], slop_ns: int, queue_size: int = 10):
        if not slots:
            raise ValueError('ApproximateSync needs at least one slot')
        if slop_ns < 0:
            raise ValueError(f'slop must be >= 0 ns, got {slop_ns}')
        self.slots = tuple(slots)
        self.slop_ns = int(slop_ns)
        self.queue_size = max(1, int(queue_size))
        self.counts = SyncCounts()
        self.reset()

    def reset(self) -> None:
        """Forget every queued message and the last emitted stamps (counts are kept)."""
        self._stamps: Dict[str, List[int]] = {s: [] for s in self.slots}
        self._values: Dict[str, List[Any]] = {s: [] for s in self.slots}
        self._last: Dict[str, int] = {}

    def pending(self) -> Dict[str, int]:
        """{slot: queued messages}."""
        return {s: len(v) for s, v in self._stamps.items()}

    def add(self, slot: str, stamp_ns: int, value: Any) -> Optional[SyncMatch]:
        """Queue one message; returns the set it completes, if any."""
        if slot not in self._stamps:
            raise KeyError(f'unknown slot {slot!r}; slots: {list(self.slots)}')
        stamp_ns = int(stamp_ns)
        last = self._last.get(slot)
        if last is not None and stamp_ns <= last:
            if stamp_ns == last:
                self.counts.duplicates += 1
            else:
                self.counts.late += 1
            return None
        stamps, values = self._stamps[slot], self._values[slot]
        i = bisect.bisect_left(stamps, stamp_ns)
        if i < len(stamps) and stamps[i] == stamp_ns:
            values[i] = value                    # a re-publication replaces the queued copy
            self.counts.duplicates += 1
        else:
            stamps.insert(i, stamp_ns)
            values.insert(i, value)
            if len(stamps) > self.queue_size:
                del stamps[0], values[0]
                self.counts.unmatched += 1
        return self._match(stamp_ns)

    def _match(self, pivot_ns: int) -> Optional[SyncMatch]:
        chosen = []
        for s in self.slots:
            stamps = self._stamps[s]
            if not stamps:
                return None
            j = bisect.bisect_left(stamps, pivot_ns)
            cands = [k for k in (j - 1, j) if 0 <= k < len(stamps)]
            k = min(cands, key=lambda c: abs(stamps[c] - pivot_ns))
            chosen.append(k)
        picked = [self._stamps[s][k] for s, k in zip(self.slots, chosen)]
        spread = max(picked) - min(picked)
        if spread > self.slop_ns:
            return None
        values = []
        for s, k in zip(self.slots, chosen):
            values.append(self._values[s][k])
            self.counts.unmatched += k              # older ones in this slot lose their chance
            del self._stamps[s][:k + 1], self._values[s][:k + 1]
            self._last[s] = picked[len(values) - 1]
        self.counts.matched += 1
        return SyncMatch(tuple(values), tuple(picked), picked[0], spread)


@dataclass
class PoseLookup:
    """Result of ``PoseBuffer.lookup``.

    Attributes:
        matrix: (4, 4) float64 pose at the stamp, or None.
        status: 'exact', 'interpolated', 'held' (nearest sample, within max_age),
            'waiting' (the stamp is newer than every sample by more than max_age: a later
            sample may still cover it) or 'too_old' (older than the buffer by more than
            max_age, or between two samples further apart than 2 * max_age).
        age_ns: distance from the stamp to the nearest sample used.
    """

    matrix: Optional[np.ndarray]
    status: str
    age_ns: int = 0

    @property
    def ok(self) -> bool:
        return self.matrix is not None


def _quat_of(r: np.ndarray) -> np.ndarray:
    """(x, y, z, w) unit quaternion of a 3x3 rotation matrix."""
    t = np.trace(r)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-12)) * 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    q = np.asarray(q, np.float64)
    return q / np.linalg.norm(q)


def _matrix_of(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Spherical interpolation of unit quaternions (x, y, z, w), shortest way round."""
    q0, q1 = np.asarray(q0, np.float64), np.asarray(q1, np.float64)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = math.acos(min(d, 1.0))
    s = math.sin(theta)
    return (math.sin((1 - u) * theta) * q0 + math.sin(u * theta) * q1) / s


def interpolate_pose(t0: np.ndarray, t1: np.ndarray, u: float) -> np.ndarray:
    """Pose a fraction ``u`` (0..1) of the way from ``t0`` to ``t1`` (4x4 each)."""
    out = np.eye(4)
    out[:3, 3] = (1 - u) * t0[:3, 3] + u * t1[:3, 3]
    out[:3, :3] = _matrix_of(slerp(_quat_of(t0[:3, :3]), _quat_of(t1[:3, :3]), u))
    return out


class PoseBuffer:
    """Recent poses by stamp, looked up at another stamp (odometry at an image's stamp).

    Args:
        max_age_ns: how far from the nearest sample a stamp may be and still get a pose
            (also half the largest gap interpolated across).
        capacity: samples kept (50 Hz odometry for 10 s = 500).
    """

    def __init__(self, max_age_ns: int, capacity: int = 500):
        if max_age_ns < 0:
            raise ValueError(f'max_age must be >= 0 ns, got {max_age_ns}')
        self.max_age_ns = int(max_age_ns)
        self.capacity = max(2, int(capacity))
        self.reset()

    def reset(self) -> None:
        self._stamps: List[int] = []
        self._poses: List[np.ndarray] = []

    def __len__(self) -> int:
        return len(self._stamps)

    @property
    def newest_ns(self) -> Optional[int]:
        return self._stamps[-1] if self._stamps else None

    def add(self, stamp_ns: int, matrix: np.ndarray) -> None:
        m = np.asarray(matrix, np.float64)
        if m.shape != (4, 4) or not np.isfinite(m).all():
            raise ValueError(f'a pose must be a finite 4x4 matrix, got shape {m.shape}')
        stamp_ns = int(stamp_ns)
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if i < len(self._stamps) and self._stamps[i] == stamp_ns:
            self._poses[i] = m
            return
        self._stamps.insert(i, stamp_ns)
        self._poses.insert(i, m)
        if len(self._stamps) > self.capacity:
            del self._stamps[0], self._poses[0]

    def lookup(self, stamp_ns: int) -> PoseLookup:
        st = self._stamps
        if not st:
            return PoseLookup(None, 'waiting')
        t = int(stamp_ns)
        i = bisect.bisect_left(st, t)
        if i < len(st) and st[i] == t:
            return PoseLookup(self._poses[i].copy(), 'exact')
        if i == len(st):                                   # newer than every sample
            age = t - st[-1]
            if age <= self.max_age_ns:
                return PoseLookup(self._poses[-1].copy(), 'held', age)
            return PoseLookup(None, 'waiting', age)
        if i == 0:                                         # older than every sample
            age = st[0] - t
            if age <= self.max_age_ns:
                return PoseLookup(self._poses[0].copy(), 'held', age)
            return PoseLookup(None, 'too_old', age)
        a, b = st[i - 1], st[i]
        age = min(t - a, b - t)
        if b - a > 2 * self.max_age_ns:
            if age <= self.max_age_ns:
                k = i - 1 if t - a <= b - t else i
                return PoseLookup(self._poses[k].copy(), 'held', age)
            return PoseLookup(None, 'too_old', age)
        u = (t - a) / (b - a)
        return PoseLookup(interpolate_pose(self._poses[i - 1], self._poses[i], u),
                          'interpolated', age)


@dataclass
class StampWatch:
    """Per-topic monotonic-stamp check: ``jumped_back(topic, stamp)`` is True when that
    topic's stamp is older than its previous one by more than ``tolerance_ns``; the watch
    then starts over (every topic forgets its last stamp), so the other topics of the new
    episode or loop do not trigger a second reset."""

    tolerance_ns: int = 0
    last: Dict[str, int] = field(default_factory=dict)
    jumps: int = 0

    def jumped_back(self, topic: str, stamp_ns: int) -> bool:
        stamp_ns = int(stamp_ns)
        prev = self.last.get(topic)
        if prev is not None and stamp_ns < prev - self.tolerance_ns:
            self.last = {topic: stamp_ns}
            self.jumps += 1
            return True
        if prev is None or stamp_ns > prev:
            self.last[topic] = stamp_ns
        return False

    def reset(self) -> None:
        self.last = {}
