"""Incremental clouds: the per-frame updates rebuild exactly the mapper's cloud."""

import numpy as np
import pytest

from foreign_bag import CAMERA_RPY_DEG, CAMERA_XYZ, BagSpec, base_pose, intrinsics, render
from goal_core.extrinsics import base_to_optical
from goal_core.geometry import CameraIntrinsics, Pose2D
from goal_core.perception.config import MappingConfig
from goal_ros import core
from goal_ros.cloud_store import CloudStore


SPEC = BagSpec(width=80, height=60)


def _walk(mapper, n_frames: int, labels=None):
    """Integrate the first ``n_frames`` frames (0.25 s apart) of the foreign bag's walk into
    ``mapper``, yielding each frame's index once it is in; ``labels(k, depth)`` gives a
    frame's per-pixel labels."""
    intr = CameraIntrinsics(SPEC.width, SPEC.height, *intrinsics(SPEC))
    for k in range(n_frames):
        t = k * 0.25
        rgb, depth = render(t, SPEC)
        pose = Pose2D(*base_pose(t, SPEC)).matrix() @ base_to_optical(CAMERA_XYZ,
                                                                      CAMERA_RPY_DEG)
        lab = None if labels is None else labels(k, depth)
        assert not mapper.integrate(rgb, depth, intr, pose, labels=lab).skipped
        yield k


def test_updates_rebuild_the_mappers_cloud():
    mapper = core.make_mapper(MappingConfig(pixel_stride=1))
    store = CloudStore(0.05)
    sizes = []
    for _ in _walk(mapper, 12):
        points, colors = mapper.cloud()
        rows = core.changed_voxels(mapper)
        sizes.append((len(rows), len(points)))
        store.update(points[rows], colors[rows])
    points, colors = mapper.cloud()
    order = np.lexsort(points.T)
    mine = np.lexsort(store.points.T)
    np.testing.assert_allclose(store.points[mine], points[order], atol=1e-6)
    assert (store.colors[mine] == colors[order]).all()
    assert sizes[-1][0] < 0.5 * sizes[-1][1]          # an update is a fraction of the cloud


def test_update_rows_equal_the_rows_of_the_whole_cloud():
    """mapping_node builds an update from the changed rows only (core.cloud_rows): the same
    points, colours and labels as indexing the whole cloud."""
    mapper = core.make_mapper(MappingConfig(pixel_stride=1, n_label_classes=5))
    partial = 0
    for _ in _walk(mapper, 6, lambda k, depth: (np.arange(depth.size).reshape(depth.shape)
                                                + k) % 5):
        rows = core.changed_voxels(mapper)
        points, colors = mapper.cloud()
        p, c = core.cloud_rows(mapper, rows)
        assert len(rows) > 0
        partial += len(rows) < len(points)
        assert p.dtype == points.dtype and np.array_equal(p, points[rows])
        assert np.array_equal(c, colors[rows])
        assert np.array_equal(core.cloud_labels(mapper, rows), core.cloud_labels(mapper)[rows])
    assert partial >= 4                               # later frames change part of the cloud
    empty = core.cloud_rows(mapper, np.zeros(0, np.int64))
    assert empty[0].shape == (0, 3) and empty[1].shape == (0, 3)


def test_store_keeps_the_xy_extent_of_what_it_holds():
    from goal_core.perception.projection import xy_extent
    store = CloudStore(0.05)
    assert store.xy_extent() is None
    rng = np.random.default_rng(3)
    a = rng.uniform(-2, 3, (500, 3)).astype(np.float32)
    store.update(a)
    lo, hi = store.xy_extent()
    np.testing.assert_array_equal(lo, xy_extent(a)[0])
    np.testing.assert_array_equal(hi, xy_extent(a)[1])
    b = np.array([[7.5, -4.25, 0.3], [0.0, 0.0, 0.0]], np.float32)
    store.update(b)
    lo, hi = store.xy_extent()
    assert hi[0] == 7.5 and lo[1] == -4.25 and lo[0] == xy_extent(a)[0][0]
    # a whole cloud names every row: the extent becomes exactly its own
    gen = store.generation
    store.replace(a[:10])
    np.testing.assert_array_equal(store.xy_extent()[0], xy_extent(a[:10])[0])
    assert store.generation == gen + 1                 # rows were dropped: rebuilt
    store.clear()
    assert store.xy_extent() is None and store.generation == gen + 2


