"""FieldMemo: a memoised distance field is the field recomputed, bit for bit."""

import math

import numpy as np
import pytest

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.planning import (FieldMemo, PlannerConfig, distance_field, plan_step,
                                plan_step_field, traversible_map)
from goal_core.planning.field_cache import mask_digest

RES = 0.05


def room():
    """A 3 x 4 m room with an inner wall and a gap, unknown beyond x > 3 m."""
    geo = MapGeometry(60, 100, (0.0, 0.0), RES)
    sem = SemanticMap.empty(geo)
    sem.data[0, 1:-1, 1:60] = 1.0
    sem.data[1, 0, :60] = sem.data[1, -1, :60] = 1.0
    sem.data[1, :, 0] = 1.0
    sem.data[1, 10:60, 30] = 1.0          # inner wall, gap in rows 1..9
    sem.data[0, 10:60, 30] = 0.0
    return sem


def same(a, b):
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize('is_target', [False, True])
def test_memoised_plan_equals_recomputed(is_target):
    sem, cfg = room(), PlannerConfig()
    pose = Pose2D(0.5, 2.5, 0.0)
    cell = sem.geometry.world_to_cell(pose.x, pose.y)
    grid = traversible_map(sem, cfg, agent_cell=(int(cell[0]), int(cell[1])))
    goal = np.zeros(sem.geometry.shape, bool)
    goal[50, 45] = True
    memo = FieldMemo(2)
    args = (grid.traversible, goal, pose, sem.geometry, cfg, is_target, grid.known, grid.walls)
    plain = plan_step_field(*args)
    first = plan_step_field(*args, memo=memo)
    second = plan_step_field(*args, memo=memo)
    assert (memo.misses, memo.hits) == (1, 1)
    assert second.field is first.field                     # served from the memo
    assert same(first.field, plain.field)
    assert first.result.action == plain.result.action == second.result.action
    assert first.result.distance_m == plain.result.distance_m
    assert np.isfinite(plain.result.distance_m) and plain.result.distance_m > 2.0  # via the gap
    direct = plan_step(*args[:5], goal_is_target=is_target, focus=grid.known,
                       walls=grid.walls)
    for r in (first.result, second.result):
        assert (r.action, r.distance_m, r.stg.cell, r.stop) == \
            (direct.action, direct.distance_m, direct.stg.cell, direct.stop)
        assert np.array_equal(r.stg.path_cells, direct.stg.path_cells)


def test_changed_input_misses_and_matches_recomputation():
    sem, cfg = room(), PlannerConfig()
    grid = traversible_map(sem, cfg)
    goal = np.zeros(sem.geometry.shape, bool)
    goal[50, 45] = True
    memo = FieldMemo(4)
    before = distance_field(grid.traversible, goal, sem.geometry, cfg, grid.known, memo)
    trav = grid.traversible.copy()
    trav[1:10, 28:33] = False                              # close the gap
    after = distance_field(trav, goal, sem.geometry, cfg, grid.known, memo)
    assert memo.misses == 2 and memo.hits == 0
    assert same(after, distance_field(trav, goal, sem.geometry, cfg, grid.known))
    assert math.isinf(after[30, 10]) and math.isfinite(before[30, 10])
    # the old inputs are still stored
    again = distance_field(grid.traversible, goal, sem.geometry, cfg, grid.known, memo)
    assert again is before and memo.hits == 1
    # the crop margin is part of the key
    other = PlannerConfig(crop_margin_cells=0)
    distance_field(grid.traversible, goal, sem.geometry, other, grid.known, memo)
    assert memo.misses == 3


def test_memo_fields_are_read_only_and_bounded():
    memo = FieldMemo(2)
    for k in range(3):
        f = memo.get((np.eye(3, dtype=bool), k), lambda: np.zeros((3, 3)))
    assert len(memo) == 2 and not f.flags.writeable
    with pytest.raises(ValueError):
        f[0, 0] = 1.0
    with pytest.raises(ValueError):
        FieldMemo(0)


def test_digest_tells_shape_and_content_apart():
    a = np.zeros((4, 6), bool)
    b = a.copy()
    b[3, 5] = True
    assert mask_digest(a) != mask_digest(b)
    assert mask_digest(a) != mask_digest(np.zeros((6, 4), bool))
    assert mask_digest(a) == mask_digest(a.copy())
