"""The ObjectNav agent: map -> (imagine) -> choose a goal -> plan -> act, once per step."""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple

import numpy as np
from scipy import ndimage

from goal_core.agent.config import ObjectNavConfig
from goal_core.agent.detection import category_cells
from goal_core.agent.goal_rule import DEADLOCK, UNREACHABLE, GoalUpdateRule
from goal_core.agent.observation import Mapper, Observation
from goal_core.agent.policies.base import PolicyContext, Proposal, WaypointPolicy
from goal_core.geometry import Pose2D
from goal_core.maps import (FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL,
                            MapGeometry, SemanticMap)
from goal_core.planning import (STOP, TURN_LEFT, TURN_RIGHT, CollisionTracker, PlanResult,
                                recovery_actions)
from goal_core.planning.actions import heading_error
from goal_core.planning.field_cache import DistanceFieldCache
from goal_core.planning.fmm import coarse_geodesic_distance
from goal_core.planning.planner import agent_cell, distance_field, goal_region, plan_from_field
from goal_core.planning.traversible import (DilationCache, TraversibleMap, dilate, disk,
                                            traversible_from_occupancy)

logger = logging.getLogger(__name__)

NO_PROGRESS = 'no_progress'


@dataclass
class AgentStats:
    """Per-episode counters and seconds per stage (mapping, segmentation, imagination, planning)."""

    steps: int = 0
    collisions: int = 0
    proposals: Dict[str, int] = field(default_factory=dict)
    update_reasons: Dict[str, int] = field(default_factory=dict)
    imaginations: int = 0
    first_seen_step: Optional[int] = None   # step at which the target first entered the map
    inspections: int = 0    # tentative targets looked at and forgotten (learned mode)
    timings: Dict[str, float] = field(default_factory=dict)

    def add_time(self, stage: str, seconds: float) -> None:
        self.timings[stage] = self.timings.get(stage, 0.0) + seconds


