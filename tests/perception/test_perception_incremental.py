"""Bounded-cost incremental segmentation, per-voxel sightings and the VoxelLabels API."""

import numpy as np
import pytest

from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.perception.incremental import (IncrementalConfig, fuse, plan_window,
                                              segmenter_probabilities)
from goal_core.perception.labels import FLOOR_LABEL, NUM_CLASSES
from goal_core.perception.segmenter import Segmentation
from goal_core.perception.semantic_mapper import SemanticMapper, SemanticMapperConfig
from goal_core.perception.voxel_map import VoxelHashMap

K = CameraIntrinsics.from_hfov(64, 48, 79.0)


class CountingSegmenter:
    """Labels z in 0.25..1.2 m 'chair' (id 0), the rest floor; records every call's size."""

    def __init__(self):
        self.sizes = []

    def segment(self, points, colors):
        self.sizes.append(len(points))
        lab = np.where((points[:, 2] > 0.25) & (points[:, 2] < 1.2), 0, FLOOR_LABEL)
        return Segmentation(lab.astype(np.int16), np.full(len(points), 0.8, np.float32))


def grid(x0, y0, n=20, step=0.05):
    g = (np.arange(n) + 0.5) * step
    xx, yy = np.meshgrid(x0 + g, y0 + g)
    return np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], 1)


def test_window_covers_dirty_voxels_with_context_and_skips_far_ones():
    near, far = grid(0.0, 0.0), grid(10.0, 10.0)
    xyz = np.concatenate([near, far])
    dirty = np.zeros(len(xyz), bool)
    dirty[:10] = True                                   # a few voxels of the first patch
    win = plan_window(xyz, dirty, np.zeros(len(xyz)), IncrementalConfig(cell_m=0.5,
                                                                        context_m=0.5,
                                                                        min_new_voxels=1))
    assert set(np.flatnonzero(dirty)) <= set(win.update) <= set(win.context)
    assert win.context.max() < len(near)                # the far patch is not segmented
    assert len(win.context) == len(near) and win.n_dirty_left == 0
    assert plan_window(xyz, np.zeros(len(xyz), bool), np.zeros(len(xyz))) is None


def test_fuse_context_updates_the_ring_the_network_saw():
    a, b = grid(0.0, 0.0, n=10), grid(0.5, 0.0, n=10)   # two neighbouring 0.5 m columns
    xyz = np.concatenate([a, b])
    dirty = np.zeros(len(xyz), bool)
    dirty[len(a):] = True                               # only the second column is new
    kw = dict(cell_m=0.5, context_m=0.5, min_new_voxels=1)
    plain = plan_window(xyz, dirty, np.zeros(len(xyz)),
                        IncrementalConfig(fuse_context=False, **kw))
    both = plan_window(xyz, dirty, np.zeros(len(xyz)), IncrementalConfig(fuse_context=True, **kw))
    assert np.array_equal(plain.context, both.context)  # the network sees the same voxels
    assert set(plain.update) == set(range(len(a), len(xyz)))
    assert np.array_equal(both.update, both.context)    # the old column is relabelled too
    assert plain.n_dirty_left == both.n_dirty_left == 0


def test_budget_bounds_a_pass_and_passes_finish_the_cloud():
    xyz = np.concatenate([grid(x, y) for x in range(0, 8, 1) for y in range(0, 8, 1)])
    newest = np.arange(len(xyz))
    cfg = IncrementalConfig(cell_m=1.0, context_m=1.0, max_context_voxels=4000, min_new_voxels=1)
    count = np.zeros(len(xyz), np.uint16)
    prob = np.zeros((len(xyz), NUM_CLASSES), np.float16)
    passes = 0
    while (win := plan_window(xyz, count == 0, newest, cfg)) is not None:
        passes += 1
        assert len(win.context) <= 4000
        if passes == 1:
            assert len(xyz) - 1 in win.update           # the newest voxel goes first
            assert win.n_dirty_left > 0
        fuse(prob, count, win.update, np.full((len(win.update), NUM_CLASSES), 1 / NUM_CLASSES,
                                             np.float32), cfg.max_fusion_weight)
        assert passes < 100
    assert passes > 2 and (count > 0).all()


