"""Collision detection (a forward step that barely moved) and the blocked-cell stamp."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry
from goal_core.planning.actions import MOVE_FORWARD, TURN_RIGHT
from goal_core.planning.config import PlannerConfig


@dataclass(frozen=True)
class CollisionEvent:
    """Outcome of one step's collision check.

    Attributes:
        collided: the last forward step moved less than the threshold.
        consecutive: collisions in a row so far (0 after a clean step).
        stamped_cells: number of cells newly blocked.
        recover: the agent should run a recovery manoeuvre.
    """

    collided: bool
    consecutive: int
    stamped_cells: int
    recover: bool


class CollisionTracker:
    """Keeps the (H, W) mask of cells blocked by collisions for one episode."""

    def __init__(self, geometry: MapGeometry, cfg: PlannerConfig = PlannerConfig()):
        self.geometry = geometry
        self.cfg = cfg
        self.mask = np.zeros(geometry.shape, dtype=bool)
        self.consecutive = 0

    def update(self, before: Pose2D, after: Pose2D, action: str,
               collided: Optional[bool] = None) -> CollisionEvent:
        """Check the step ``before -> after`` taken with ``action``.

        ``collided`` overrides the displacement test when the simulator reports it.
        """
        if action != MOVE_FORWARD:
            return CollisionEvent(False, self.consecutive, 0, False)
        moved = math.hypot(after.x - before.x, after.y - before.y)
        hit = bool(collided) if collided is not None else moved < self.cfg.collision_threshold_m
        if not hit:
            self.consecutive = 0
            return CollisionEvent(False, 0, 0, False)
        self.consecutive += 1
        width = min(2 * self.consecutive - 1, self.cfg.collision_width_max_cells)
        n = self._stamp(after, width)
        n_rec = max(1, self.cfg.recovery_after_collisions)
        recover = self.consecutive % n_rec == 0
        return CollisionEvent(True, self.consecutive, n, recover)

    def _stamp(self, pose: Pose2D, width_cells: int) -> int:
        """Block a strip ``width_cells`` wide in front of ``pose``; returns new cells blocked."""
        res = self.geometry.resolution_m
        near, far = self.cfg.collision_stamp_near_m, self.cfg.collision_stamp_far_m
        along = np.arange(near, far + 1e-9, res / 2)
        across = (np.arange(width_cells) - (width_cells - 1) / 2.0) * res
        a, b = np.meshgrid(along, across)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        xs = pose.x + a * c - b * s
        ys = pose.y + a * s + b * c
        rows, cols = self.geometry.world_to_cell(xs.ravel(), ys.ravel())
        ok = self.geometry.contains(rows, cols)
        rows, cols = rows[ok], cols[ok]
        before = int(self.mask.sum())
        self.mask[rows, cols] = True
        return int(self.mask.sum()) - before


def recovery_actions(cfg: PlannerConfig = PlannerConfig(), turn_angle_deg: float = 30.0) -> list:
    """Back out of a dead end: turn about 90 deg (alternating sides is up to the caller)."""
    n = max(1, int(round(90.0 / turn_angle_deg)))
    return [TURN_RIGHT] * n + [MOVE_FORWARD]

