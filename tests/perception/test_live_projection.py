"""LiveProjection: a map kept up to date row by row equals project_to_map of the whole cloud."""

import numpy as np
import pytest

from goal_core.maps import MapGeometry
from goal_core.perception.config import ProjectionConfig
from goal_core.perception.labels import FLOOR_LABEL, IGNORE_LABEL, NUM_CATEGORIES
from goal_core.perception.projection import LiveProjection, project_to_map

GEOM = MapGeometry(40, 50, (-1.0, -0.5), 0.05)
CFG = ProjectionConfig(min_points_per_cell=2, count_saturation=3.0)


def random_rows(rng, n):
    """Points over and around the grid at every height band, labels of every kind."""
    pts = np.c_[rng.uniform(-1.3, 1.8, n), rng.uniform(-0.8, 1.8, n), rng.uniform(-0.3, 2.5, n)]
    pts[rng.random(n) < 0.3, 2] = 0.0                       # many floor points
    lab = rng.choice(np.r_[IGNORE_LABEL, FLOOR_LABEL, 0, 1, 2, NUM_CATEGORIES - 1], n)
    conf = rng.choice([0.5, 0.8, 1.0], n)
    # few distinct cells so that counts pass min_points_per_cell and go back below it
    pts[:, :2] = np.round(pts[:, :2] / 0.4) * 0.4 + 0.01
    return pts, lab, conf


def assert_same(live, pts, lab, conf, geom, rows=None):
    got = live.sync(pts, lab, conf, geom, rows=rows)
    want = project_to_map(pts, lab, conf, geom, CFG)
    np.testing.assert_array_equal(got.semantic.data, want.semantic.data)
    np.testing.assert_array_equal(got.point_count, want.point_count)
    np.testing.assert_array_equal(got.explored, want.explored)
    if live.occupancy is not None:               # the OccupancyGrid's codes of the same map
        data = want.semantic.data
        codes = np.where(data[1] > 0.5, 100, np.where(data[0] > 0.5, 0, -1))
        np.testing.assert_array_equal(live.occupancy, codes)
    return got


@pytest.mark.parametrize('dense', [True, False])
@pytest.mark.parametrize('codes', [None, (-1, 0, 100)])
def test_live_projection_follows_appends_and_changes_exactly(codes, dense):
    rng = np.random.default_rng(3)
    live = LiveProjection(CFG, occupancy_codes=codes, dense_categories=dense)
    pts, lab, conf = random_rows(rng, 400)
    got = assert_same(live, pts, lab, conf, GEOM)
    assert (got.semantic.data[2:] > 0).any() and (got.semantic.data[1] > 0).any()
    for step in range(12):
        new = random_rows(rng, 60)
        pts, lab, conf = (np.concatenate([a, b]) for a, b in zip((pts, lab, conf), new))
        rows = rng.choice(len(pts), 40, replace=False)       # re-labelled voxels
        lab = lab.copy()
        lab[rows] = rng.choice([IGNORE_LABEL, FLOOR_LABEL, 0, 1, 2], len(rows))
        conf = conf.copy()
        conf[rows[:10]] = 0.1                                # one falls below the threshold
        pts = pts.copy()
        pts[rows[10:15], 2] += 0.4                           # a voxel's mean moved
        got = assert_same(live, pts, lab, conf, GEOM)
        flat = np.arange(got.semantic.data[2:].size)         # every (category, cell) pair
        np.testing.assert_array_equal(live.category_values(flat),
                                      got.semantic.data[2:].reshape(-1))
    assert live.rebuilds == 1
    assert (live.map is None) == (not dense)                 # never a dense map kept


