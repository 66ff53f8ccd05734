"""Tiny synthetic partial/full map pairs (for tests and smoke runs, not for shipping).

A rectangular room with walls and a few co-occurring object blobs (chair next to
table, towel next to sink...), and a partial map that reveals a random rectangle.
Items look like world ``MapPair``s (``partial``, ``full`` bool (C, H, W), ``geometry``,
``seed``, ``mask_kind``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry

PAIRS = ((0, 1), (9, 12), (6, 4), (10, 15), (5, 13))  # (anchor, companion) MP3D indices


@dataclass
class SyntheticPair:
    partial: np.ndarray
    full: np.ndarray
    geometry: MapGeometry
    seed: int
    mask_kind: str = 'synthetic'


def synthetic_pair(seed: int, size: int = 48, n_categories: int = 21) -> SyntheticPair:
    rng = np.random.default_rng(seed)
    c = FIRST_CATEGORY_CHANNEL + n_categories
    full = np.zeros((c, size, size), bool)
    full[0, 2:-2, 2:-2] = True
    full[1, 1, 1:-1] = full[1, -2, 1:-1] = full[1, 1:-1, 1] = full[1, 1:-1, -2] = True
    for _ in range(rng.integers(1, 3)):
        a, b = PAIRS[rng.integers(len(PAIRS))]
        r, col = rng.integers(5, size - 12, size=2)
        full[FIRST_CATEGORY_CHANNEL + a, r:r + 3, col:col + 3] = True
        dr, dc = rng.integers(4, 7, size=2)
        full[FIRST_CATEGORY_CHANNEL + b, r + dr:r + dr + 3, col + dc:col + dc + 3] = True
    vis = np.zeros((size, size), bool)
    h, w = rng.integers(size // 4, size // 2, size=2)
    r0, c0 = rng.integers(0, size - h), rng.integers(0, size - w)
    vis[r0:r0 + h, c0:c0 + w] = True
    return SyntheticPair(full & vis[None], full, MapGeometry(size, size), seed)


class SyntheticDataset:
    def __init__(self, n: int, size: int = 48, offset: int = 0):
        self.n, self.size, self.offset = n, size, offset

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> SyntheticPair:
        if not 0 <= i < self.n:
            raise IndexError(i)
        return synthetic_pair(self.offset + i, self.size)
