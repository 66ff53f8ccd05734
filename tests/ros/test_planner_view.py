"""The planner node's per-map reuse (MapView) and windowed disks give the answers of the
direct computation, on known inputs (no DDS)."""

import numpy as np
import pytest

from goal_core.categories import get_category_set
from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.planning import PlannerConfig
from goal_ros import convert as cv
from goal_ros import core
from goal_ros import planning as pl


def whole_grid_disk(geometry, xy, radius_m):
    """The original definition: every cell centre tested."""
    rows = np.arange(geometry.height)[:, None]
    cols = np.arange(geometry.width)[None, :]
    x, y = geometry.cell_to_world(rows, cols)
    mask = (x - xy[0]) ** 2 + (y - xy[1]) ** 2 <= radius_m ** 2
    r, c = geometry.world_to_cell(xy[0], xy[1])
    if geometry.contains(r, c):
        mask[int(r), int(c)] = True
    return mask


def test_windowed_disk_equals_whole_grid_test():
    rng = np.random.default_rng(3)
    for _ in range(400):
        geo = MapGeometry(int(rng.integers(1, 40)), int(rng.integers(1, 40)),
                          tuple(rng.uniform(-2, 2, 2)), float(rng.choice([0.05, 0.1, 0.037])))
        xy = rng.uniform(-3, 4, 2)
        radius = float(rng.choice([0.0, 0.05, 0.1, 0.3, 1.5, rng.uniform(0, 2)]))
        assert np.array_equal(pl.disk_mask(geo, xy, radius), whole_grid_disk(geo, xy, radius))
    geo = MapGeometry(30, 40, (0.0, 0.0), 0.05)
    disks = [(0.3, 0.4, 0.1), (1.0, 1.2, 0.25), (5.0, 5.0, 0.2)]    # the last lies outside
    want = np.zeros(geo.shape, bool)
    for x, y, r in disks:
        want |= whole_grid_disk(geo, (x, y), r)
    assert np.array_equal(pl.invalid_mask(geo, disks), want) and want.sum() > 20


def semantic_pair():
    cats = get_category_set('mp3d21')
    geo = MapGeometry(40, 50, (-1.0, -1.0), 0.05)
    sem = SemanticMap.empty(geo, cats)
    sem.data[0, 2:38, 2:48] = 1.0
    sem.data[1, 0, :] = sem.data[1, -1, :] = 1.0
    sem.data[1, 20:24, 20:24] = 1.0
    sem.data[cats.channel('chair'), 20:24, 20:24] = 1.0    # an object on obstacle cells
    sem.data[cats.channel('bed'), 30:33, 40:44] = 0.9
    values = cv.semantic_to_occupancy(sem)
    msg = cv.semantic_map_to_image(sem, 'odom')
    return cats, geo, sem, values, msg


def test_map_view_gives_the_direct_grids_masks_and_frontier():
    cats, geo, sem, values, msg = semantic_pair()
    cfg = PlannerConfig()
    calls = []

    def convert():
        calls.append(1)
        return cv.image_to_semantic_map(msg, geo, cats)
    view = pl.MapView(values, geo, convert, lambda s: core.wall_mask(s, cfg))
    pose = Pose2D(0.2, 0.3, 0.0)
    blocked = [(0.5, 0.5, 0.1)]
    walls = view.walls('bed', 0.5)
    g = view.grids(pose, cfg, blocked, walls)
    direct = pl.grids_from_values(values, geo, pose, cfg, pl.invalid_mask(geo, blocked))
    for name in ('occupied', 'known', 'free', 'traversible'):
        assert np.array_equal(getattr(g, name), getattr(direct, name)), name
    assert np.array_equal(g.walls, core.wall_mask(sem, cfg) & direct.occupied)
    assert g.walls.sum() > 0 and not g.walls[20:24, 20:24].any()   # the chair is no wall
    assert np.array_equal(view.target('bed', 0.5), sem.category('bed') > 0.5)
    assert view.target('bed', 0.5).sum() == 12
    assert view.grids(pose, cfg, blocked, walls) is g                # reused
    assert view.grids(pose, cfg, blocked + [(1.0, 1.0, 0.1)], walls) is not g
    with pytest.raises(ValueError):
        g.traversible[0, 0] = True                                  # shared: read-only
    front, forbidden = view.frontier(g, 3, 0.5, [(1.5, 1.0, 0.3)])
    want_forbidden = pl.invalid_mask(geo, [(1.5, 1.0, 0.3)])
    assert np.array_equal(forbidden, want_forbidden)
    assert np.array_equal(front, pl.frontier_goal(g, 3, 0.5, want_forbidden))
    assert view.frontier(g, 3, 0.5, [(1.5, 1.0, 0.3)])[0] is front
    assert len(calls) == 1                                           # converted once
    view.target('chair', 0.5)
    assert len(calls) == 2                                           # a new goal converts again


