"""Top-down projection of labelled clouds onto the project's map convention."""

import numpy as np
import pytest

from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry
from goal_core.perception.config import ProjectionConfig
from goal_core.perception.labels import FLOOR_LABEL, IGNORE_LABEL, WALL_LABEL
from goal_core.perception.projection import map_geometry_for, project_to_map, window_geometry

CHAIR, TABLE, PICTURE = 0, 1, 2
GEOM = MapGeometry(20, 30, (-1.0, 0.0), 0.05)   # x in [-1, 0.5), y in [0, 1)


def cell_centre(r, c, z):
    x, y = GEOM.cell_to_world(r, c)
    return [float(x), float(y), z]


def labelled_cloud():
    pts, lab, conf = [], [], []
    for r in range(20):                  # floor everywhere (unlabelled, in the floor band)
        for c in range(30):
            pts.append(cell_centre(r, c, 0.0)); lab.append(IGNORE_LABEL); conf.append(1.0)
    for z in (0.3, 0.5, 0.7):            # a chair column at (5, 7)
        pts.append(cell_centre(5, 7, z)); lab.append(CHAIR); conf.append(0.95)
    pts.append(cell_centre(8, 8, 0.6)); lab.append(TABLE); conf.append(0.2)   # low confidence
    pts.append(cell_centre(12, 3, 1.5)); lab.append(PICTURE); conf.append(0.9)  # above the band
    pts.append(cell_centre(15, 20, 1.0)); lab.append(WALL_LABEL); conf.append(0.9)
    pts.append(cell_centre(15, 20, 0.5)); lab.append(WALL_LABEL); conf.append(0.9)
    pts.append([5.0, 5.0, 0.0]); lab.append(FLOOR_LABEL); conf.append(1.0)  # outside the map
    return np.array(pts), np.array(lab), np.array(conf)


def test_projection_gives_expected_cells():
    pts, lab, conf = labelled_cloud()
    out = project_to_map(pts, lab, conf, GEOM, ProjectionConfig())
    sem = out.semantic
    cats = get_category_set()
    assert sem.data.shape == (23, 20, 30)
    obstacle = np.zeros((20, 30), bool)
    obstacle[5, 7] = obstacle[8, 8] = obstacle[15, 20] = True   # 0.25-0.85 m band
    np.testing.assert_array_equal(sem.obstacle > 0, obstacle)
    np.testing.assert_array_equal(sem.free > 0, ~obstacle)
    chair = np.zeros((20, 30), bool)
    chair[5, 7] = True
    np.testing.assert_array_equal(sem.category('chair') > 0, chair)
    assert sem.category('table').sum() == 0            # below the confidence threshold
    assert sem.category('picture')[12, 3] == 1.0       # wall-mounted objects kept
    assert sem.data[cats.channel('picture')].sum() == 1.0
    assert out.explored.all() and out.point_count[5, 7] == 4


def test_min_points_and_saturation():
    pts, lab, conf = labelled_cloud()
    out = project_to_map(pts, lab, conf, GEOM, ProjectionConfig(min_points_per_cell=4,
                                                               count_saturation=6.0))
    assert out.semantic.category('chair')[5, 7] == 0.0   # 3 chair points < 4
    out = project_to_map(pts, lab, conf, GEOM, ProjectionConfig(count_saturation=6.0))
    assert out.semantic.category('chair')[5, 7] == pytest.approx(0.5)


def test_floor_band_gives_free_space_whatever_the_label():
    pts = np.array([cell_centre(2, 2, 0.0), cell_centre(3, 3, 0.0)])
    lab = np.array([WALL_LABEL, FLOOR_LABEL])
    conf = np.ones(2)
    free = project_to_map(pts, lab, conf, GEOM).semantic.free
    assert free[2, 2] == 1 and free[3, 3] == 1
    strict = project_to_map(pts, lab, conf, GEOM, ProjectionConfig(floor_requires_label=True))
    assert strict.semantic.free[2, 2] == 0 and strict.semantic.free[3, 3] == 1