def test_columns_wait_for_enough_new_voxels_or_long_enough():
    xyz = grid(0.0, 0.0)
    dirty = np.zeros(len(xyz), bool)
    dirty[:10] = True
    newest = np.full(len(xyz), 100)
    cfg = IncrementalConfig(min_new_voxels=32, max_wait_frames=25)
    assert plan_window(xyz, dirty, newest, cfg) is None              # 10 stray voxels wait
    assert plan_window(xyz, dirty, newest, cfg, force=True) is not None
    old = newest.copy()
    old[:10] = 70                                                     # waited 30 frames
    assert set(np.flatnonzero(dirty)) <= set(plan_window(xyz, dirty, old, cfg).update)
    many = np.zeros(len(xyz), bool)
    many[np.flatnonzero((xyz[:, 0] < 0.5) & (xyz[:, 1] < 0.5))[:40]] = True   # 40 in one column
    assert plan_window(xyz, many, newest, cfg) is not None


def test_fusion_is_a_capped_running_mean():
    prob = np.zeros((1, 2), np.float16)
    count = np.zeros(1, np.uint16)
    fuse(prob, count, np.array([0]), np.array([[1.0, 0.0]], np.float32), max_weight=2)
    fuse(prob, count, np.array([0]), np.array([[0.0, 1.0]], np.float32), max_weight=2)
    np.testing.assert_allclose(prob[0], [0.5, 0.5], atol=1e-3)
    for _ in range(3):
        fuse(prob, count, np.array([0]), np.array([[0.0, 1.0]], np.float32), max_weight=2)
    # the stored mean weighs as 2 passes at most: 1 - 0.5 * (2/3)^3, not 1 - 0.5 * 2/5
    assert count[0] == 5 and float(prob[0, 1]) == pytest.approx(1 - 0.5 * (2 / 3) ** 3, abs=2e-3)


def test_label_only_segmenters_become_probabilities():
    seg = CountingSegmenter()
    p = segmenter_probabilities(seg, np.array([[0, 0, 0.5], [0, 0, 0.0]]), np.zeros((2, 3)))
    assert p.shape == (2, NUM_CLASSES)
    np.testing.assert_allclose(p.sum(1), 1.0, atol=1e-5)
    assert p[0].argmax() == 0 and p[1].argmax() == FLOOR_LABEL and p[0, 0] == pytest.approx(0.8)


def wall_depth(distance_m=2.0):
    return np.full((48, 64), distance_m, np.float32)


def test_incremental_mapper_segments_only_what_is_new():
    seg = CountingSegmenter()
    cfg = SemanticMapperConfig(segment_every=1,
                               incremental=IncrementalConfig(cell_m=0.5, context_m=0.5,
                                                             min_new_voxels=1))
    m = SemanticMapper(seg, cfg)
    T0 = camera_pose_from_base(Pose2D(0.0, 0.0, 0.0), 0.88)
    m.integrate(None, wall_depth(), K, T0)
    first = seg.sizes[-1]
    assert first == len(m.mapper)                       # first pass: everything is new
    m.integrate(None, wall_depth(), K, T0)              # same view: nothing new, no call
    assert len(seg.sizes) == 1
    for i in range(1, 6):                               # walk along y: new wall each frame
        m.integrate(None, wall_depth(), K, camera_pose_from_base(Pose2D(0.0, 0.6 * i, 0.0), 0.88))
    assert len(m.mapper) > 3 * first
    assert max(seg.sizes[1:]) < 0.8 * len(m.mapper)     # a pass sees a window, not the map
    vl = m.voxel_labels(with_probabilities=True)
    assert len(vl) == len(m.mapper) and (vl.n_labelled > 0).all() and (vl.labels >= 0).all()
    assert vl.frames_seen.max() >= 2 and vl.frames_seen.min() >= 1
    assert vl.probabilities.shape == (len(vl), NUM_CLASSES)
    np.testing.assert_allclose(vl.confidence, vl.probabilities.max(1), atol=2e-3)
    assert (vl.first_seen <= vl.last_seen).all()
    full = SemanticMapper(CountingSegmenter(), SemanticMapperConfig(segmentation='full'))
    full.integrate(None, wall_depth(), K, T0)
    assert full.segment().n_segmented == len(full.mapper)