@pytest.mark.parametrize('kind', ['8UC', '32FC'])
def test_map_view_on_channel_reads_gives_the_whole_map_answers(kind):
    """planner_node reads 3 channels of the Image (SemanticImage) instead of converting the
    map: the same walls and targets as the whole-map conversion."""
    from goal_core.maps import OBSTACLE_CHANNEL
    cats, geo, sem, values, _ = semantic_pair()
    msg = cv.semantic_map_to_image(sem, 'odom', kind=kind)
    cfg = PlannerConfig()
    full = cv.image_to_semantic_map(msg, geo, cats)
    view = pl.MapView(values, geo, lambda: cv.SemanticImage(msg, geo, cats),
                      lambda s: core.walls_from(s.channel(OBSTACLE_CHANNEL), s.objects_max(), cfg))
    assert np.array_equal(view.walls('bed', 0.5), core.wall_mask(full, cfg))
    assert view.walls('bed', 0.5).sum() > 0 and not view.walls('bed', 0.5)[20:24, 20:24].any()
    assert np.array_equal(view.target('bed', 0.5), sem.category('bed') > 0.5)
    assert view.target('bed', 0.5).sum() == 12
    img = cv.SemanticImage(msg, geo, cats)
    np.testing.assert_allclose(img.category('bed'), sem.category('bed'), atol=0.5 / 255)
    np.testing.assert_allclose(img.objects_max(), sem.data[2:].max(axis=0), atol=0.5 / 255)


def test_semantic_image_refuses_bad_maps_on_reading():
    cats, geo, sem, _, _ = semantic_pair()
    with pytest.raises(cv.GridError, match='geometry'):
        cv.SemanticImage(cv.semantic_map_to_image(sem, 'odom'), MapGeometry(41, 50), cats)
    sem.data[cats.channel('bed'), 0, 0] = np.nan
    img = cv.SemanticImage(cv.semantic_map_to_image(sem, 'odom'), geo, cats)
    with pytest.raises(cv.GridError, match='NaN'):
        img.category('bed')


def test_field_path_descends_the_action_field_to_the_region():
    cats, geo, sem, values, msg = semantic_pair()
    cfg = PlannerConfig()
    pose = Pose2D(0.0, 0.0, 0.0)
    g = pl.grids_from_values(values, geo, pose, cfg)
    goal = pl.disk_mask(geo, (1.2, 0.5), 0.0)
    plan = core.plan_step_field(g.traversible, goal, pose, geo, cfg, False, g.known, g.goal_walls)
    xy = pl.field_path(g, plan.field)
    assert np.allclose(xy[0], geo.cell_to_world(*g.agent_cell))
    end = geo.world_to_cell(xy[-1, 0], xy[-1, 1])
    assert plan.field[int(end[0]), int(end[1])] == 0.0               # ends in the goal region
    assert np.hypot(xy[-1, 0] - 1.2, xy[-1, 1] - 0.5) <= cfg.goal_radius_m + 0.05
    assert len(xy) > 10


def test_path_corners_keep_the_line_in_fewer_poses():
    cells = np.array([(0, 0)] + [(0, k) for k in range(1, 13)] +          # east 12
                     [(k, 12 + k) for k in range(1, 4)] +                  # north-east 3
                     [(3 + k, 15) for k in range(1, 3)])                   # north 2
    kept = pl.path_corners(cells, 5)
    assert kept.tolist() == [[0, 0], [0, 5], [0, 10], [0, 12], [3, 15], [5, 15]]
    # every cell of the path lies on the segment between the kept cells around it
    pos = [int(np.flatnonzero((cells == k).all(axis=1))[0]) for k in kept]
    for a, b in zip(pos[:-1], pos[1:]):
        assert b - a <= 5
        for i in range(a, b + 1):
            u = (i - a) / (b - a)
            np.testing.assert_allclose(cells[i], cells[a] + u * (cells[b] - cells[a]))
    assert pl.path_corners(cells, 1) is cells or np.array_equal(pl.path_corners(cells, 1), cells)