def test_geometry_only_projection_and_other_category_sets():
    pts, lab, conf = labelled_cloud()
    out = project_to_map(pts, None, None, GEOM)
    assert out.semantic.objects.sum() == 0 and out.semantic.obstacle[5, 7] == 1
    hm = project_to_map(pts, lab, conf, GEOM, categories=get_category_set('hm3d6'))
    assert hm.semantic.data.shape == (8, 20, 30)
    assert hm.semantic.category('chair')[5, 7] == 1.0


def test_map_geometry_grows_on_the_same_lattice():
    g1 = map_geometry_for(np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]), margin_m=0.5,
                          min_size_m=1.0)
    assert g1.origin_xy_m == pytest.approx((-0.5, -0.5))
    g2 = map_geometry_for(np.array([[3.03, -2.0, 0.0]]), previous=g1, margin_m=0.5)
    x0, x1, y0, y1 = g2.extent_m
    assert x0 <= -0.5 and y0 <= -2.5 and x1 >= 3.53 and y1 >= 1.5
    shift = (np.array(g2.origin_xy_m) - np.array(g1.origin_xy_m)) / 0.05
    np.testing.assert_allclose(shift, np.round(shift), atol=1e-6)   # same cell lattice


def test_window_recentres_only_near_the_border():
    w1 = window_geometry((0.0, 0.0), 4.0)
    assert window_geometry((0.5, 0.5), 4.0, w1) is w1
    w2 = window_geometry((1.8, 0.0), 4.0, w1)
    assert w2 is not w1 and w2.origin_xy_m[0] == pytest.approx(-0.2)


def test_sparse_category_counts_equal_a_dense_count_per_cell():
    """The category channels = clip(count / saturation, 0, 1) where count >= the minimum,
    counted here cell by cell with a dict on random labelled clouds."""
    import numpy as np
    from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry
    from goal_core.perception.config import ProjectionConfig
    from goal_core.perception.projection import _category_channels, project_to_map
    from goal_core.categories import get_category_set
    cats = get_category_set()
    rng = np.random.default_rng(3)
    geo = MapGeometry(origin_xy_m=(0.0, 0.0), width=40, height=30, resolution_m=0.05)
    cfg = ProjectionConfig()
    for n in (0, 1, 500, 20_000):
        pts = np.column_stack([rng.uniform(-0.2, 2.2, n), rng.uniform(-0.2, 1.7, n),
                               rng.uniform(0.0, 1.5, n)])
        lab = rng.integers(-1, 40, n)
        conf = rng.uniform(0, 1, n)
        got = project_to_map(pts, lab, conf, geo, cfg).semantic.data
        want = np.zeros_like(got[FIRST_CATEGORY_CHANNEL:])
        lut = _category_channels(cats)
        counts = {}
        for (x, y, z), l, c in zip(pts, lab, conf):
            r, k = int(np.floor(y / 0.05)), int(np.floor(x / 0.05))
            if not (0 <= r < 30 and 0 <= k < 40) or not (0 <= l < len(lut)):
                continue
            if lut[l] < 0 or c < cfg.confidence_threshold or not (
                    cfg.category_min_height_m <= z <= cfg.category_max_height_m):
                continue
            counts[(lut[l], r, k)] = counts.get((lut[l], r, k), 0) + 1
        for (ch, r, k), m in counts.items():
            if m >= cfg.min_points_per_cell:
                want[ch - FIRST_CATEGORY_CHANNEL, r, k] = min(m / cfg.count_saturation, 1.0)
        np.testing.assert_allclose(got[FIRST_CATEGORY_CHANNEL:], want, atol=1e-6)


def test_xy_extent_skips_rows_with_any_non_finite_value():
    from goal_core.perception.projection import xy_extent
    pts = np.array([[0.0, 1.0, 0.2], [2.0, -1.0, 0.1], [9.0, 9.0, np.nan], [np.inf, 0.0, 0.0]],
                   np.float32)
    lo, hi = xy_extent(pts)
    assert lo.tolist() == [0.0, -1.0] and hi.tolist() == [2.0, 1.0]
    lo, hi = xy_extent(pts[:2])                       # the one-pass path gives the same
    assert lo.tolist() == [0.0, -1.0] and hi.tolist() == [2.0, 1.0] and lo.dtype == np.float64
    assert xy_extent(pts[2:3]) is None and xy_extent(np.zeros((0, 3))) is None
