"""Local planner, actions, stop rule and collisions against known answers."""

import math

import numpy as np
import pytest

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.planning import (MOVE_FORWARD, STOP, TURN_LEFT, TURN_RIGHT, CollisionTracker,
                                PlannerConfig, discrete_action, heading_error, plan_step,
                                should_stop, short_term_goal, traversible_map, velocity_command)
from goal_core.planning.fmm import geodesic_distance
from goal_core.planning.frontier import frontier_mask, frontier_targets, nearest_cell

RES = 0.05


def corridor_map(length=80, width=16):
    """A straight corridor along +x: walls on the first and last row, open ends."""
    geo = MapGeometry(width, length, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0, 1:-1, :] = 1.0
    sem.data[1, 0, :] = 1.0
    sem.data[1, -1, :] = 1.0
    return sem


def drive(sem, goal_cell, pose, cfg, max_steps=200, is_target=False):
    """Simulate the discrete agent on a known map; returns (final pose, actions)."""
    step, turn = 0.25, math.radians(30)
    actions = []
    for _ in range(max_steps):
        r, c = sem.geometry.world_to_cell(pose.x, pose.y)
        grid = traversible_map(sem, cfg, agent_cell=(int(r), int(c)))
        goal = np.zeros(sem.geometry.shape, bool)
        goal[goal_cell] = True
        plan = plan_step(grid.traversible, goal, pose, sem.geometry, cfg,
                         goal_is_target=is_target, walls=grid.walls)
        actions.append(plan.action)
        if plan.action == STOP or (not is_target and plan.distance_m <= 0):
            break
        if plan.action == MOVE_FORWARD:
            pose = Pose2D(pose.x + step * math.cos(pose.yaw), pose.y + step * math.sin(pose.yaw),
                          pose.yaw)
        elif plan.action == TURN_LEFT:
            pose = Pose2D(pose.x, pose.y, pose.yaw + turn)
        else:
            pose = Pose2D(pose.x, pose.y, pose.yaw - turn)
    return pose, actions


def test_planner_reaches_goal_along_corridor():
    sem = corridor_map()
    cfg = PlannerConfig()
    start = Pose2D(0.2, 0.4, math.pi / 2)  # facing the side wall
    pose, actions = drive(sem, (8, 75), start, cfg)
    gx, gy = sem.geometry.cell_to_world(8, 75)
    assert math.hypot(pose.x - gx, pose.y - gy) <= cfg.goal_radius_m + 0.25
    assert actions[0] == TURN_RIGHT  # goal lies to the right of a +y heading
    assert actions.count(MOVE_FORWARD) <= 16  # ~3.75 m / 0.25 m, no detours


def test_planner_detours_around_a_wall():
    geo = MapGeometry(40, 40, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0] = 1.0
    sem.data[1, 0:30, 20] = 1.0  # wall from the bottom, gap at rows 30..39
    pose, _ = drive(sem, (5, 35), Pose2D(0.25, 0.25, 0.0), PlannerConfig(), max_steps=300)
    gx, gy = geo.cell_to_world(5, 35)
    assert math.hypot(pose.x - gx, pose.y - gy) <= 0.55


def test_stop_rule_fires_only_at_the_target():
    sem = corridor_map(length=100)
    sem.data[2 + sem.categories.index('chair'), 7:9, 90:92] = 1.0
    sem.data[1, 7:9, 90:92] = 1.0
    cfg = PlannerConfig()
    chair = sem.category('chair') > 0.5
    grid = traversible_map(sem, cfg, agent_cell=(8, 5))
    far = plan_step(grid.traversible, chair, Pose2D(0.25, 0.4, 0.0), sem.geometry, cfg,
                    goal_is_target=True, walls=grid.walls)
    assert far.action != STOP and not far.stop
    # Within the stop distance of the chair (0.5 m in front of it): stop.
    near_pose = Pose2D(4.0, 0.4, 0.0)
    grid = traversible_map(sem, cfg, agent_cell=sem.geometry.world_to_cell(4.0, 0.4))
    near = plan_step(grid.traversible, chair, near_pose, sem.geometry, cfg, goal_is_target=True,
                     walls=grid.walls)
    assert near.stop and near.action == STOP
    # The same spot with a waypoint goal (not the target) never stops.
    wp = plan_step(grid.traversible, chair, near_pose, sem.geometry, cfg, goal_is_target=False,
                   walls=grid.walls)
    assert wp.action != STOP
    # Driving there from afar ends with a stop, within the stop distance.
    pose, actions = drive(sem, (8, 90), Pose2D(0.25, 0.4, 0.0), cfg, is_target=True)
    assert actions[-1] == STOP and actions.count(STOP) == 1
    assert 4.5 - pose.x <= cfg.stop_distance_m + 0.05


