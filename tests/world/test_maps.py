"""Ground-truth maps agree with hand-built scene geometry, cell by cell."""

import math

import numpy as np

from goal_core.categories import get_category_set
from goal_core.world.config import MapConfig
from goal_core.world.maps import full_semantic_map, map_geometry, polygon_mask
from goal_core.world.scene import Door, ObjectInstance, Room, Scene

CATS = get_category_set('mp3d21')


def _scene(objects, doors=()):
    rooms = [Room(0, 'living_room', 0.0, 0.0, 4.0, 3.0)]
    return Scene(4.0, 3.0, rooms, list(doors), list(objects))


def test_geometry_covers_house_plus_margin():
    geo = map_geometry(_scene([]), MapConfig(margin_m=0.5))
    assert (geo.height, geo.width) == (80, 100)
    assert geo.origin_xy_m == (-0.5, -0.5)


def test_axis_aligned_box_lands_on_exact_cells():
    chair = ObjectInstance(7, 'chair', (1.0, 1.0, 0.4), (0.5, 0.3, 0.8))
    gt = full_semantic_map(_scene([chair]))
    ch = gt.semantic.category('chair') > 0
    # x in [0.75, 1.25] -> cell centres 0.775..1.225 -> cols (x + 0.5) / 0.05 = 25..34
    # y in [0.85, 1.15] -> rows 27..32
    rows, cols = np.nonzero(ch)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (27, 32, 25, 34)
    assert ch.sum() == 6 * 10
    assert (gt.instances[ch] == 7).all() and (gt.instances[~ch] == -1).all()
    assert gt.semantic.obstacle[ch].all() and not gt.semantic.free[ch].any()


def test_yawed_box_matches_point_in_rectangle():
    yaw = math.radians(30)
    box = ObjectInstance(0, 'table', (2.0, 1.5, 0.4), (1.2, 0.6, 0.8), yaw)
    gt = full_semantic_map(_scene([box]))
    geo = gt.geometry
    rr, cc = np.mgrid[0:geo.height, 0:geo.width]
    x, y = geo.cell_to_world(rr, cc)
    u = math.cos(yaw) * (x - 2.0) + math.sin(yaw) * (y - 1.5)
    v = -math.sin(yaw) * (x - 2.0) + math.cos(yaw) * (y - 1.5)
    expected = (np.abs(u) <= 0.6) & (np.abs(v) <= 0.3)
    np.testing.assert_array_equal(gt.semantic.category('table') > 0, expected)


def test_walls_free_and_door_opening():
    door = Door((0, 1), (2.0, 3.0), 0.9, 'x')          # in the north outer wall
    gt = full_semantic_map(_scene([], [door]))
    obst, free = gt.semantic.obstacle > 0, gt.semantic.free > 0
    # south wall y in [-0.05, 0.05] -> rows 9 and 10 (centres -0.025, 0.025)
    assert obst[9:11, 20:80].all() and not obst[8, 20:80].any() and not obst[11, 20:80].any()
    # interior: x in (0.05, 3.95), y in (0.05, 2.95) -> rows 11..68, cols 11..88
    assert free[11:69, 11:89].all()
    # the opening x in [1.55, 2.45] -> cols 41..58; only row 69 (y 2.975) is inside the room
    assert free.sum() == 58 * 78 + 18
    opening_cols = np.nonzero(~obst[69, 10:91])[0] + 10
    assert (opening_cols.min(), opening_cols.max()) == (41, 58)
    assert free[69, 41:59].all() and not free[70].any()
    # navigable keeps 0.18 m from every non-free cell centre
    nav = gt.navigable
    assert nav[40, 50] and not nav[13, 50] and nav[15, 50]


def test_high_and_mounted_objects_are_not_obstacles_but_keep_their_channel():
    picture = ObjectInstance(0, 'picture', (1.0, 0.1, 1.5), (0.6, 0.04, 0.4))
    shelf = ObjectInstance(1, 'cabinet', (3.0, 2.0, 1.9), (0.6, 0.4, 0.4))   # bottom at 1.7 m
    cushion = ObjectInstance(2, 'cushion', (2.0, 2.0, 0.8), (0.3, 0.3, 0.1))
    sofa = ObjectInstance(3, 'sofa', (2.0, 2.0, 0.35), (1.0, 0.6, 0.7))
    gt = full_semantic_map(_scene([picture, shelf, cushion, sofa]))
    sem = gt.semantic
    for name in ('picture', 'cabinet'):
        cells = sem.category(name) > 0
        assert cells.any() and not (sem.obstacle[cells] > 0).any(), name
    cab = sem.category('cabinet') > 0
    assert (sem.free[cab] > 0).all()
    cush = sem.category('cushion') > 0
    assert (sem.category('sofa')[cush] > 0).all()          # channels overlap
    assert (gt.instances[cush] == 2).all()                  # the top-most object wins
    assert (gt.heights_m[cush] == np.float32(0.85)).all()


def test_polygon_mask_includes_centre_points_only():
    from goal_core.maps import MapGeometry
    geo = MapGeometry(10, 10, (0.0, 0.0), 0.1)
    tri = np.array([(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)])
    m = polygon_mask(tri, geo)
    rr, cc = np.mgrid[0:10, 0:10]
    np.testing.assert_array_equal(m, (rr + 0.5) + (cc + 0.5) <= 10)
