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


def walled_grid(seed, h=120, w=160):
    rng = np.random.default_rng(seed)
    trav = np.ones((h, w), bool)
    for _ in range(25):
        r, c = rng.integers(0, h), rng.integers(0, w)
        if rng.random() < 0.5:
            trav[r:r + rng.integers(5, 60), c:c + 2] = False
        else:
            trav[r:r + 2, c:c + rng.integers(5, 60)] = False
    return trav, rng


@pytest.mark.parametrize('seed', range(6))
def test_banded_field_is_the_field_below_the_agent_and_plans_the_same(seed):
    """The banded FMM equals the whole FMM on every cell nearer the goal than the agent
    (what a descent reads), and the step, distance and path are the same; far goals fall
    back to the whole field."""
    from goal_core.planning.planner import banded_distance_field
    trav, rng = walled_grid(seed)
    geo = MapGeometry(*trav.shape, (0.0, 0.0), RES)
    cfg = PlannerConfig()
    known = np.zeros(trav.shape, bool)
    known[10:100, 20:140] = True
    unreachable = 0
    for _ in range(5):
        goal = np.zeros(trav.shape, bool)
        goal[rng.integers(0, trav.shape[0]), rng.integers(0, trav.shape[1])] = True
        agent = tuple(int(v) for v in np.argwhere(trav)[rng.integers(0, trav.sum())])
        pose = Pose2D(*geo.cell_to_world(*agent), 0.3)
        full = distance_field(trav, goal, geo, cfg, known)
        band = banded_distance_field(trav, goal, geo, agent, cfg, known)
        d = full[agent]
        assert band[agent] == d or (np.isinf(d) and np.isinf(band[agent]))
        if np.isinf(d):         # cut off from the goal: no march, nothing to read
            assert np.isinf(band).all()
            unreachable += 1
        below = full <= d if np.isfinite(d) else np.zeros(full.shape, bool)
        assert np.array_equal(band[below], full[below])
        assert (band[np.isfinite(band)] == full[np.isfinite(band)]).all()
        a = plan_step_field(trav, goal, pose, geo, cfg, False, known)
        b = plan_step_field(trav, goal, pose, geo, cfg, False, known, memo=FieldMemo(2),
                            banded=True, band_hint_m=float(rng.uniform(0, 3)))
        ra, rb = a.result, b.result
        assert (ra.action, ra.distance_m, ra.reachable, ra.stop, ra.stg.cell) == \
            (rb.action, rb.distance_m, rb.reachable, rb.stop, rb.stg.cell)
        assert np.array_equal(ra.stg.path_cells, rb.stg.path_cells)


def test_banded_memo_serves_only_inside_its_band():
    from goal_core.planning.planner import banded_distance_field
    trav = np.ones((100, 400), bool)
    geo = MapGeometry(100, 400, (0.0, 0.0), RES)
    goal = np.zeros(trav.shape, bool)
    goal[50, 10] = True
    memo = FieldMemo(2)
    near = banded_distance_field(trav, goal, geo, (50, 30), memo=memo)
    assert np.isinf(near[50, 399])                      # marched only a band: 1 m away
    again = banded_distance_field(trav, goal, geo, (50, 32), memo=memo)
    assert again is near and memo.hits == 1             # still inside the band
    far = banded_distance_field(trav, goal, geo, (50, 390), memo=memo)
    assert memo.misses == 2 and np.isfinite(far[50, 390])
    np.testing.assert_array_equal(far[50, :391], distance_field(trav, goal, geo)[50, :391])


def test_distance_field_cache_follows_a_grown_grid():
    from goal_core.planning.field_cache import DistanceFieldCache
    trav = np.ones((40, 60), bool)
    goal = np.zeros(trav.shape, bool)
    goal[20, 50] = True
    geo = MapGeometry(40, 60, (0.0, 0.0), RES)
    cache = DistanceFieldCache(10)
    field = cache.get('w', trav, (20, 5), lambda: distance_field(trav, goal, geo))
    assert cache.reframe(3, 7, (50, 70))                  # the map grew by 3 rows, 7 columns
    big = np.ones((50, 70), bool)
    moved = cache.get('w', big, (23, 12), lambda: pytest.fail('recomputed'))
    assert moved.shape == (50, 70) and moved[23, 12] == field[20, 5]
    assert np.isinf(moved[0, 0]) and cache.hits == 1
    assert not cache.reframe(0, 0, (10, 10))              # does not fit: forgotten
    calls = []
    cache.get('w', big, (23, 12), lambda: calls.append(1) or np.zeros((50, 70)))
    assert calls == [1]