def test_named_rows_are_the_only_rows_compared_and_give_the_same_map():
    """``rows`` names the rows that may have changed: with a superset of them the map is
    exact; rows left out keep their old contribution (so the hint is what is read)."""
    rng = np.random.default_rng(4)
    live = LiveProjection(CFG)
    pts, lab, conf = random_rows(rng, 400)
    assert_same(live, pts, lab, conf, GEOM)
    for step in range(10):
        new = random_rows(rng, 50)
        pts, lab, conf = (np.concatenate([a, b]) for a, b in zip((pts, lab, conf), new))
        rows = rng.choice(400, 30, replace=False)
        lab = lab.copy()
        lab[rows] = rng.choice([IGNORE_LABEL, FLOOR_LABEL, 0, 1, 2], len(rows))
        pts = pts.copy()
        pts[rows[:5], 2] += 0.4
        hint = np.r_[rows, rng.choice(len(pts), 20), rows[:3], -1, 10 ** 6]   # a superset
        assert_same(live, pts, lab, conf, GEOM, rows=hint)
    assert live.rebuilds == 1
    before = live.sync(pts, lab, conf, GEOM).semantic.data.copy()
    lab = lab.copy()
    changed = np.flatnonzero((lab[:400] == 0) & (pts[:400, 2] > 0.9))[:5]
    lab[changed] = IGNORE_LABEL
    stale = live.sync(pts, lab, conf, GEOM, rows=np.zeros(0, np.int64)).semantic.data
    np.testing.assert_array_equal(stale, before)             # nothing named: nothing read
    assert_same(live, pts, lab, conf, GEOM, rows=changed)


def test_removing_the_last_point_of_a_cell_clears_it():
    live = LiveProjection(CFG)
    pts = np.array([[0.01, 0.01, 0.5], [0.01, 0.01, 0.6], [0.01, 0.01, 0.0]])
    lab = np.array([3, 3, IGNORE_LABEL])
    conf = np.ones(3)
    first = live.sync(pts, lab, conf, GEOM).semantic.data.copy()
    r, c = GEOM.world_to_cell(0.01, 0.01)
    assert first[1, r, c] == 1 and first[2 + 3, r, c] > 0
    lab2 = np.array([IGNORE_LABEL, 3, IGNORE_LABEL])          # 1 point left < min_points 2
    pts2 = pts.copy()
    pts2[:2, 2] = 0.05                                       # obstacle points now on the floor
    out = assert_same(live, pts2, lab2, conf, GEOM).semantic.data
    assert out[2 + 3, r, c] == 0 and out[1, r, c] == 0 and out[0, r, c] == 1


def test_new_geometry_or_fewer_rows_rebuild():
    rng = np.random.default_rng(5)
    live = LiveProjection(CFG, occupancy_codes=(-1, 0, 100))
    pts, lab, conf = random_rows(rng, 300)
    assert_same(live, pts, lab, conf, GEOM)
    bigger = MapGeometry(60, 70, (-1.5, -1.0), 0.05)
    assert_same(live, pts, lab, conf, bigger)
    assert_same(live, pts[:100], lab[:100], conf[:100], bigger)   # a reset upstream
    assert live.rebuilds == 3


def test_counts_widen_past_uint16():
    """Counts start as uint16: 70,000 points of one category in one cell still count right,
    and taking them out again empties the cell."""
    live = LiveProjection(ProjectionConfig(min_points_per_cell=66_000))
    n = 70_000
    pts = np.tile([[0.01, 0.01, 0.5]], (n, 1))
    lab = np.full(n, 3)
    out = live.sync(pts, lab, np.ones(n), GEOM)
    r, c = GEOM.world_to_cell(0.01, 0.01)
    assert out.point_count[r, c] == n and out.semantic.data[2 + 3, r, c] == 1.0
    lab2 = lab.copy()
    lab2[:10_000] = IGNORE_LABEL                              # 60,000 left: below 66,000
    assert live.sync(pts, lab2, np.ones(n), GEOM).semantic.data[2 + 3, r, c] == 0.0


def test_sparse_counts_match_a_dense_count_across_growth():
    from goal_core.perception.projection import SparseCounts
    rng = np.random.default_rng(4)
    dense = np.zeros(50_000, np.int64)
    sparse = SparseCounts(capacity=4)                # grows many times
    ever = set()
    for _ in range(30):
        keys = np.unique(rng.integers(0, 50_000, 400))
        ever.update(keys.tolist())
        delta = rng.integers(-3, 6, len(keys))
        dense[keys] += delta
        np.testing.assert_array_equal(sparse.add(keys, delta), dense[keys])
    probe = rng.integers(0, 50_000, 5000)
    np.testing.assert_array_equal(sparse.get(probe), dense[probe])
    assert len(sparse) == len(ever)                  # one entry per key ever counted