def test_stop_rule_does_not_reach_through_a_wall():
    geo = MapGeometry(40, 60, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0] = 1.0
    sem.data[1, :, 30:32] = 1.0  # a wall with no door
    sem.data[0, :, 30:32] = 0.0
    ch = sem.categories.channel('sofa')
    sem.data[ch, 18:22, 33:36] = 1.0
    sem.data[1, 18:22, 33:36] = 1.0
    cfg = PlannerConfig()
    pose = Pose2D(1.35, 1.0, 0.0)  # 0.3 m from the wall, ~0.3 m from the sofa through it
    grid = traversible_map(sem, cfg, agent_cell=geo.world_to_cell(pose.x, pose.y))
    plan = plan_step(grid.traversible, sem.data[ch] > 0.5, pose, geo, cfg, goal_is_target=True,
                     walls=grid.walls)
    assert not plan.stop


def test_should_stop_needs_observed_target_and_distance():
    cfg = PlannerConfig()
    assert should_stop(True, 0.0, cfg)
    assert not should_stop(False, 0.0, cfg)
    assert not should_stop(True, 0.3, cfg)
    assert not should_stop(True, math.inf, cfg)


@pytest.mark.parametrize('error_deg, action', [(0, MOVE_FORWARD), (14.9, MOVE_FORWARD),
                                               (-14.9, MOVE_FORWARD), (15.1, TURN_LEFT),
                                               (-15.1, TURN_RIGHT), (170, TURN_LEFT)])
def test_fifteen_degree_rule(error_deg, action):
    assert discrete_action(math.radians(error_deg)) == action


def test_heading_error_and_velocity_command():
    assert heading_error(0, 0, 0, 0, 1) == pytest.approx(math.pi / 2)
    assert abs(heading_error(0, 0, math.pi, 1, 0)) == pytest.approx(math.pi)
    cfg = PlannerConfig()
    ahead = velocity_command(0.0, 5.0, cfg)
    assert ahead.linear_mps == pytest.approx(cfg.max_linear_mps) and ahead.angular_rps == 0.0
    behind = velocity_command(math.radians(120), 5.0, cfg)
    assert behind.linear_mps == 0.0 and behind.angular_rps == pytest.approx(cfg.max_angular_rps)
    right = velocity_command(math.radians(-10), 5.0, cfg)
    assert right.angular_rps < 0 < right.linear_mps < cfg.max_linear_mps


def test_short_term_goal_follows_the_descent():
    trav = np.ones((30, 30), bool)
    goal = np.zeros_like(trav)
    goal[15, 25] = True
    d = geodesic_distance(trav, goal, RES)
    stg = short_term_goal(d, (15, 5), step_cells=5)
    assert stg.reachable and stg.cell == (15, 10)
    blocked = short_term_goal(np.full((5, 5), np.inf), (2, 2))
    assert not blocked.reachable and blocked.cell == (2, 2)


def test_collision_tracker_stamps_in_front_and_widens():
    geo = MapGeometry(40, 40, (0.0, 0.0), RES)
    tracker = CollisionTracker(geo, PlannerConfig())
    before = Pose2D(1.0, 1.0, 0.0)
    ev = tracker.update(before, Pose2D(1.01, 1.0, 0.0), MOVE_FORWARD)
    assert ev.collided and ev.consecutive == 1 and ev.stamped_cells > 0
    rows, cols = np.nonzero(tracker.mask)
    xs, _ = geo.cell_to_world(rows, cols)
    assert xs.min() > 1.1 and xs.max() < 1.4  # ahead along +x only
    width1 = np.ptp(rows) + 1
    tracker.update(before, Pose2D(1.01, 1.0, 0.0), MOVE_FORWARD)
    tracker.update(before, Pose2D(1.01, 1.0, 0.0), MOVE_FORWARD)
    assert np.ptp(np.nonzero(tracker.mask)[0]) + 1 > width1
    assert not tracker.update(before, Pose2D(1.25, 1.0, 0.0), MOVE_FORWARD).collided
    assert not tracker.update(before, before, TURN_LEFT).collided  # turning never collides
    assert tracker.update(before, Pose2D(1.25, 1.0, 0.0), MOVE_FORWARD, collided=True).collided


