"""The learned detection rule on a labelled voxel cloud, and streaming incremental labels.

Known answers on hand-made voxel sets: what makes a target cell of the map (and what does
not), and which voxels reach the network when a cloud grows frame by frame.
"""

import threading

import numpy as np
import pytest

from goal_core.agent.detection import (LEARNED_DETECTION, DetectionConfig, confirm_objects,
                                       confirmed_cells, detect_voxel_cells, target_within)
from goal_core.categories import get_category_set
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.perception.incremental import IncrementalConfig, IncrementalSegmenter
from goal_core.perception.labels import FLOOR_LABEL, NUM_CLASSES, OTHER_LABEL
from goal_core.perception.projection import category_index, project_to_map

CATS = get_category_set()
GEO = MapGeometry(40, 40, (0.0, 0.0), 0.05)
TABLE = CATS.index('table')


def column(x, y, n, z0=0.1, dz=0.05):
    """``n`` voxels stacked in the map cell around (x, y), one per 5 cm from ``z0`` up."""
    return np.stack([np.full(n, x), np.full(n, y), z0 + dz * np.arange(n)], 1)


def detect(points, sightings, confidence=0.95, category=TABLE, cfg=LEARNED_DETECTION):
    n = len(points)
    return detect_voxel_cells(points, np.full(n, category), np.full(n, confidence),
                              np.full(n, sightings), GEO, len(CATS), cfg).mask()


def cell(x, y):
    r, c = GEO.world_to_cell(x, y)
    return int(r), int(c)


def test_one_spurious_voxel_never_makes_a_cell():
    found = detect(column(0.51, 0.51, 1), sightings=50, confidence=1.0)
    assert not found.any()


def test_an_object_seen_in_enough_frames_makes_its_cell():
    obj = column(1.02, 0.52, 8)                          # 0.10 .. 0.45 m: in the band
    assert not detect(obj, sightings=2).any()            # seen in 2 frames: not yet
    found = detect(obj, sightings=3)
    assert found.sum() == 1 and found[(TABLE,) + cell(1.02, 0.52)]
    assert not detect(obj[:4], sightings=3).any()        # 4 voxels < 5 per cell
    below = LEARNED_DETECTION.min_confidence - 0.05
    assert not detect(obj, sightings=3, confidence=below).any()   # below the rule's confidence
    assert detect(obj, sightings=3, confidence=LEARNED_DETECTION.min_confidence).any()
    assert not detect(column(1.02, 0.52, 8, z0=0.9), sightings=9).any()  # above 0.85 m


def test_categories_count_separately_and_non_categories_never_count():
    obj = column(1.02, 0.52, 6)
    cat = np.array([TABLE] * 3 + [TABLE + 1] * 3)        # 3 + 3 voxels of two categories
    found = detect_voxel_cells(obj, cat, np.ones(6), np.full(6, 5), GEO, len(CATS),
                               DetectionConfig(min_points_per_cell=4))
    assert not found.mask().any() and len(found.candidates) == 2
    assert (category_index(np.array([FLOOR_LABEL, OTHER_LABEL, -1, 99]), CATS) == -1).all()
    lab = CATS.to_mp3d21[TABLE]
    assert category_index(np.array([lab]), CATS).tolist() == [TABLE]


def test_confirm_objects_keeps_only_detected_cells_and_the_stop_check_reads_them():
    real, noise = column(1.02, 0.52, 8), column(0.27, 1.52, 1)
    pts = np.concatenate([real, noise])
    labels = np.full(len(pts), CATS.to_mp3d21[TABLE])
    conf = np.full(len(pts), 0.95)
    smap = project_to_map(pts, labels, conf, GEO, categories=CATS).semantic
    assert smap.category('table')[cell(0.27, 1.52)] == 1.0      # projection alone keeps it
    found = detect_voxel_cells(pts, category_index(labels, CATS), conf, np.full(len(pts), 4),
                               GEO, len(CATS))
    assert found.mask().sum() == 1 and len(found.candidates) == 2
    confirm_objects(smap, found)
    assert smap.category('table')[cell(0.27, 1.52)] == 0.0      # the spurious voxel is gone
    assert smap.category('table')[cell(1.02, 0.52)] == 1.0
    assert smap.objects.sum() == 1.0
    assert target_within(smap, 'table', (1.5, 0.5), 0.6)
    assert not target_within(smap, 'table', (0.27, 1.52), 0.6)
    assert not target_within(smap, 'chair', (1.0, 0.5), 5.0)
    with pytest.raises(ValueError, match='do not match'):
        confirm_objects(SemanticMap.empty(MapGeometry(4, 4, (0.0, 0.0), 0.05), CATS), found)


