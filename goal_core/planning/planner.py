"""One planning step: traversible grid -> distance field -> short-term goal -> action.

``plan_step`` is the whole local planner as one call with plain inputs; the agent and
the ROS planner node both use it. Two kinds of goal:

* a waypoint (one cell, usually in unknown space): the goal region is the cell grown by
  ``goal_radius_m``;
* the observed target (``goal_is_target``): the goal region is every traversible cell
  within ``stop_distance_m`` of a target cell, measured without crossing walls (the
  agent's own "view points"; objects often sit on or inside other furniture). The stop
  rule fires once the agent stands inside that region.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
from scipy import ndimage

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry
from goal_core.planning.actions import (STOP, VelocityCommand, discrete_action, heading_error,
                                        velocity_command)
from goal_core.planning.config import PlannerConfig
from goal_core.planning.field_cache import FieldMemo
from goal_core.planning.fmm import geodesic_distance
from goal_core.planning.local import ShortTermGoal, short_term_goal
from goal_core.planning.stop import should_stop
from goal_core.planning.traversible import dilate


@dataclass(frozen=True)
class FieldPlan:
    """``plan_step``'s answer with the distance field it descended.

    Attributes:
        result: the plan.
        field: (H, W) float64 geodesic metres to the goal region (inf = unreachable).
    """

    result: 'PlanResult'
    field: np.ndarray


@dataclass(frozen=True)
class PlanResult:
    """What to do now.

    Attributes:
        action: 'move_forward' | 'turn_left' | 'turn_right' | 'stop'.
        velocity: the equivalent (v, omega) command for a wheeled robot.
        stg: the short-term goal.
        distance_m: geodesic distance from the agent to the goal region (inf = unreachable).
        reachable: the goal region can be reached on the traversible grid.
        stop: the stop rule fired (only when the goal is the target).
    """

    action: str
    velocity: VelocityCommand
    stg: ShortTermGoal
    distance_m: float
    reachable: bool
    stop: bool


def grow_through(mask: np.ndarray, radius_cells: float,
                 walls: Optional[np.ndarray] = None) -> np.ndarray:
    """Cells within ``radius_cells`` of ``mask``; with ``walls``, not reached across a wall
    (3x3 growth masked by non-wall cells, intersected with the Euclidean disk)."""
    mask = np.asarray(mask, dtype=bool)
    disk_grown = dilate(mask, radius_cells)
    n = int(np.ceil(radius_cells))
    if walls is None or n < 1 or not mask.any():
        return disk_grown
    (r0, r1), (c0, c1) = _bbox(mask, n + 1)
    sub = mask[r0:r1, c0:c1]
    passable = ~np.asarray(walls[r0:r1, c0:c1], dtype=bool) | sub
    grown = ndimage.binary_dilation(sub, structure=np.ones((3, 3), bool), iterations=n,
                                    mask=passable)
    out = np.zeros_like(mask)
    out[r0:r1, c0:c1] = grown
    return out & disk_grown


def goal_region(goal_mask: np.ndarray, traversible: np.ndarray, geometry: MapGeometry,
                cfg: PlannerConfig = PlannerConfig(), goal_is_target: bool = False,
                walls: Optional[np.ndarray] = None) -> np.ndarray:
    """(H, W) bool cells the agent should reach (see the module docstring)."""
    res = geometry.resolution_m
    if not goal_is_target:
        return grow_through(goal_mask, cfg.goal_radius_m / res, walls)
    region = grow_through(goal_mask, cfg.stop_distance_m / res, walls) & traversible
    if not region.any():  # nothing traversible near the target yet: aim at the object itself
        region = grow_through(goal_mask, cfg.goal_radius_m / res, walls)
    return region


def distance_field(traversible: np.ndarray, region: np.ndarray, geometry: MapGeometry,
                   cfg: PlannerConfig = PlannerConfig(),
                   focus: Optional[np.ndarray] = None,
                   memo: Optional[FieldMemo] = None) -> np.ndarray:
    """Geodesic metres to the goal ``region`` (inf where unreachable).

    When ``focus`` (H, W bool, e.g. known cells) is given and ``cfg.crop_margin_cells`` > 0,
    the FMM runs only on the bounding box of focus and region plus the margin. With a
    ``memo`` the field of identical inputs is reused (read-only, bit-identical).
    """
    if memo is not None:
        return memo.get((traversible, region, focus, float(geometry.resolution_m),
                         int(cfg.crop_margin_cells)),
                        lambda: distance_field(traversible, region, geometry, cfg, focus))
    res = geometry.resolution_m
    if focus is None or cfg.crop_margin_cells <= 0 or not region.any():
        return geodesic_distance(traversible, region, res)
    (r0, r1), (c0, c1) = _bbox(region | focus, cfg.crop_margin_cells)
    out = np.full(traversible.shape, np.inf)
    out[r0:r1, c0:c1] = geodesic_distance(traversible[r0:r1, c0:c1], region[r0:r1, c0:c1], res)
    return out


@dataclass(frozen=True)
class Band:
    """How far a banded field is exact: every cell nearer the goal region than
    ``exact_below_m`` has the value of the whole field (``banded_distance_field``)."""

    exact_below_m: float


def banded_distance_field(traversible: np.ndarray, region: np.ndarray, geometry: MapGeometry,
                          agent: Tuple[int, int], cfg: PlannerConfig = PlannerConfig(),
                          focus: Optional[np.ndarray] = None,
                          memo: Optional[FieldMemo] = None,
                          hint_m: float = 0.0) -> np.ndarray:
    """``distance_field`` exact wherever it is below the agent's own distance, ``inf``
    farther out: what the step and the path down the field read (a descent only visits
    smaller values), for a fraction of the march when the goal is near. An agent cut off
    from the region (not 8-connected to it, so ``inf`` in the whole field) gets an all-inf
    field without a march.

    The march stops at a band about 1.5 times the straight-line distance from the agent
    to the region plus 2 m, or 1.2 times ``hint_m`` (e.g. the agent's distance one step
    ago) plus 1 m if that is farther, and runs on the box of the region grown by that band
    (a cell nearer than the band, and its whole shortest path, lies in it), inside the
    ``focus`` crop. When the agent is not well inside the band, the whole field is computed
    (``distance_field``), so the answer never depends on the guess. With ``memo``, a
    field of identical inputs is reused while the agent stays inside its band.
    """
    res = geometry.resolution_m
    r, c = int(agent[0]), int(agent[1])

    def serves(field, band) -> bool:
        d = field[r, c]
        return band is None or (np.isfinite(d) and d < band.exact_below_m)

    def compute():
        return _banded(traversible, region, geometry, (r, c), cfg, focus, hint_m)

    if memo is None:
        return compute()[0]
    return memo.get_checked((traversible, region, focus, float(res), int(cfg.crop_margin_cells),
                             'banded'), compute, serves)[0]


def _banded(traversible, region, geometry, agent, cfg, focus, hint_m):
    """(field, ``Band`` or None for a whole field)."""
    res = geometry.resolution_m
    rr, cc = np.nonzero(region)
    if rr.size == 0:
        return distance_field(traversible, region, geometry, cfg, focus), None
    h, w = traversible.shape
    (f0, f1), (g0, g1) = _bbox(region | focus, cfg.crop_margin_cells) \
        if focus is not None and cfg.crop_margin_cells > 0 else ((0, h), (0, w))
    if not _connected(traversible[f0:f1, g0:g1] | region[f0:f1, g0:g1], region[f0:f1, g0:g1],
                      (agent[0] - f0, agent[1] - g0)):
        # The whole field is inf on the agent's component too: no march. (Band 0: never
        # served to another agent cell.)
        return np.full(traversible.shape, np.inf), Band(0.0)
    straight = float(np.sqrt(((rr - agent[0]) ** 2 + (cc - agent[1]) ** 2).min()))
    hint = hint_m / res if np.isfinite(hint_m) else 0.0
    band = int(np.ceil(max(1.5 * straight + 2.0 / res, 1.2 * hint + 1.0 / res))) + 2
    (r0, r1), (c0, c1) = _bbox(region, band)
    r0, r1, c0, c1 = max(r0, f0), min(r1, f1), max(c0, g0), min(c1, g1)
    if r1 - r0 >= h and c1 - c0 >= w and band * band * 4 >= h * w:
        return distance_field(traversible, region, geometry, cfg, focus), None
    out = np.full(traversible.shape, np.inf)
    out[r0:r1, c0:c1] = geodesic_distance(traversible[r0:r1, c0:c1], region[r0:r1, c0:c1],
                                          res, band_cells=band)
    limit = (band - 1.5) * res
    d = out[agent]
    if not (np.isfinite(d) and d < limit):      # the agent is beyond the band: all of it
        return distance_field(traversible, region, geometry, cfg, focus), None
    return out, Band(limit)


def _connected(free: np.ndarray, region: np.ndarray, cell) -> bool:
    """Whether ``cell`` is 8-connected to ``region`` through ``free`` (the connectivity
    ``geodesic_distance`` keeps finite values on)."""
    r, c = int(cell[0]), int(cell[1])
    if not (0 <= r < free.shape[0] and 0 <= c < free.shape[1]) or not free[r, c]:
        return False
    labels, _ = ndimage.label(free, structure=np.ones((3, 3), bool))
    return bool((labels[region] == labels[r, c]).any())


def _bbox(mask: np.ndarray, margin: int):
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    h, w = mask.shape
    return ((max(rows[0] - margin, 0), min(rows[-1] + margin + 1, h)),
            (max(cols[0] - margin, 0), min(cols[-1] + margin + 1, w)))


def plan_step(traversible: np.ndarray, goal_mask: np.ndarray, pose: Pose2D,
              geometry: MapGeometry, cfg: PlannerConfig = PlannerConfig(),
              goal_is_target: bool = False, focus: Optional[np.ndarray] = None,
              walls: Optional[np.ndarray] = None) -> PlanResult:
    """Plan one step toward ``goal_mask`` from ``pose``.

    Args:
        traversible: (H, W) bool, from ``traversible_map`` (agent cell already cleared).
        goal_mask: (H, W) bool goal cells (a waypoint or every observed target cell).
        pose: agent pose in the map frame (metres, rad).
        geometry: the map geometry.
        goal_is_target: the goal cells are the observed target; enables the stop rule.
        focus: optional (H, W) bool (known cells) to crop the FMM around.
        walls: optional (H, W) bool; goal regions do not grow across them.
    """
    return plan_step_field(traversible, goal_mask, pose, geometry, cfg, goal_is_target, focus,
                           walls).result


def plan_step_field(traversible: np.ndarray, goal_mask: np.ndarray, pose: Pose2D,
                    geometry: MapGeometry, cfg: PlannerConfig = PlannerConfig(),
                    goal_is_target: bool = False, focus: Optional[np.ndarray] = None,
                    walls: Optional[np.ndarray] = None,
                    memo: Optional[FieldMemo] = None, banded: bool = False,
                    band_hint_m: float = 0.0) -> FieldPlan:
    """``plan_step`` that also returns the field; ``memo`` reuses the FMM of identical
    inputs (same answer, bit for bit). ``banded``: the field is exact only below the
    agent's distance (``banded_distance_field``, ``band_hint_m`` its ``hint_m``): the same
    step, usually for less."""
    agent = agent_cell(pose, geometry)
    region = goal_region(goal_mask, traversible, geometry, cfg, goal_is_target, walls)
    if focus is not None:
        focus = np.asarray(focus, dtype=bool).copy()
        focus[agent] = True
    if banded:
        field = banded_distance_field(traversible, region, geometry, agent, cfg, focus, memo,
                                      band_hint_m)
    else:
        field = distance_field(traversible, region, geometry, cfg, focus, memo)
    return FieldPlan(plan_from_field(field, goal_mask, pose, geometry, cfg, goal_is_target),
                     field)


def plan_from_field(field: np.ndarray, goal_mask: np.ndarray, pose: Pose2D,
                    geometry: MapGeometry, cfg: PlannerConfig = PlannerConfig(),
                    goal_is_target: bool = False) -> PlanResult:
    """``plan_step`` with the goal region's distance field already computed."""
    agent = agent_cell(pose, geometry)
    stg = short_term_goal(field, agent, cfg.step_cells)
    dist = stg.distance_m
    if goal_is_target and should_stop(True, dist, cfg):
        return PlanResult(STOP, VelocityCommand(0.0, 0.0), stg, dist, True, True)
    if not stg.reachable or stg.cell == agent:
        aim = _nearest_cell(goal_mask, agent)  # at the region (or cut off): face the goal
    else:
        aim = stg.cell
    tx, ty = geometry.cell_to_world(aim[0], aim[1])
    err = heading_error(pose.x, pose.y, pose.yaw, float(tx), float(ty))
    action = discrete_action(err, cfg)
    return PlanResult(action, velocity_command(err, dist, cfg), stg, dist, stg.reachable, False)


def agent_cell(pose: Pose2D, geometry: MapGeometry) -> Tuple[int, int]:
    """The (row, col) of ``pose``, clamped to the grid."""
    r, c = geometry.world_to_cell(pose.x, pose.y)
    r = int(np.clip(r, 0, geometry.height - 1))
    c = int(np.clip(c, 0, geometry.width - 1))
    return r, c


def _nearest_cell(mask: np.ndarray, cell: Tuple[int, int]) -> Tuple[int, int]:
    rr, cc = np.nonzero(mask)
    if rr.size == 0:
        return cell
    k = int(np.argmin((rr - cell[0]) ** 2 + (cc - cell[1]) ** 2))
    return int(rr[k]), int(cc[k])
