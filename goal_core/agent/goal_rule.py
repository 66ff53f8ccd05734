"""The adaptive waypoint-replacement rule (GOAL's "too close / too far / stuck")."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Tuple

from goal_core.agent.config import GoalUpdateConfig

NO_GOAL = 'no_goal'
CLOSE = 'close'
FAR = 'far'
DEADLOCK = 'deadlock'
UNREACHABLE = 'unreachable'
OBSERVED = 'observed'


@dataclass(frozen=True)
class UpdateDecision:
    """Whether to choose a new waypoint now, and why ('' when not)."""

    update: bool
    reason: str = ''


class GoalUpdateRule:
    """Stateful rule: feed it every position; ask it each step whether to replace the goal."""

    def __init__(self, cfg: GoalUpdateConfig = GoalUpdateConfig()):
        self.cfg = cfg
        self._history: deque = deque(maxlen=max(1, cfg.deadlock_steps))

    def reset(self) -> None:
        self._history.clear()

    def record_position(self, xy_m: Tuple[float, float]) -> None:
        self._history.append((float(xy_m[0]), float(xy_m[1])))

    def deadlocked(self) -> bool:
        """The last ``deadlock_steps`` positions all lie within the radius of the oldest."""
        if len(self._history) < self.cfg.deadlock_steps:
            return False
        x0, y0 = self._history[0]
        return all(math.hypot(x - x0, y - y0) <= self.cfg.deadlock_radius_m
                   for x, y in self._history)

    def decide(self, has_goal: bool, distance_cells: float, goal_age_steps: int,
               goal_observed: bool = False) -> UpdateDecision:
        """Check the conditions in order: no goal, unreachable, deadlock, close, far, observed.

        Args:
            has_goal: a waypoint is set.
            distance_cells: geodesic distance (cells) from the agent to the waypoint (inf =
                unreachable).
            goal_age_steps: steps since the waypoint was chosen.
            goal_observed: the waypoint cell has been observed (used only when configured).
        """
        cfg = self.cfg
        if not has_goal:
            return UpdateDecision(True, NO_GOAL)
        if not math.isfinite(distance_cells):
            return UpdateDecision(True, UNREACHABLE)
        if self.deadlocked():
            self._history.clear()
            return UpdateDecision(True, DEADLOCK)
        if distance_cells <= cfg.close_cells:
            return UpdateDecision(True, CLOSE)
        if distance_cells >= cfg.far_cells and goal_age_steps >= cfg.far_min_steps:
            return UpdateDecision(True, FAR)
        if cfg.replace_when_observed and goal_observed:
            return UpdateDecision(True, OBSERVED)
        return UpdateDecision(False)
