"""The success rule (ObjectNav v2 style): stop near a view point with the target in view.

An episode succeeds when the agent calls ``stop`` (1) within ``success_distance_m``
(geodesic, 1.0 m) of a *view point* of the target category, and (2) with at least
``min_visible_cells`` cells of a target instance in its camera's field of view from the
stop pose (line of sight on the true map, the camera seeing over furniture lower than
itself: ``goal_core.eval.visibility``). View points are the navigable cells within
``AgentConfig.success_distance_m`` of an instance, measured through free space and
furniture, never through walls (``goal_core.world.episodes.TargetDistances``). The same
geometric check is used in every observation mode, so ``gt``, ``gt2d`` and ``learned``
results are judged alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from goal_core.geometry import Pose2D
from goal_core.maps import SemanticMap
from goal_core.world.episodes import TargetDistances


@dataclass(frozen=True)
class SuccessConfig:
    """Attributes:
        success_distance_m: stop at most this far (geodesic) from a view point.
        require_visible: the target must be in view from the stop pose.
        min_visible_cells: how many target cells must be in view.
    """

    success_distance_m: float = 1.0
    require_visible: bool = True
    min_visible_cells: int = 1


@dataclass(frozen=True)
class SuccessCheck:
    """Attributes: distance_m (geodesic to the nearest view point), visible, success."""

    distance_m: float
    visible: bool
    success: bool


def judge_stop(distances: TargetDistances, truth: SemanticMap, heights_m, target: str,
               pose: Pose2D, called_stop: bool,
               cfg: SuccessConfig = SuccessConfig()) -> SuccessCheck:
    """Apply the success rule at the final ``pose``."""
    from goal_core.eval.visibility import target_visible
    dist = distances.distance(target, pose.x, pose.y)
    visible = target_visible(truth, target, pose, heights_m=heights_m,
                             min_cells=cfg.min_visible_cells)
    near = math.isfinite(dist) and dist <= cfg.success_distance_m + 1e-9
    ok = bool(called_stop and near and (visible or not cfg.require_visible))
    return SuccessCheck(float(dist), bool(visible), ok)