def _by_height():
    from goal_core.perception.segmenter import Segmentation

    class ByHeight:
        def segment(self, points, colors):
            lab = np.where(points[:, 2] > 0.3, 0, 1).astype(np.int16)
            return Segmentation(lab, np.full(len(points), 0.9, np.float32))
    return ByHeight()


def test_row_segmenter_labels_the_rows_as_a_segmenter_with_its_own_voxel_map_does():
    """Store rows + RowSegmenter give exactly the labels IncrementalSegmenter (its own hash
    map of the same voxels) gives, message for message and pass for pass."""
    from goal_core.perception.incremental import (IncrementalConfig, IncrementalSegmenter,
                                                  RowSegmenter)
    cfg = IncrementalConfig(cell_m=0.5, context_m=0.5, min_new_voxels=1,
                            max_context_voxels=900)
    own = IncrementalSegmenter(_by_height(), cfg)
    rows = RowSegmenter(_by_height(), cfg)
    store = CloudStore(0.05)
    rng = np.random.default_rng(5)
    cells = rng.permutation(40 * 20 * 20)[:3000]            # distinct 5 cm voxels
    ijk = np.stack(np.unravel_index(cells, (40, 20, 20)), 1)
    pts = ((ijk + 0.5) * 0.05).astype(np.float32)
    cols = rng.integers(0, 255, (len(pts), 3)).astype(np.uint8)
    for k, part in enumerate(np.array_split(np.arange(len(pts)), 10)):
        ch = store.update(pts[part], cols[part], stamp_ns=k + 1)
        own.observe(ch.points, ch.colors)
        rows.observe(ch.n_rows)
        a = own.run_pass()
        b = rows.run_pass(lambda: (store.points, store.colors))
        assert (a is None) == (b is None)
        if a is not None:
            assert (a.n_context, a.n_updated, a.n_dirty_left) == \
                (b.n_context, b.n_updated, b.n_dirty_left)
        want_l, want_c = own.lookup(store.points)
        got_l, got_c = rows.labels_of()
        np.testing.assert_array_equal(got_l, want_l)
        np.testing.assert_array_equal(got_c, want_c)
    assert (got_l == 0).any() and (got_l == 1).any() and (got_l == -1).any()


def test_row_segmenter_labels_follow_their_voxels_through_a_rebuild():
    from goal_core.perception.incremental import IncrementalConfig, RowSegmenter
    seg = RowSegmenter(_by_height(), IncrementalConfig(cell_m=0.5, context_m=0.5,
                                                       min_new_voxels=1))
    store = CloudStore(0.05)
    rng = np.random.default_rng(3)
    pts = rng.uniform([0, 0, 0], [2, 2, 1], (400, 3)).astype(np.float32)
    ch = store.update(pts, np.zeros((400, 3), np.uint8), stamp_ns=1)
    seg.observe(ch.n_rows)
    seg.run_pass(lambda: (store.points, store.colors), force=True)
    before = dict(zip(map(tuple, store.keys[:, None].tolist()), seg.labels_of()[0]))
    assert ch.rebuilt_from is None
    # a whole cloud that lacks half the voxels and brings new ones: a rebuild
    kept = store.points[::2]
    fresh = rng.uniform([3, 0, 0], [4, 1, 1], (50, 3)).astype(np.float32)
    ch = store.replace(np.r_[fresh[:25], kept, fresh[25:]], None, None, stamp_ns=2)
    assert ch.rebuilt_from is not None and len(ch.rebuilt_from) == ch.n_rows == len(store)
    version, generation = seg.label_version, seg.generation
    seg.remap(ch.rebuilt_from)
    seg.observe(ch.n_rows)
    assert seg.generation == generation + 1 and seg.relabelled_since(version) is None
    labels, conf = seg.labels_of()
    old = ch.rebuilt_from >= 0
    assert old.sum() == len(kept) and (labels[~old] == -1).all() and (conf[~old] == 0).all()
    np.testing.assert_array_equal(labels[old], [before[(k,)] for k in store.keys[old]])
    seg.run_pass(lambda: (store.points, store.colors), force=True)   # the new ones only
    assert (seg.labels_of()[0] >= 0).all()
    with pytest.raises(ValueError, match='only appended'):
        seg.observe(len(store) - 1)