def test_confirmed_cells_are_the_cells_confirm_objects_keeps():
    """Random labelled clouds: the sparse read equals the nonzero cells of the confirmed map
    (the map itself is left as projected)."""
    rng = np.random.default_rng(3)
    for trial in range(5):
        n = 3000
        pts = np.stack([rng.uniform(0, 2, n), rng.uniform(0, 2, n), rng.uniform(0, 1.2, n)], 1)
        labels = rng.integers(-1, NUM_CLASSES, n)
        conf = rng.uniform(0.5, 1.0, n)
        sightings = rng.integers(1, 6, n)
        smap = project_to_map(pts, labels, conf, GEO, categories=CATS).semantic
        found = detect_voxel_cells(pts, category_index(labels, CATS), conf, sightings, GEO,
                                   len(CATS), DetectionConfig(min_points_per_cell=2))
        before = smap.data.copy()
        flat, values = confirmed_cells(smap, found)
        assert np.array_equal(smap.data, before)                 # untouched
        kept = confirm_objects(smap.copy(), found).data[2:].reshape(-1)
        assert len(flat) > 0 and np.array_equal(flat, np.flatnonzero(kept))
        assert np.array_equal(values, kept[flat])


def test_bad_voxel_arrays_are_refused():
    with pytest.raises(ValueError, match='sightings'):
        detect_voxel_cells(np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(2), GEO,
                           len(CATS))


class Recorder:
    """A segmenter that records the points of every call; labels everything 'table'-ish."""

    def __init__(self, gate=None):
        self.calls, self.gate = [], gate

    def probabilities(self, points, colors):
        self.calls.append(np.array(points, np.float64))
        if self.gate is not None:
            self.gate.wait(10)
        prob = np.zeros((len(points), NUM_CLASSES), np.float32)
        prob[:, CATS.to_mp3d21[TABLE]] = 0.95
        prob[:, FLOOR_LABEL] = 0.05
        return prob


def patch(x0, y0, n=10):
    g = (np.arange(n) + 0.5) * 0.05
    xx, yy = np.meshgrid(x0 + g, y0 + g)
    return np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.3)], 1)


CFG = IncrementalConfig(cell_m=0.5, context_m=0.5, min_new_voxels=1)


def test_only_new_voxels_and_their_window_reach_the_network():
    rec = Recorder()
    inc = IncrementalSegmenter(rec, CFG)
    grey = lambda p: np.full((len(p), 3), 100, np.uint8)   # noqa: E731
    a = patch(0.0, 0.0)
    inc.observe(a, grey(a))
    stats = inc.run_pass()
    assert stats.n_context == len(a) and len(rec.calls) == 1
    labels, conf = inc.lookup(a)
    assert (labels == CATS.to_mp3d21[TABLE]).all() and np.allclose(conf, 0.95, atol=1e-3)
    assert inc.run_pass() is None                        # nothing new: no network run
    inc.observe(a, grey(a))                              # the same voxels seen again
    assert inc.run_pass() is None
    for k in range(1, 6):                                # the cloud grows far away
        b = patch(3.0 * k, 3.0)
        inc.observe(b, grey(b))
        inc.run_pass()
        # only the new patch went through the network, not the 100 * k voxels before it
        assert len(rec.calls[-1]) == len(b)
        assert np.abs(rec.calls[-1][:, 0] - 3.0 * k).max() < 0.5
    assert len(inc) == 600 and inc.n_segmented == 600 and inc.n_passes == 6
    labels, _ = inc.lookup(np.array([[100.0, 100.0, 0.0], [np.nan, 0, 0]]))
    assert labels.tolist() == [-1, -1]


