"""The stop rule: stop only where the observed target is within reach."""

from __future__ import annotations

import math

from goal_core.planning.config import PlannerConfig


def should_stop(target_observed: bool, distance_to_region_m: float,
                cfg: PlannerConfig = PlannerConfig()) -> bool:
    """True when the target is in the agent's map and the agent stands in its goal region
    (traversible cells within ``cfg.stop_distance_m`` of a target cell, not across walls):
    ``distance_to_region_m`` (geodesic) is at most ``cfg.stop_tolerance_m``."""
    return bool(target_observed and math.isfinite(distance_to_region_m)
                and distance_to_region_m <= cfg.stop_tolerance_m)