def test_banded_field_of_a_cut_off_agent_is_all_inf():
    from goal_core.planning.planner import banded_distance_field
    trav = np.ones((60, 80), bool)
    trav[:, 40] = False                                  # a wall across the whole map
    geo = MapGeometry(60, 80, (0.0, 0.0), RES)
    goal = np.zeros(trav.shape, bool)
    goal[30, 70] = True
    full = distance_field(trav, goal, geo)
    assert np.isinf(full[30, 10]) and np.isfinite(full[30, 60])
    band = banded_distance_field(trav, goal, geo, (30, 10))
    assert np.isinf(band).all()
    plan_a = plan_step_field(trav, goal, Pose2D(*geo.cell_to_world(30, 10), 0.0), geo)
    plan_b = plan_step_field(trav, goal, Pose2D(*geo.cell_to_world(30, 10), 0.0), geo,
                             banded=True)
    assert (plan_a.result.action, plan_a.result.reachable) == \
        (plan_b.result.action, plan_b.result.reachable) and not plan_b.result.reachable


def test_distance_field_cache_shares_its_check_descent(monkeypatch):
    """The check's descent of the cached field is the path a caller draws; a new field
    or another start descends again, and the answer equals a fresh ``descend``."""
    from goal_core.planning import field_cache
    from goal_core.planning.field_cache import DistanceFieldCache
    from goal_core.planning.local import descend
    trav = np.ones((40, 60), bool)
    trav[10:30, 30] = False                               # a wall to walk around
    goal = np.zeros(trav.shape, bool)
    goal[20, 50] = True
    geo = MapGeometry(40, 60, (0.0, 0.0), RES)
    cache = DistanceFieldCache(10)
    field = cache.get('w', trav, (20, 5), lambda: distance_field(trav, goal, geo))
    cache.get('w', trav, (20, 5), lambda: pytest.fail('recomputed'))   # the check descends
    calls = []

    def counting(*a):
        calls.append(a[1])
        return descend(*a)

    monkeypatch.setattr(field_cache, 'descend', counting)
    path = cache.path(field, (20, 5))
    assert calls == []                                    # the check's descent, reused
    np.testing.assert_array_equal(path, descend(field, (20, 5), field_cache.MAX_PATH_CELLS))
    assert goal[tuple(path[-1])] and not path.flags.writeable
    other = cache.path(field, (5, 5))
    assert calls == [(5, 5)] and tuple(other[0]) == (5, 5)
    copy = field.copy()                                   # not the cached field: not kept
    cache.path(copy, (20, 5))
    cache.path(copy, (20, 5))
    assert calls == [(5, 5), (20, 5), (20, 5)]


def test_distance_field_cache_says_why_it_misses_and_what_stays_followable():
    """Each miss has its reason; ``serving`` gives the held field while its own path is
    open, however old, and nothing once the path is cut; ``put`` installs a field marched
    elsewhere."""
    from goal_core.planning.field_cache import DistanceFieldCache
    trav = np.ones((40, 60), bool)
    goal = np.zeros(trav.shape, bool)
    goal[20, 50] = True
    geo = MapGeometry(40, 60, (0.0, 0.0), RES)
    cache = DistanceFieldCache(2)
    assert cache.miss_reason('w', trav, (20, 5)) == 'new goal'
    assert cache.serving(trav, (20, 5)) is None
    field = cache.get('w', trav, (20, 5), lambda: distance_field(trav, goal, geo))
    assert cache.miss_reason('w', trav, (20, 5)) is None
    assert cache.miss_reason('other', trav, (20, 5)) == 'new goal'
    cache.get('w', trav, (20, 5), lambda: pytest.fail('recomputed'))
    cache.get('w', trav, (20, 5), lambda: pytest.fail('recomputed'))
    assert cache.miss_reason('w', trav, (20, 5)) == 'refresh'     # two decisions old
    key, held = cache.serving(trav, (20, 5))                      # still followable
    assert key == 'w' and held is field
    walled = trav.copy()
    walled[:, 30] = False                                         # across the path
    assert cache.miss_reason('w', walled, (20, 5), ignore_age=True) == 'path cut'
    assert cache.serving(walled, (20, 5)) is None
    unknown = np.full(trav.shape, np.inf)
    cache.put('v', unknown)                                       # marched elsewhere
    assert cache.key == 'v' and cache.miss_reason('v', trav, (20, 5)) == 'left the field'
    cache.get('v', trav, (20, 5), lambda: distance_field(trav, goal, geo))
    assert cache.miss_reasons == {'new goal': 1, 'left the field': 1}
