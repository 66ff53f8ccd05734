"""Reuse distance fields across steps: exactly (``FieldMemo``) or while a path stays open
(``DistanceFieldCache``).

``FieldMemo`` returns a field computed before for the very same inputs (traversible grid,
goal region, crop focus, resolution, crop margin: compared by content), so its answers
are bit-identical to recomputing; a controller that re-plans on an unchanged map (the ROS
planner ticking faster than maps arrive) pays for the FMM once.

``DistanceFieldCache`` (an approximation the in-process agent uses):
With unknown space planned as free, the traversible grid mostly loses cells as the map
fills in, and removing cells can only lengthen paths: if no cell of the cached shortest
path from the agent has been blocked, that path is still shortest. The cache therefore
recomputes the FMM only when the goal changes, the path is cut, the agent has left the
field, or the field is ``refresh_steps`` old (cells freed by visits are picked up then).
"""

from __future__ import annotations

import hashlib
from collections import Counter, OrderedDict
from typing import Callable, Hashable, Optional, Tuple

import numpy as np

from goal_core.planning.local import descend

MAX_PATH_CELLS = 4000


def mask_digest(mask: Optional[np.ndarray]) -> bytes:
    """A 16-byte digest of a (H, W) bool mask's shape and content (None -> b'')."""
    if mask is None:
        return b''
    m = np.asarray(mask, dtype=bool)
    h = hashlib.blake2b(digest_size=16)
    h.update(np.asarray(m.shape, np.int64).tobytes())
    h.update(np.packbits(m, axis=None).tobytes())
    return h.digest()


class FieldMemo:
    """The last ``size`` distance fields, keyed by the content of their inputs.

    ``get(key_parts, compute)``: ``key_parts`` is a tuple of masks (digested by content)
    and plain hashable values; a hit returns the stored field, else ``compute()`` is run and
    stored. Stored fields are read-only (a caller cannot corrupt a later hit).
    """

    def __init__(self, size: int = 4):
        if size < 1:
            raise ValueError(f'FieldMemo size must be >= 1, got {size}')
        self.size = int(size)
        self._fields: 'OrderedDict[tuple, Tuple[np.ndarray, object]]' = OrderedDict()
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        self._fields.clear()

    def __len__(self) -> int:
        return len(self._fields)

    @staticmethod
    def key(parts: tuple) -> tuple:
        return tuple(mask_digest(p) if isinstance(p, np.ndarray) else p for p in parts)

    def get(self, parts: tuple, compute: Callable[[], np.ndarray]) -> np.ndarray:
        return self.get_checked(parts, lambda: (compute(), None), None)[0]

    def get_checked(self, parts: tuple, compute: Callable[[], Tuple[np.ndarray, object]],
                    serves: Optional[Callable[[np.ndarray, object], bool]]):
        """``get`` for fields that carry a note (e.g. how far a banded field reaches):
        ``compute()`` returns (field, note); a stored pair is reused only while
        ``serves(field, note)`` holds (always when ``serves`` is None), else it is computed
        again and replaced. Returns (field, note)."""
        key = self.key(parts)
        stored = self._fields.get(key)
        if stored is not None and (serves is None or serves(*stored)):
            self._fields.move_to_end(key)
            self.hits += 1
            return stored
        field, note = compute()
        field = np.asarray(field)
        field.setflags(write=False)
        self._fields[key] = (field, note)
        self._fields.move_to_end(key)
        while len(self._fields) > self.size:
            self._fields.popitem(last=False)
        self.misses += 1
        return field, note


def reframed(field: np.ndarray, row_offset: int, col_offset: int,
             shape: Tuple[int, int]) -> Optional[np.ndarray]:
    """``field`` moved into a ``shape`` grid whose cell ``(row_offset, col_offset)`` is its
    cell (0, 0) (the map grew on the same lattice); new cells ``inf``. None when it does not
    fit inside."""
    h, w = field.shape
    if row_offset < 0 or col_offset < 0 or row_offset + h > shape[0] or \
            col_offset + w > shape[1]:
        return None
    out = np.full(shape, np.inf)
    out[row_offset:row_offset + h, col_offset:col_offset + w] = field
    return out