def test_per_pixel_labels_count_labelled_frames_and_agreement():
    m = SemanticMapper(None)
    T0 = camera_pose_from_base(Pose2D(0.0, 0.0, 0.0), 0.88)
    labels = np.zeros((48, 64), np.int16)
    for lab in (labels, labels, labels + 5):
        m.integrate(None, wall_depth(), K, T0, labels=lab)
    vl = m.voxel_labels()
    assert (vl.labels == 0).all() and (vl.n_labelled == 3).all() and (vl.frames_seen == 3).all()
    assert vl.confidence.max() <= 1.0 and vl.confidence.min() >= 0.5


def test_rows_reused_after_eviction_start_blank():
    vm = VoxelHashMap(1.0, max_voxels=10, evict_fraction=0.5, n_prob_classes=3)
    for f in range(4):
        pts = np.array([[10.0 * f + i, 0.0, 0.0] for i in range(6)])
        vm.merge(pts, np.zeros((6, 3)), f)
        vm.seg_count[:vm.n] = 7
        vm.seg_prob[:vm.n] = 1.0
    vm.merge(np.array([[500.0, 0, 0]]), np.zeros((1, 3)), 9)
    row = vm.lookup(vm.keys[vm.n - 1:vm.n])[0]
    assert vm.count[row] == 1 and vm.frames_seen[row] == 1 and vm.seg_count[row] == 0
    assert (vm.seg_prob[row] == 0).all() and vm.first_seen[row] == 9


def test_incremental_segmenter_for_cloud_streams():
    from goal_core.perception.incremental import IncrementalSegmenter
    inner = CountingSegmenter()
    seg = IncrementalSegmenter(inner, IncrementalConfig(cell_m=0.5, context_m=0.5,
                                                         min_new_voxels=1))
    room = grid(0.0, 0.0, n=40) + [0, 0, 0.5]             # 2 x 2 m of 'chair' height
    out = seg.segment(room, np.zeros((len(room), 3), np.uint8))
    assert inner.sizes == [len(room)] and (out.labels == 0).all()
    assert out.confidence == pytest.approx(0.8, abs=2e-3)
    again = seg.segment(room, np.zeros((len(room), 3), np.uint8))
    assert len(inner.sizes) == 1 and (again.labels == out.labels).all()   # nothing new
    grown = np.concatenate([room, grid(6.0, 6.0, n=10)])                   # a far new patch
    res = seg.segment(grown, np.zeros((len(grown), 3), np.uint8))
    assert inner.sizes[-1] == 100 and (res.labels[len(room):] == FLOOR_LABEL).all()
    bad = seg.segment(np.full((2, 3), np.nan), np.zeros((2, 3), np.uint8))
    assert (bad.labels == -1).all()


