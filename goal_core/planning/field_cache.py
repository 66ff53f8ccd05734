"""Reuse a goal's distance field across steps while its path stays open.

With unknown space planned as free, the traversible grid mostly loses cells as the map
fills in, and removing cells can only lengthen paths: if no cell of the cached shortest
path from the agent has been blocked, that path is still shortest. The cache therefore
recomputes the FMM only when the goal changes, the path is cut, the agent has left the
field, or the field is ``refresh_steps`` old (cells freed by visits are picked up then).
"""

from __future__ import annotations

from typing import Callable, Hashable, Optional, Tuple

import numpy as np

from goal_core.planning.local import descend

MAX_PATH_CELLS = 4000


class DistanceFieldCache:
    """One cached (H, W) field, keyed by a caller-chosen goal key."""

    def __init__(self, refresh_steps: int = 10):
        self.refresh_steps = refresh_steps
        self._key: Optional[Hashable] = None
        self._field: Optional[np.ndarray] = None
        self._age = 0
        self.hits = 0
        self.misses = 0

    def clear(self) -> None:
        self._key, self._field, self._age = None, None, 0

    def get(self, key: Hashable, traversible: np.ndarray, agent: Tuple[int, int],
            compute: Callable[[], np.ndarray]) -> np.ndarray:
        """The field for ``key``: the cached one if still valid, else ``compute()``."""
        if self._valid(key, traversible, agent):
            self._age += 1
            self.hits += 1
            return self._field
        self._field, self._key, self._age = compute(), key, 0
        self.misses += 1
        return self._field

    def _valid(self, key, traversible: np.ndarray, agent: Tuple[int, int]) -> bool:
        field = self._field
        if field is None or key != self._key or self._age >= self.refresh_steps:
            return False
        if field.shape != traversible.shape or not np.isfinite(field[agent]):
            return False
        path = descend(field, agent, MAX_PATH_CELLS)
        if field[tuple(path[-1])] > 0:
            return False  # the descent no longer reaches the goal
        inner = path[1:]
        return bool(traversible[inner[:, 0], inner[:, 1]].all()) if len(inner) else True