class DistanceFieldCache:
    """One cached (H, W) field, keyed by a caller-chosen goal key. ``miss_reasons`` counts
    why a field was computed: ``'new goal'`` (another key, or none cached), ``'refresh'``
    (``refresh_steps`` old), ``'left the field'`` (another grid, or the agent's cell is
    ``inf``), ``'path cut'`` (the descent no longer reaches the goal, or crosses a cell that
    is no longer traversible)."""

    def __init__(self, refresh_steps: int = 10):
        self.refresh_steps = refresh_steps
        self._key: Optional[Hashable] = None
        self._field: Optional[np.ndarray] = None
        self._age = 0
        self._path: Optional[Tuple[np.ndarray, Tuple[int, int], np.ndarray]] = None
        self.hits = 0
        self.misses = 0
        self.miss_reasons: Counter = Counter()

    def clear(self) -> None:
        self._key, self._field, self._age, self._path = None, None, 0, None

    def path(self, field: np.ndarray, agent: Tuple[int, int]) -> np.ndarray:
        """(K+1, 2) int cells of the descent of ``field`` from ``agent`` (at most
        ``MAX_PATH_CELLS`` steps, read-only). The last descent of the cached field is
        remembered, so the validity check and a caller drawing the path share one."""
        agent = (int(agent[0]), int(agent[1]))
        memo = self._path
        if memo is not None and memo[0] is field and memo[1] == agent:
            return memo[2]
        cells = descend(field, agent, MAX_PATH_CELLS)
        cells.setflags(write=False)
        if field is self._field:
            self._path = (field, agent, cells)
        return cells

    def reframe(self, row_offset: int, col_offset: int, shape: Tuple[int, int]) -> bool:
        """Move the cached field into a grown grid on the same lattice (its cell (0, 0) at
        ``(row_offset, col_offset)`` of a ``shape`` grid; new cells ``inf``), so a map that
        grew keeps its goal's field; the usual checks then decide whether it still serves.
        False (and the cache cleared) when the old grid does not fit inside the new one."""
        if self._field is None:
            return False
        out = reframed(self._field, row_offset, col_offset, shape)
        if out is None:
            self.clear()
            return False
        self._field, self._path = out, None
        return True

    def get(self, key: Hashable, traversible: np.ndarray, agent: Tuple[int, int],
            compute: Callable[[], np.ndarray]) -> np.ndarray:
        """The field for ``key``: the cached one if still valid, else ``compute()``."""
        why = self.miss_reason(key, traversible, agent)
        if why is None:
            self._age += 1
            self.hits += 1
            return self._field
        self._field, self._key, self._age, self._path = compute(), key, 0, None
        self.misses += 1
        self.miss_reasons[why] += 1
        return self._field

    @property
    def key(self) -> Optional[Hashable]:
        """The goal key of the cached field (None: empty)."""
        return self._key

    def put(self, key: Hashable, field: np.ndarray) -> None:
        """Installs a field computed elsewhere (a background march) for ``key``, age 0
        (the caller counts why it was marched in ``miss_reasons``)."""
        self._field, self._key, self._age, self._path = field, key, 0, None
        self.misses += 1

    def serving(self, traversible: np.ndarray, agent: Tuple[int, int]):
        """(key, field) of the cached field while its path from ``agent`` is still open to
        its own goal, however old (what a decision may follow while a new field is
        marched elsewhere); else None."""
        if self.miss_reason(self._key, traversible, agent, ignore_age=True) is not None:
            return None
        self._age += 1
        self.hits += 1
        return self._key, self._field

    def miss_reason(self, key, traversible: np.ndarray, agent: Tuple[int, int],
                    ignore_age: bool = False) -> Optional[str]:
        """None while the cached field serves ``key`` from ``agent``, else why not."""
        field = self._field
        if field is None or key != self._key:
            return 'new goal'
        if self._age >= self.refresh_steps and not ignore_age:
            return 'refresh'
        if field.shape != traversible.shape or not np.isfinite(field[agent]):
            return 'left the field'
        path = self.path(field, agent)
        if field[tuple(path[-1])] > 0:
            return 'path cut'   # the descent no longer reaches the goal
        inner = path[1:]
        if len(inner) and not traversible[inner[:, 0], inner[:, 1]].all():
            return 'path cut'
        return None