def test_voxels_added_during_a_pass_wait_for_the_next_one():
    gate = threading.Event()
    rec = Recorder(gate)
    inc = IncrementalSegmenter(rec, CFG)
    grey = lambda p: np.full((len(p), 3), 100, np.uint8)   # noqa: E731
    a, b = patch(0.0, 0.0), patch(5.0, 5.0)
    inc.observe(a, grey(a))
    worker = threading.Thread(target=inc.run_pass)
    worker.start()
    assert _wait(lambda: len(rec.calls) == 1)
    inc.observe(b, grey(b))                              # while the network runs
    assert (inc.lookup(b)[0] == -1).all()
    gate.set()
    worker.join(10)
    assert (inc.lookup(a)[0] >= 0).all() and (inc.lookup(b)[0] == -1).all()
    inc.run_pass()
    assert len(rec.calls[-1]) == len(b) and (inc.lookup(b)[0] >= 0).all()


def _wait(pred, timeout_s=10.0):
    import time
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


def test_the_learned_agent_mapper_applies_the_same_rule():
    """goal eval --mode learned: a wall of 'table' voxels in view (0-0.85 m part in band)
    becomes target cells only from the third frame that sees it (min_sightings 3)."""
    from goal_core.agent.learned_mapper import LearnedMapper
    from goal_core.agent.observation import Observation
    from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
    k = CameraIntrinsics.from_hfov(32, 24, 79.0)
    mapper = LearnedMapper(k, CATS, segmenter=Recorder(), segment_every=1)
    mapper.reset(MapGeometry(80, 80, (-2.0, -2.0), 0.05))
    pose = Pose2D(0.0, 0.0, 0.0)
    obs = Observation(pose, rgb=np.full((24, 32, 3), 90, np.uint8),
                      depth_m=np.full((24, 32), 1.0, np.float32),
                      T_map_optical=camera_pose_from_base(pose, 0.88))
    counts = []
    for _ in range(4):
        counts.append(int((mapper.update(obs).semantic.category('table') > 0.5).sum()))
    assert counts[0] == counts[1] == 0 and counts[2] > 0 and counts[3] == counts[2]
    det = mapper.detections(mapper.geometry)
    assert det.mask()[TABLE].sum() == counts[2]


def test_tentative_cells_lie_between_the_two_confidences():
    from dataclasses import replace
    from goal_core.agent.detection import category_cells
    cfg = replace(LEARNED_DETECTION, tentative_confidence=0.6)
    sure, unsure, weak = column(0.52, 0.52, 6), column(1.02, 0.52, 6), column(1.52, 0.52, 6)
    pts = np.concatenate([sure, unsure, weak])
    conf = np.repeat([0.95, 0.7, 0.5], 6)
    det = detect_voxel_cells(pts, np.full(18, TABLE), conf, np.full(18, 5), GEO, len(CATS), cfg)
    shape = (len(CATS),) + GEO.shape
    assert [tuple(np.unravel_index(i, shape)) for i in det.cells] == [(TABLE,) + cell(0.52, 0.52)]
    assert [tuple(np.unravel_index(i, shape)) for i in det.tentative] == \
        [(TABLE,) + cell(1.02, 0.52)]
    rows, cols = category_cells(det.tentative, shape, TABLE)
    assert list(zip(rows.tolist(), cols.tolist())) == [cell(1.02, 0.52)]
    assert category_cells(det.tentative, shape, TABLE + 1)[0].size == 0
    # The same voxels under the rule without tentative cells: none, and the same detections.
    plain = detect_voxel_cells(pts, np.full(18, TABLE), conf, np.full(18, 5), GEO, len(CATS),
                               LEARNED_DETECTION)
    assert plain.tentative.size == 0 and plain.cells.tolist() == det.cells.tolist()
    # A tentative cell still needs the sightings and the voxels per cell.
    few = detect_voxel_cells(unsure, np.full(6, TABLE), np.full(6, 0.7), np.full(6, 2), GEO,
                             len(CATS), cfg)
    assert few.tentative.size == 0


def test_a_tentative_confidence_above_the_detection_confidence_is_refused():
    with pytest.raises(ValueError, match='tentative_confidence'):
        DetectionConfig(min_confidence=0.7, tentative_confidence=0.8)