def test_a_pass_whose_rows_moved_during_the_network_is_dropped():
    from goal_core.perception.incremental import IncrementalConfig, RowSegmenter
    store = CloudStore(0.05)
    pts = np.random.default_rng(1).uniform(0, 1, (200, 3)).astype(np.float32)
    store.update(pts, stamp_ns=1)

    class RemapsMeanwhile:
        def segment(self, points, colors):
            seg.remap(np.arange(len(store)))         # the executor rebuilt the store
            return _by_height().segment(points, colors)

    seg = RowSegmenter(RemapsMeanwhile(), IncrementalConfig(min_new_voxels=1))
    seg.observe(len(store))
    stats = seg.run_pass(lambda: (store.points, store.colors), force=True)
    assert stats.n_context > 0 and stats.n_updated == 0
    assert (seg.labels_of()[0] == -1).all() and seg.n_passes == 0


def test_row_labels_read_only_new_and_relabelled_rows_and_match_a_full_read():
    """RowLabels gives what RowSegmenter.labels_of of every row gives, after updates,
    passes, a reset and a remap, while reading only the added rows and the rows a pass
    relabelled."""
    from goal_core.perception.incremental import IncrementalConfig, RowSegmenter
    from goal_ros.cloud_store import RowLabels
    seg = RowSegmenter(_by_height(), IncrementalConfig(cell_m=0.5, context_m=0.5,
                                                       min_new_voxels=1))
    store, cache = CloudStore(0.05), RowLabels()
    rng = np.random.default_rng(5)
    fused = 0
    for k in range(8):
        pts = rng.uniform([k, 0, 0], [k + 1, 1, 1], (300, 3)).astype(np.float32)
        ch = store.update(pts, np.zeros((300, 3), np.uint8), stamp_ns=k + 1)
        seg.observe(ch.n_rows)
        if k % 3 == 2:
            fused += seg.run_pass(lambda: (store.points, store.colors), force=True).n_updated
        labels, conf = cache.get(seg, len(store))
        want_l, want_c = seg.labels_of()
        np.testing.assert_array_equal(labels, want_l)
        np.testing.assert_array_equal(conf, want_c)
    assert (labels >= 0).any() and (labels == -1).any()  # passes labelled part of it
    assert cache.full_lookups == 1                       # the first call only
    # every row once as it was added, plus the rows of the three passes' windows
    assert cache.rows_looked_up <= len(store) + fused < 3 * len(store)
    seg.remap(np.arange(len(store))[::-1])   # a change not named per row: every row again
    labels, _ = cache.get(seg, len(store))
    assert cache.full_lookups == 2
    np.testing.assert_array_equal(labels, seg.labels_of()[0])
    seg.reset()
    labels, _ = cache.get(seg, 0)
    assert cache.full_lookups == 3 and len(labels) == 0


def test_rows_written_since_names_the_rows_of_each_message_until_a_rebuild():
    store = CloudStore(0.05)
    v0 = store.version
    a = np.array([[0.01, 0.01, 0.0], [0.11, 0.01, 0.0], [0.21, 0.01, 0.0]], np.float32)
    store.update(a)
    v1 = store.version
    assert sorted(store.rows_written_since(v0)) == [0, 1, 2]
    assert store.rows_written_since(v1).size == 0                # nothing since
    store.update(np.array([[0.22, 0.02, 0.0], [0.31, 0.01, 0.0]], np.float32))  # row 2, new 3
    assert sorted(store.rows_written_since(v1)) == [2, 3]
    assert sorted(store.rows_written_since(v0)) == [0, 1, 2, 2, 3]
    v2 = store.version
    store.replace(store.points, store.colors)                    # in place: every row written
    assert sorted(store.rows_written_since(v2)) == [0, 1, 2, 3]
    v3 = store.version
    store.replace(store.points[:2], store.colors[:2])            # fewer voxels: a rebuild
    assert store.rows_written_since(v3) is None and store.rows_written_since(v0) is None
    v4 = store.version
    store.clear()
    assert store.rows_written_since(v4) is None
    v5 = store.version
    for k in range(CloudStore.LOG_MESSAGES + 1):                 # older than the log holds
        store.update(a + [k, 0, 0])
    assert store.rows_written_since(v5) is None
    assert len(store.rows_written_since(store.version - 1)) == 3
    assert store.rows_written_since(store.version + 1) is None