def test_relabelled_since_names_the_voxels_of_each_pass_and_gives_up_on_evictions():
    from goal_core.perception.incremental import IncrementalConfig, IncrementalSegmenter
    from goal_core.perception.segmenter import Segmentation
    from goal_core.perception.voxel_map import unpack_keys

    class Flat:
        def segment(self, points, colors):
            return Segmentation(np.zeros(len(points), np.int16),
                                np.full(len(points), 0.8, np.float32))

    rng = np.random.default_rng(2)
    seg = IncrementalSegmenter(Flat(), IncrementalConfig(min_new_voxels=1), max_voxels=2000)
    assert seg.relabelled_since(0).shape == (0, 3)
    assert seg.relabelled_since(5) is None                 # a version not reached yet
    seg.observe(rng.uniform(0, 1, (500, 3)), np.zeros((500, 3), np.uint8))
    first = seg.run_pass(force=True)
    v1 = seg.label_version
    seg.observe(rng.uniform(3, 4, (500, 3)), np.zeros((500, 3), np.uint8))
    second = seg.run_pass(force=True)
    cells = lambda rows: {tuple(c) for c in unpack_keys(seg.voxels.keys[rows])}  # noqa: E731
    assert {tuple(c) for c in seg.relabelled_since(v1)} == cells(second.updated)
    assert {tuple(c) for c in seg.relabelled_since(0)} == cells(first.updated) | \
        cells(second.updated)
    assert seg.relabelled_since(seg.label_version).shape == (0, 3)
    v2 = seg.label_version
    seg.observe(rng.uniform(6, 9, (4000, 3)), np.zeros((4000, 3), np.uint8))  # evicts
    assert seg.label_version > v2 and seg.relabelled_since(v2) is None
    v3 = seg.label_version
    seg.reset()
    assert seg.relabelled_since(v3) is None


def test_incremental_config_from_strings_parses_and_refuses():
    cfg = IncrementalConfig.from_strings(['context_m=1.0', 'fuse_context=true',
                                          'max_context_voxels=5000'])
    assert (cfg.context_m, cfg.fuse_context, cfg.max_context_voxels) == (1.0, True, 5000)
    assert IncrementalConfig.from_strings([]) == IncrementalConfig()
    for bad in (['nope=1'], ['context_m'], ['fuse_context=maybe'], ['context_m=-1']):
        with pytest.raises(ValueError):
            IncrementalConfig.from_strings(bad)


def test_fused_probabilities_are_stored_in_a_byte_and_fuse_like_floats():
    from goal_core.perception.fused import FUSED_DTYPE, decode_fused, encode_fused
    assert FUSED_DTYPE == np.uint8
    p = np.array([[0.0, 1.0, 0.5, 0.2, -0.1, 1.3]], np.float32)
    code = encode_fused(p)
    assert code.dtype == np.uint8 and code.tolist() == [[0, 255, 128, 51, 0, 255]]
    assert np.allclose(decode_fused(code), np.clip(p, 0, 1), atol=0.5 / 255)
    assert decode_fused(code).dtype == np.float32
    # a float store is kept as is (older callers, tests)
    assert encode_fused(p, np.float16).dtype == np.float16
    # passes fused into a byte store stay within a step of the float running mean
    rng = np.random.default_rng(0)
    n, c, passes = 400, NUM_CLASSES, 12
    byte_store, float_store = np.zeros((n, c), np.uint8), np.zeros((n, c), np.float32)
    counts = [np.zeros(n, np.uint16), np.zeros(n, np.uint16)]
    rows = np.arange(n)
    truth = rng.integers(0, c, n)
    for _ in range(passes):
        logits = rng.normal(0, 1.5, (n, c))
        logits[rows, truth] += rng.uniform(0, 3, n)       # a class the passes lean to
        prob = np.exp(logits) / np.exp(logits).sum(1, keepdims=True)
        fuse(byte_store, counts[0], rows, prob.astype(np.float32), 8)
        fuse(float_store, counts[1], rows, prob.astype(np.float32), 8)
    assert (counts[0] == passes).all()
    err = np.abs(decode_fused(byte_store) - float_store)
    assert err.max() < 4.0 / 255
    # the label (argmax) changes only where two classes are within a few steps
    top2 = np.sort(float_store, axis=1)[:, -2:]
    clear = top2[:, 1] - top2[:, 0] > 8.0 / 255
    assert clear.mean() > 0.5
    assert (decode_fused(byte_store)[clear].argmax(1) == float_store[clear].argmax(1)).all()