class ObjectNavAgent:
    """Drives to an instance of ``target`` with one waypoint policy and the FMM planner."""

    def __init__(self, policy: WaypointPolicy, mapper: Mapper,
                 cfg: ObjectNavConfig = ObjectNavConfig(), seed: int = 0):
        self.policy = policy
        self.mapper = mapper
        self.cfg = cfg
        self.seed = seed
        self.rule = GoalUpdateRule(cfg.goal_update)

    # ---------------------------------------------------------------- episode
    def reset(self, target: str, geometry: MapGeometry, seed: Optional[int] = None) -> None:
        """Start an episode on ``geometry``: the agent's own fixed-size map (the evaluation
        centres it on the start pose; nothing about the house is in it).

        Every per-step computation runs on the *active window*: the cells within sensor
        range of any pose so far plus ``cfg.window_margin_m``, rounded out to
        ``cfg.window_block_cells`` (it only grows), so a large map costs what the explored
        part of it costs."""
        self.target = target
        self.full_geometry = geometry
        episode_seed = self.seed if seed is None else seed
        self.rng = np.random.default_rng(episode_seed)
        self.mapper.reset(geometry)
        self.policy.reset(target, seed=episode_seed)
        self.rule.reset()
        self.collisions = CollisionTracker(geometry, self.cfg.planner)
        self._full = {name: np.zeros(geometry.shape, bool)
                      for name in ('visited', 'assumed_free', 'invalid', 'target_invalid',
                                   'tentative_invalid')}
        self._bbox: Optional[Tuple[int, int, int, int]] = None
        self._win: Optional[Tuple[int, int, int, int]] = None
        self.waypoint: Optional[Tuple[int, int]] = None   # full-map (row, col)
        self.waypoint_age = 0
        self._wp_best, self._wp_stall = np.inf, 0
        self.last_proposal: Optional[Proposal] = None
        self.last_plan: Optional[PlanResult] = None
        self.semantic: Optional[SemanticMap] = None
        self._queue: deque = deque()
        self._chasing_target = False
        self._tentative: Optional[np.ndarray] = None   # full-map flat (K, H, W) indices
        self._chasing_tentative = False
        self._inspected = 0
        self._prev: Optional[Tuple[Pose2D, str]] = None
        self.stats = AgentStats()
        self.fields = DistanceFieldCache(self.cfg.field_refresh_steps)
        self._dilation = DilationCache()      # obstacles dilated where they changed
        self._objmax = np.zeros(geometry.shape, np.float32)  # max over category channels
        self._set_window(self._window_for(geometry.world_to_cell(0.0, 0.0), initial=True))

    # ------------------------------------------------------------------- step
    def step(self, obs: Observation) -> str:
        """One decision: returns 'move_forward' | 'turn_left' | 'turn_right' | 'stop'."""
        t0 = time.perf_counter()
        full = self.full_geometry
        r, c = (int(v) for v in full.world_to_cell(obs.pose.x, obs.pose.y))
        win = self._window_for((r, c))
        if win != self._win:
            self._set_window(win)
        self.stats.add_time('planning', time.perf_counter() - t0)
        self._track_motion(obs)
        semantic = self._update_map(obs)
        self._mark_blind_zone(semantic, obs.pose)
        if self.stats.first_seen_step is None and self._target_mask(semantic).any():
            self.stats.first_seen_step = self.stats.steps
        t0 = time.perf_counter()
        grid = self._planning_grid(semantic, obs.pose)
        plan = self._plan_to_goal(semantic, grid, obs.pose)
        action = self._act(plan)
        self.stats.add_time('planning', time.perf_counter() - t0 - self._imagine_s)
        self._prev = (obs.pose, action)
        self.stats.steps += 1
        return action

    # ------------------------------------------------------------- internals
    def _track_motion(self, obs: Observation) -> None:
        cell = self._cell(obs.pose)
        self.visited |= _disk_at(self.geometry.shape, cell, self.cfg.planner.visited_radius_cells)
        self.rule.record_position((obs.pose.x, obs.pose.y))
        if self._prev is None:
            return
        before, action = self._prev
        event = self.collisions.update(before, obs.pose, action, obs.collided)
        if event.collided:
            self.stats.collisions += 1
        if event.recover and not self._queue:
            self._queue.extend(recovery_actions(self.cfg.planner, self.cfg.turn_angle_deg))

    def _update_map(self, obs: Observation) -> SemanticMap:
        update = self.mapper.update(obs)
        for stage, s in update.timings.items():
            self.stats.add_time(stage, s)
        self.full_semantic = update.semantic
        self._tentative = update.tentative
        r0, r1, c0, c1 = self._win
        box = update.changed if update.changed is not None else self._win
        b0, b1, b2, b3 = box
        if b1 > b0 and b3 > b2:
            self._objmax[b0:b1, b2:b3] = update.semantic.data[FIRST_CATEGORY_CHANNEL:,
                                                              b0:b1, b2:b3].max(axis=0)
        self.semantic = SemanticMap(update.semantic.data[:, r0:r1, c0:c1], self.geometry,
                                    update.semantic.categories)
        return self.semantic

    def _mark_blind_zone(self, semantic: SemanticMap, pose: Pose2D) -> None:
        """Assume the floor wedge in front of the camera free, up to the first mapped
        obstacle on each ray: the wedge never reaches through a wall (a wedge that did
        left free cells outside the house, i.e. frontiers that never go away)."""
        if self.cfg.blind_zone_m <= 0:
            return
        thr = self.cfg.planner.obstacle_threshold
        blocked = (semantic.data[OBSTACLE_CHANNEL] > thr) | (self._objmax[self._collision_view]
                                                             > thr)
        self.assumed_free |= _wedge_at(self.geometry, pose, self.cfg.blind_zone_m,
                                       self.cfg.camera_hfov_deg, blocked)

    def _planning_grid(self, semantic: SemanticMap, pose: Pose2D) -> TraversibleMap:
        """``traversible_map`` of the window, from the cached category summary."""
        pc = self.cfg.planner
        thr = pc.obstacle_threshold
        data = semantic.data
        objects = self._objmax[self._collision_view] > thr
        obstacle = data[OBSTACLE_CHANNEL] > thr
        free = data[FREE_CHANNEL] > thr
        occupied = obstacle | objects if pc.objects_are_obstacles else obstacle
        known = free | obstacle | objects
        grid = traversible_from_occupancy(occupied, known, pc,
                                          self.collisions.mask[self._collision_view],
                                          self.visited, self._cell(pose),
                                          self.geometry.resolution_m, free=free,
                                          dilation=self._dilation)
        grid.walls = obstacle & ~objects
        return grid

    def _target_mask(self, semantic: SemanticMap) -> np.ndarray:
        seen = semantic.category(self.target) > self.cfg.policy.target_threshold
        return seen & ~self.target_invalid

    def _plan_to_goal(self, semantic: SemanticMap, grid: TraversibleMap,
                      pose: Pose2D) -> Optional[PlanResult]:
        """Go to the target once it is segmented; otherwise to the policy's waypoint."""
        self._imagine_s = 0.0
        target = self._target_mask(semantic)
        if target.any():
            if not self._chasing_target:
                # Deadlock is judged per goal: time spent turning before the target came into
                # view must not count, or a target seen during a look-around is forgotten.
                self.rule.reset()
                self._chasing_target = True
            plan = self._plan_to_target(grid, target, pose)
            if plan is not None:
                return plan
        self._chasing_target = False
        tentative = self._tentative_mask(semantic)
        if tentative is not None and tentative.any():
            if not self._chasing_tentative:
                self.rule.reset()
                self._chasing_tentative, self._inspected = True, 0
            plan = self._plan_to_tentative(grid, tentative, pose)
            if plan is not None:
                return plan
        self._chasing_tentative = False
        return self._plan_to_waypoint(semantic, grid, pose)

    def _tentative_mask(self, semantic: SemanticMap) -> Optional[np.ndarray]:
        """Window mask of the target's tentative cells not yet inspected (None: none)."""
        if self._tentative is None or self._tentative.size == 0:
            return None
        k = semantic.categories.channel(self.target) - FIRST_CATEGORY_CHANNEL
        full = self.full_geometry
        rows, cols = category_cells(self._tentative, (len(semantic.categories),) + full.shape, k)
        r0, r1, c0, c1 = self._win
        inside = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
        if not inside.any():
            return None
        mask = np.zeros(self.geometry.shape, bool)
        mask[rows[inside] - r0, cols[inside] - c0] = True
        return mask & ~self.tentative_invalid & ~self.target_invalid

    def _plan_to_tentative(self, grid: TraversibleMap, tentative: np.ndarray,
                           pose: Pose2D) -> Optional[PlanResult]:
        """Go and look at a tentative target (``ObjectNavConfig.inspect_steps``): never a
        stop; once there and facing it, turn left and right in turn while the segmentation
        takes the closer views; still tentative after ``inspect_steps`` such steps, or
        unreachable, or deadlocked: forget those cells (None)."""
        plan = self._plan(grid, tentative, pose, is_target=True, kind='tentative')
        if plan.reachable and not self.rule.deadlocked():
            if not plan.stop:
                return plan
            facing = self._face_before_stop(plan, tentative, pose)
            if not facing.stop:
                return facing                     # turn toward it first
            self._inspected += 1
            if self._inspected <= self.cfg.inspect_steps:
                return _replace_action(plan, TURN_LEFT if self._inspected % 2 else TURN_RIGHT)
        logger.debug('tentative target not confirmed: forgetting it')
        self.tentative_invalid |= dilate(tentative, self.cfg.forget_target_radius_cells)
        self.stats.inspections += 1
        self.rule.reset()
        self._inspected = 0
        return None

    def _plan_to_target(self, grid: TraversibleMap, target: np.ndarray,
                        pose: Pose2D) -> Optional[PlanResult]:
        """Plan to the observed target; None (and forget those cells) if it cannot be reached."""
        plan = self._plan(grid, target, pose, is_target=True)
        if plan.reachable and not self.rule.deadlocked():
            return self._face_before_stop(plan, target, pose)
        if plan.reachable and plan.distance_m <= self.cfg.stuck_stop_distance_m:
            # Stuck next to it (turning to face it counts as stuck too): face it, then stop.
            return self._face_before_stop(_replace_action(plan, STOP), target, pose)
        logger.debug('target cells unreachable or stuck at: forgetting them')
        self.target_invalid |= dilate(target, self.cfg.forget_target_radius_cells)
        self.rule.reset()
        return None

    def _face_before_stop(self, plan: PlanResult, target: np.ndarray,
                          pose: Pose2D) -> PlanResult:
        """Success needs the target in view from the stop pose: turn toward the nearest
        observed target cell first while it lies outside ``cfg.stop_facing_deg``."""
        if not plan.stop:
            return plan
        rr, cc = np.nonzero(target)
        here = self._cell(pose)
        k = int(np.argmin((rr - here[0]) ** 2 + (cc - here[1]) ** 2))
        tx, ty = self.geometry.cell_to_world(rr[k], cc[k])
        err = heading_error(pose.x, pose.y, pose.yaw, float(tx), float(ty))
        if abs(err) <= np.radians(self.cfg.stop_facing_deg):
            return plan
        return _replace_action(plan, TURN_LEFT if err > 0 else TURN_RIGHT)

    def _plan_to_waypoint(self, semantic: SemanticMap, grid: TraversibleMap,
                          pose: Pose2D) -> Optional[PlanResult]:
        """Plan to the waypoint, replacing it first when the update rule (or staleness) says so."""
        has_goal = self.waypoint is not None
        plan = self._plan(grid, self._waypoint_mask(), pose) if has_goal else None
        dist_cells = plan.distance_m / self.geometry.resolution_m if plan else np.inf
        observed = has_goal and bool(grid.known[self._local(self.waypoint)])
        decision = self.rule.decide(has_goal, dist_cells, self.waypoint_age, observed)
        stalled = has_goal and not decision.update and self._no_progress(plan)
        stale = has_goal and not decision.update and not stalled and self.policy.is_stale(
            self._context(semantic, grid, pose, lazy=True), self._local(self.waypoint))
        if decision.update or stale or stalled:
            reason = decision.reason or (NO_PROGRESS if stalled else 'stale')
            self.stats.update_reasons[reason] = self.stats.update_reasons.get(reason, 0) + 1
            if reason in (DEADLOCK, UNREACHABLE, NO_PROGRESS) and has_goal:
                radius_m = (self.cfg.exploration.blacklist_radius_m if reason == NO_PROGRESS
                            else self.cfg.goal_update.invalid_radius_m)
                self.invalid |= _disk_at(self.geometry.shape, self._local(self.waypoint),
                                         radius_m / self.geometry.resolution_m)
            self._new_waypoint(semantic, grid, pose)
            plan = self._plan(grid, self._waypoint_mask(), pose) if self.waypoint else None
        self.waypoint_age += 1
        return plan

    def _no_progress(self, plan: Optional[PlanResult]) -> bool:
        """Blacklist rule (explore_lite's progress timeout, counted in steps): the geodesic
        distance to the waypoint has not dropped by ``no_progress_min_m`` for
        ``no_progress_steps`` steps."""
        ex = self.cfg.exploration
        d = plan.distance_m if plan is not None else np.inf
        if np.isfinite(d) and d < self._wp_best - ex.no_progress_min_m:
            self._wp_best, self._wp_stall = d, 0
            return False
        self._wp_stall += 1
        return self._wp_stall >= ex.no_progress_steps

    def _new_waypoint(self, semantic: SemanticMap, grid: TraversibleMap, pose: Pose2D) -> None:
        ctx = self._context(semantic, grid, pose)
        prop = self.policy.propose(ctx)
        self._imagine_s += prop.elapsed_s
        if prop.elapsed_s > 0:
            self.stats.imaginations += 1
            self.stats.add_time('imagination', prop.elapsed_s)
        self.stats.proposals[prop.source] = self.stats.proposals.get(prop.source, 0) + 1
        self.last_proposal = prop
        self.waypoint = None if prop.cell is None else (prop.cell[0] + self._win[0],
                                                        prop.cell[1] + self._win[2])
        self.waypoint_age = 0
        self._wp_best, self._wp_stall = np.inf, 0
        self.rule.reset()   # a deadlock is judged on the steps spent on this waypoint only

    def _context(self, semantic, grid, pose, lazy: bool = False) -> PolicyContext:
        cell = self._cell(pose)
        if lazy:
            dist = np.zeros(grid.traversible.shape)
        else:
            dist = ranking_distance(grid.traversible, grid.occupied, cell,
                                    self.geometry.resolution_m, self.cfg.planner.goal_radius_m)
        seen_free = self.visited | self.assumed_free
        free = ((semantic.data[FREE_CHANNEL] > self.cfg.planner.obstacle_threshold)
                | seen_free) & ~grid.occupied
        return PolicyContext(semantic, self.target, cell, grid.traversible, dist,
                             grid.known | seen_free, free, self.invalid, self.stats.steps,
                             self.rng, grid.occupied)

    def _waypoint_mask(self) -> np.ndarray:
        m = np.zeros(self.geometry.shape, bool)
        m[self._local(self.waypoint)] = True
        return m

    def _plan(self, grid: TraversibleMap, goal: np.ndarray, pose: Pose2D,
              is_target: bool = False, kind: str = 'target') -> PlanResult:
        cell = agent_cell(pose, self.geometry)
        if is_target:
            rr, cc = np.nonzero(goal)
            key = (kind, rr.size, int(rr[0]), int(cc[0]))
        else:
            key = ('waypoint', self.waypoint)

        def compute():
            focus = grid.known.copy()
            focus[cell] = True
            region = goal_region(goal, grid.traversible, self.geometry, self.cfg.planner,
                                 is_target, grid.walls)
            return distance_field(grid.traversible, region, self.geometry, self.cfg.planner,
                                  focus=focus)

        field = self.fields.get(key, grid.traversible, cell, compute)
        return plan_from_field(field, goal, pose, self.geometry, self.cfg.planner, is_target)

    def _act(self, plan: Optional[PlanResult]) -> str:
        self.last_plan = plan
        if plan is not None and plan.stop:
            self._queue.clear()
            return STOP
        if self._queue:
            return self._queue.popleft()
        if plan is None or not plan.reachable:
            return TURN_LEFT  # nothing to go to: look around
        return plan.action

    # ---------------------------------------------------------- active window
    def _window_for(self, cell, initial: bool = False) -> Tuple[int, int, int, int]:
        """(r0, r1, c0, c1) of the active window once the agent is at full-map ``cell``."""
        g = self.full_geometry
        margin = getattr(self.policy, 'window_margin_m', None)
        margin = self.cfg.window_margin_m if margin is None else max(margin,
                                                                     self.cfg.window_margin_m)
        reach = int(np.ceil((self.cfg.sensor_range_m + margin) / g.resolution_m))
        r, c = int(cell[0]), int(cell[1])
        box = (r - reach, r + reach + 1, c - reach, c + reach + 1)
        if initial:
            return self._win or (0, 1, 0, 1)
        if self._bbox is not None:
            b = self._bbox
            box = (min(b[0], box[0]), max(b[1], box[1]), min(b[2], box[2]), max(b[3], box[3]))
        self._bbox = box
        k = max(1, self.cfg.window_block_cells)
        r0, r1 = (box[0] // k) * k, -(-box[1] // k) * k
        c0, c1 = (box[2] // k) * k, -(-box[3] // k) * k
        return (max(r0, 0), min(r1, g.height), max(c0, 0), min(c1, g.width))

    def _set_window(self, win: Tuple[int, int, int, int]) -> None:
        """Switch the per-step views (masks, geometry) to the window ``win``."""
        r0, r1, c0, c1 = win
        self._win = win
        g = self.full_geometry
        if r1 <= r0 or c1 <= c0:
            r0, r1, c0, c1 = 0, 1, 0, 1
        self.geometry = MapGeometry(r1 - r0, c1 - c0,
                                    (g.origin_xy_m[0] + c0 * g.resolution_m,
                                     g.origin_xy_m[1] + r0 * g.resolution_m), g.resolution_m)
        sl = (slice(r0, r1), slice(c0, c1))
        self.visited = self._full['visited'][sl]
        self.assumed_free = self._full['assumed_free'][sl]
        self.invalid = self._full['invalid'][sl]
        self.target_invalid = self._full['target_invalid'][sl]
        self.tentative_invalid = self._full['tentative_invalid'][sl]
        self._collision_view = sl
        self.fields.clear()

    @property
    def window(self) -> Tuple[int, int, int, int]:
        """(r0, r1, c0, c1) of the active window in the full map."""
        return self._win

    def _local(self, cell):
        """Full-map (row, col) -> active-window (row, col)."""
        return (int(cell[0]) - self._win[0], int(cell[1]) - self._win[2])

    def _cell(self, pose: Pose2D) -> Tuple[int, int]:
        r, c = self.geometry.world_to_cell(pose.x, pose.y)
        return (int(np.clip(r, 0, self.geometry.height - 1)),
                int(np.clip(c, 0, self.geometry.width - 1)))


def ranking_distance(traversible: np.ndarray, occupied: np.ndarray, cell,
                     resolution_m: float, reach_m: float) -> np.ndarray:
    """(H, W) geodesic metres from ``cell`` over ``traversible`` that never pass a mapped
    obstacle, for ranking candidate waypoints; cells within ``reach_m`` of that space (the
    inflation band along walls and objects, where frontiers and targets lie) take the
    distance of the free space on their own side of the obstacle; inf elsewhere.

    The visited disks that keep the planner free to move punch through the inflation band,
    and the 2x-coarse FMM would then bridge a one-cell wall (a cell just behind it looked
    0.3 m away). Obstacles grown by a cell cannot be bridged."""
    reach = np.asarray(traversible, bool) & ~dilate(occupied, 1.5)
    reach[cell] = True
    start = np.zeros(reach.shape, bool)
    start[cell] = True
    dist = coarse_geodesic_distance(reach, start, resolution_m)
    return spread_distance(dist, occupied, int(np.ceil(reach_m / resolution_m)), resolution_m)


def spread_distance(dist_m: np.ndarray, occupied: np.ndarray, steps: int,
                    resolution_m: float) -> np.ndarray:
    """(H, W) ``dist_m`` spread ``steps`` cells into its infinite cells through 4-neighbours
    (+ one cell side each), never into or through ``occupied`` cells: the inflation band
    next to a wall gets the distance of the free space on its own side of the wall."""
    out = np.asarray(dist_m, np.float64).copy()
    open_ = ~np.asarray(occupied, bool)
    for _ in range(max(0, steps)):
        nb = np.full_like(out, np.inf)
        nb[1:] = np.minimum(nb[1:], out[:-1])
        nb[:-1] = np.minimum(nb[:-1], out[1:])
        nb[:, 1:] = np.minimum(nb[:, 1:], out[:, :-1])
        nb[:, :-1] = np.minimum(nb[:, :-1], out[:, 1:])
        out = np.where(open_, np.minimum(out, nb + resolution_m), out)
    return out


def _disk_at(shape, cell, radius_cells: float) -> np.ndarray:
    m = np.zeros(shape, bool)
    k = disk(radius_cells)
    rad = k.shape[0] // 2
    r0, c0 = cell
    r_lo, r_hi = max(r0 - rad, 0), min(r0 + rad + 1, shape[0])
    c_lo, c_hi = max(c0 - rad, 0), min(c0 + rad + 1, shape[1])
    m[r_lo:r_hi, c_lo:c_hi] = k[r_lo - r0 + rad:r_hi - r0 + rad, c_lo - c0 + rad:c_hi - c0 + rad]
    return m


def _wedge_at(geometry: MapGeometry, pose: Pose2D, radius_m: float, hfov_deg: float,
              blocked: Optional[np.ndarray] = None) -> np.ndarray:
    """(H, W) bool cells within ``radius_m`` of ``pose`` inside the horizontal field of view
    that a ray from the pose reaches before any ``blocked`` cell ((H, W) bool, optional).

    A ray stops one cell short of a blocked cell's 8-neighbourhood, so it cannot slip
    diagonally through a one-cell wall; the blocked cells themselves are never returned."""
    m = np.zeros(geometry.shape, bool)
    res = geometry.resolution_m
    reach = radius_m / res                                   # cells
    fov = np.radians(hfov_deg)
    n_rays = max(2, int(np.ceil(fov * reach / 0.5)) + 1)     # <= half a cell apart at the rim
    angles = pose.yaw + np.linspace(-fov / 2, fov / 2, n_rays)
    dists = np.arange(0.0, radius_m, 0.5 * res)
    xs = pose.x + np.cos(angles)[:, None] * dists[None]
    ys = pose.y + np.sin(angles)[:, None] * dists[None]
    rows, cols = geometry.world_to_cell(xs, ys)
    inside = geometry.contains(rows, cols)
    rows, cols = np.where(inside, rows, 0), np.where(inside, cols, 0)
    if blocked is not None:
        k = int(np.ceil(reach)) + 2
        r0, c0 = (int(v) for v in geometry.world_to_cell(pose.x, pose.y))
        lo_r, lo_c = max(r0 - k, 0), max(c0 - k, 0)
        patch = np.asarray(blocked[lo_r:r0 + k + 1, lo_c:c0 + k + 1], bool)
        stop = np.zeros(geometry.shape, bool)
        stop[lo_r:lo_r + patch.shape[0], lo_c:lo_c + patch.shape[1]] = ndimage.binary_dilation(
            patch, np.ones((3, 3), bool))
        hit = stop[rows, cols] | ~inside
        inside &= np.cumsum(hit, axis=1) == 0                # samples before the first stop
    m[rows[inside], cols[inside]] = True
    return m


def _replace_action(plan: PlanResult, action: str) -> PlanResult:
    from dataclasses import replace
    return replace(plan, action=action, stop=action == STOP)

