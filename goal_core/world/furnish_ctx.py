"""Shared helpers of the furnishing rules: a room placer plus random size/chance helpers."""

from __future__ import annotations

import math
from typing import Optional

from goal_core.world.placement import RoomPlacer
from goal_core.world.scene import ObjectInstance

OPPOSITE = {'S': 'N', 'N': 'S', 'W': 'E', 'E': 'W'}


class FurnishContext:
    """A room placer plus the random helpers the rules share."""

    def __init__(self, placer: RoomPlacer, density: float, version: int = 3):
        self.p = placer
        self.rng = placer.rng
        self.density = density
        self.version = version      # generator version: rules added in 3 are skipped in 2

    def chance(self, prob: float) -> bool:
        return self.rng.random() < min(1.0, prob * self.density)

    def size(self, w, d, h):
        return tuple(round(float(self.rng.uniform(*r)), 2) for r in (w, d, h))

    def count(self, lo: int, hi: int) -> int:
        return int(self.rng.integers(lo, hi + 1))

    def pictures(self, n: int, sides=('S', 'N', 'W', 'E')):
        for _ in range(n):
            self.p.mounted('picture', self.rng.uniform(0.4, 1.2), self.rng.uniform(0.3, 0.9),
                           self.rng.uniform(1.4, 1.7), sides=sides)

    def plant(self):
        self.p.against_wall('plant', self.size((0.3, 0.6), (0.3, 0.6), (0.4, 1.5)), corner=True)

    def cabinet(self, w=(0.6, 1.2), d=(0.35, 0.6), h=(0.8, 2.0)):
        return self.p.against_wall('cabinet', self.size(w, d, h))

    def mounted_near(self, anchor: ObjectInstance, category: str, width, height, z_center,
                     max_dist: float = 1.5, tries: int = 20) -> Optional[ObjectInstance]:
        """A wall-mounted object within ``max_dist`` of ``anchor``'s centre."""
        for _ in range(tries):
            obj = self.p.mounted(category, width, height, z_center, tries=1)
            if obj is None:
                continue
            if math.dist(obj.center[:2], anchor.center[:2]) <= max_dist:
                return obj
            self.p.remove(obj)
        return None


def side_of(obj: ObjectInstance) -> str:
    """Which wall an against-the-wall object backs onto, from its yaw."""
    k = int(round(obj.yaw / (math.pi / 2))) % 4
    return {0: 'S', 1: 'E', 2: 'N', 3: 'W'}[k]