def test_traversible_dilates_obstacles_and_unknown_is_configurable():
    geo = MapGeometry(21, 21, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0, :, :10] = 1.0          # left half observed free, right half unknown
    sem.data[1, 10, 5] = 1.0           # one obstacle cell
    sem.data[0, 10, 5] = 0.0
    free_cfg = PlannerConfig(unknown_is_free=True)
    grid = traversible_map(sem, free_cfg)
    r = (free_cfg.agent_radius_m + free_cfg.inflation_margin_m) / RES  # 4.6 cells
    assert not grid.traversible[10, 5] and not grid.traversible[10, 9]
    assert grid.traversible[10, 5 + int(r) + 1] and grid.traversible[3, 15]
    blocked = traversible_map(sem, PlannerConfig(unknown_is_free=False))
    assert not blocked.traversible[3, 15] and blocked.traversible[3, 2]
    collided = np.zeros(geo.shape, bool)
    collided[3, 2] = True
    assert not traversible_map(sem, free_cfg, collision_mask=collided).traversible[3, 2]


def test_a_collision_blocks_its_cells_even_on_the_trail():
    """The trail (visited cells) reopens the inflation band, but never a collision: the
    agent that collided in front of a wall end must not plan through the same cells."""
    geo = MapGeometry(21, 21, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0] = 1.0
    sem.data[1, 10, 12] = 1.0                      # a wall end
    sem.data[0, 10, 12] = 0.0
    cfg = PlannerConfig()
    trail = np.zeros(geo.shape, bool)
    trail[10, 6:11] = True                         # the agent drove up to the wall end
    collided = np.zeros(geo.shape, bool)
    collided[10, 9:11] = True                      # ... and collided there
    grid = traversible_map(sem, cfg, collision_mask=collided, visited_mask=trail,
                           agent_cell=(10, 3))
    assert grid.traversible[10, 3] and grid.traversible[10, 8]      # agent disk and trail
    assert not grid.traversible[10, 9] and not grid.traversible[10, 10]
    # standing right behind the collision, the agent's own disk stays free to turn in
    near = traversible_map(sem, cfg, collision_mask=collided, visited_mask=trail,
                           agent_cell=(10, 8))
    assert near.traversible[10, 9] and near.traversible[10, 8]
    assert cfg.visited_radius_cells < cfg.clear_radius_cells


def test_frontiers_and_nearest():
    known = np.zeros((10, 10), bool)
    known[:, :5] = True
    free = known.copy()
    front = frontier_mask(free, known)
    assert front[:, 4].all() and front.sum() == 10
    targets = frontier_targets(front, min_cluster_cells=3)
    assert targets.sum() == 1 and targets[:, 4].any()
    dist = np.tile(np.arange(10.0), (10, 1))[:, ::-1].copy()
    dist[0, 4] = 0.5
    assert nearest_cell(front, dist, min_distance_m=1.0) == (1, 4)
    assert nearest_cell(front, np.full((10, 10), np.inf)) is None


def _reference_descend(distance_m, start, n_steps):
    """The steepest-descent rule written with numpy per step (the planner's first version)."""
    nbrs = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])
    lengths = np.hypot(nbrs[:, 0], nbrs[:, 1])
    h, w = distance_m.shape
    path = [tuple(start)]
    r, c = start
    for _ in range(n_steps):
        here = distance_m[r, c]
        if here <= 0:
            break
        nb = nbrs + (r, c)
        ok = (nb[:, 0] >= 0) & (nb[:, 0] < h) & (nb[:, 1] >= 0) & (nb[:, 1] < w)
        vals = np.full(8, np.inf)
        vals[ok] = distance_m[nb[ok, 0], nb[ok, 1]]
        with np.errstate(invalid='ignore'):
            slope = np.where(np.isfinite(vals), (vals - here) / lengths, np.inf)
        k = int(np.argmin(slope))
        if not slope[k] < 0:
            break
        r, c = int(nb[k, 0]), int(nb[k, 1])
        path.append((r, c))
    return np.asarray(path, dtype=np.int64)


def test_descend_follows_the_steepest_neighbour_like_the_reference():
    from goal_core.planning.fmm import geodesic_distance
    from goal_core.planning.local import descend
    rng = np.random.default_rng(1)
    for k in range(12):
        h, w = (int(v) for v in rng.integers(20, 90, 2))
        trav = rng.random((h, w)) > 0.25
        goal = np.zeros((h, w), bool)
        goal[rng.integers(0, h), rng.integers(0, w)] = True
        field = geodesic_distance(trav, goal)
        if k % 3 == 0:
            field = np.round(field, 1)                     # ties: the first neighbour wins
        if k % 4 == 0:
            field[rng.random((h, w)) < 0.05] = np.nan
        for _ in range(8):
            start = (int(rng.integers(0, h)), int(rng.integers(0, w)))
            assert np.array_equal(descend(field, start, 4000),
                                  _reference_descend(field, start, 4000))