def test_row_labels_name_the_rows_they_changed():
    from goal_core.perception.incremental import IncrementalConfig, RowSegmenter
    from goal_core.perception.segmenter import Segmentation
    from goal_ros.cloud_store import RowLabels

    class Up:
        def segment(self, points, colors):
            return Segmentation(np.zeros(len(points), np.int16),
                                np.full(len(points), 0.9, np.float32))

    seg = RowSegmenter(Up(), IncrementalConfig(cell_m=0.5, context_m=0.0, min_new_voxels=1))
    store, cache = CloudStore(0.05), RowLabels()
    rows_of = lambda: (store.points, store.colors)   # noqa: E731
    rng = np.random.default_rng(2)
    pts = rng.uniform([0, 0, 0], [1, 1, 1], (50, 3)).astype(np.float32)
    seg.observe(store.update(pts, np.zeros((50, 3), np.uint8), stamp_ns=1).n_rows)
    seg.run_pass(rows_of, force=True)
    cache.get(seg, len(store))
    assert cache.changed_rows is None                            # the first call: every row
    far = rng.uniform([5, 0, 0], [6, 1, 1], (30, 3)).astype(np.float32)
    seg.observe(store.update(far, np.zeros((30, 3), np.uint8), stamp_ns=2).n_rows)
    m = len(cache.labels)
    cache.get(seg, len(store))
    np.testing.assert_array_equal(np.sort(cache.changed_rows), np.arange(m, len(store)))
    seg.run_pass(rows_of, force=True)                            # labels the far voxels
    labels, _ = cache.get(seg, len(store))
    assert (labels == 0).all()
    assert set(cache.changed_rows) == set(range(m, len(store)))  # only they were relabelled
    cache.get(seg, len(store))
    assert cache.changed_rows.size == 0


def test_a_whole_cloud_merges_in_place_in_the_mappers_order_or_any_other():
    """A whole cloud from mapping_node lists the voxels in the order the store appended them
    (the store matches that prefix without hashing); a shuffled one gives the same rows."""
    import copy
    from goal_ros.cloud_store import voxel_keys
    mapper = core.make_mapper(MappingConfig(pixel_stride=1))
    store = CloudStore(0.05)
    for k in _walk(mapper, 8):
        rows = core.changed_voxels(mapper)
        points, colors = mapper.cloud()
        store.update(points[rows], colors[rows], stamp_ns=k + 1)
    points, colors = mapper.cloud()
    assert np.array_equal(voxel_keys(points, 0.05), store.keys)     # the same order
    extra = np.array([[9.0, 9.0, 0.5]], np.float32)                   # and one new voxel
    whole_pts = np.concatenate([points, extra])
    whole_cols = np.concatenate([colors, [[1, 2, 3]]]).astype(np.uint8)
    perm = np.random.default_rng(0).permutation(len(whole_pts))
    results = []
    for order in (np.arange(len(whole_pts)), perm):
        s = copy.deepcopy(store)
        ch = s.replace(whole_pts[order], whole_cols[order], stamp_ns=100)
        assert ch.rebuilt_from is None and len(ch.points) == 1 and ch.n_rows == len(store) + 1
        results.append(s)
    a, b = results
    assert np.array_equal(a.points, b.points) and np.array_equal(a.colors, b.colors)
    assert np.array_equal(a.sightings, b.sightings)
    assert np.array_equal(a.points[:len(store)], store.points)
    assert np.allclose(a.points[-1], extra[0])
