"""LiveDetections: the voxel rule kept up to date row by row equals detect_voxel_cells."""

from functools import partial

import numpy as np
import pytest

from goal_core.agent.detection import (LEARNED_DETECTION, DetectionConfig, LiveDetections,
                                       detect_voxel_cells)
from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry
from goal_core.perception.projection import category_index

GEOM = MapGeometry(40, 50, (-1.0, -0.5), 0.05)
K = 5
# few voxels per cell, tentative cells on: every branch of the rule is reached
RULE = DetectionConfig(min_points_per_cell=2, min_confidence=0.75, tentative_confidence=0.5,
                       min_sightings=2, window_frames=2)


def random_rows(rng, n):
    """Voxels over and around the grid at every height, categories -1..K (K: none)."""
    pts = np.c_[rng.uniform(-1.3, 1.8, n), rng.uniform(-0.8, 1.8, n), rng.uniform(-0.3, 1.5, n)]
    pts[:, :2] = np.round(pts[:, :2] / 0.6) * 0.6 + 0.01    # few cells: counts cross 2
    return (pts.astype(np.float32), rng.integers(-1, K + 1, n),
            rng.choice([0.25, 0.5, 0.625, 0.75, 0.875], n).astype(np.float32), rng.integers(0, 4, n))


def assert_same(live, rows, *cloud, geom=GEOM, rule=RULE):
    got = live.sync(*cloud, geom, rows=rows)
    want = detect_voxel_cells(*cloud, geom, K, rule)
    assert got.shape == want.shape
    for name in ('cells', 'candidates', 'tentative'):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    return got


@pytest.mark.parametrize('hinted', [False, True])
def test_live_detections_follow_appends_relabels_moves_and_sightings(hinted):
    rng = np.random.default_rng(7)
    live = LiveDetections(K, RULE)
    pts, cat, conf, seen = random_rows(rng, 500)
    got = assert_same(live, None, pts, cat, conf, seen)
    assert got.cells.size and got.tentative.size
    for step in range(15):
        new = random_rows(rng, 40)
        pts, cat, conf, seen = (np.concatenate([a, b]) for a, b in
                                zip((pts, cat, conf, seen), new))
        rows = rng.choice(len(pts) - 40, 60, replace=False)
        cat[rows[:20]] = rng.integers(-1, K + 1, 20)          # relabelled
        conf[rows[20:35]] = rng.choice([0.25, 0.5, 0.75, 0.875], 15)   # more or less sure
        seen[rows[35:50]] += 1                                # seen again
        pts[rows[50:], 2] += 0.5                              # moved out of / into the band
        assert_same(live, np.r_[rows, rows[:7]] if hinted else None, pts, cat, conf, seen)
    assert live.rebuilds == 1


def test_new_geometry_fewer_rows_or_reset_start_over():
    rng = np.random.default_rng(8)
    live = LiveDetections(K, RULE)
    cloud = random_rows(rng, 300)
    assert_same(live, None, *cloud)
    bigger = MapGeometry(60, 70, (-1.5, -1.0), 0.05)
    assert_same(live, np.zeros(0, np.int64), *cloud, geom=bigger)   # the hint is ignored
    assert_same(live, None, *(a[:100] for a in cloud), geom=bigger)
    live.reset()
    assert_same(live, np.zeros(0, np.int64), *cloud, geom=bigger)
    assert live.rebuilds == 4


def test_a_hint_is_all_that_is_read():
    """Rows not named keep what they voted for: the caller's hint must cover every change."""
    live = LiveDetections(K, RULE)
    pts = np.array([[0.01, 0.01, 0.2], [0.01, 0.01, 0.3]], np.float32)
    cat, conf, seen = np.array([2, 2]), np.array([0.875, 0.875], np.float32), np.array([3, 3])
    first = live.sync(pts, cat, conf, seen, GEOM)
    assert first.cells.size == 1
    cat = np.array([2, -1])
    assert np.array_equal(live.sync(pts, cat, conf, seen, GEOM, rows=[]).cells, first.cells)
    assert live.sync(pts, cat, conf, seen, GEOM, rows=[1]).cells.size == 0


def test_raw_labels_through_category_of_and_the_shipped_rule():
    """With ``category_of`` the rule reads segmentation label ids (here the shipped rule:
    5 voxels per cell, confidence 0.8, 3 sightings, 0.85 m band)."""
    cats = get_category_set()
    rng = np.random.default_rng(9)
    n = 6000
    pts = np.c_[np.round(rng.uniform(0, 1.9, (n, 2)) / 0.5) * 0.5 + 0.01,
                rng.uniform(0, 1.0, n)].astype(np.float32)
    labels = rng.integers(-1, 24, n)             # every mp3d21 id, wall, floor, other, none
    conf = rng.uniform(0.75, 1.0, n).astype(np.float32)
    seen = rng.integers(2, 7, n)
    live = LiveDetections(len(cats), LEARNED_DETECTION,
                          category_of=partial(category_index, categories=cats))
    for step in range(5):
        rows = rng.choice(n, 600, replace=False)
        labels[rows] = rng.integers(-1, 24, 600)
        got = live.sync(pts, labels, conf, seen, GEOM, rows=rows if step else None)
        want = detect_voxel_cells(pts, category_index(labels, cats), conf, seen, GEOM,
                                  len(cats), LEARNED_DETECTION)
        np.testing.assert_array_equal(got.cells, want.cells)
        np.testing.assert_array_equal(got.candidates, want.candidates)
    assert want.cells.size > 5


def test_mismatched_lengths_are_refused():
    live = LiveDetections(K, RULE)
    with pytest.raises(ValueError, match='sightings'):
        live.sync(np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(2), GEOM)
