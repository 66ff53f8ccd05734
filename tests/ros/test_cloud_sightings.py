"""CloudStore sightings: the frames a voxel was observed in, counted once per stamp."""

import numpy as np
import pytest

from goal_ros.cloud_store import CloudStore


def pts(*xs):
    return np.array([[x, 0.02, 0.3] for x in xs], np.float32)


def sightings(store, x):
    k = np.flatnonzero(np.abs(store.points[:, 0] - x) < 0.025)
    return int(store.sightings[k[0]]) if k.size else None


def test_updates_count_frames_and_copies_count_nothing():
    s = CloudStore(0.05)
    for stamp in (10, 20, 30):
        s.update(pts(0.02, 1.02), stamp_ns=stamp)
    s.update(pts(0.02), stamp_ns=30)                  # a copy of frame 30
    s.update(pts(1.02), stamp_ns=25)                  # older than its last sighting: no count
    assert sightings(s, 0.02) == 3 and sightings(s, 1.02) == 3


def test_whole_clouds_count_only_what_changed_and_keep_earlier_sightings():
    s = CloudStore(0.05)
    s.update(pts(0.02, 1.02), stamp_ns=10)
    s.update(pts(0.02, 1.02), stamp_ns=20)
    # the whole cloud of frame 20 repeats what its update said: nothing new
    ch = s.replace(pts(0.02, 1.02, 2.02), stamp_ns=20)
    assert sightings(s, 0.02) == 2 and sightings(s, 2.02) == 1   # 2.02's update was lost
    assert len(ch.points) == 1 and ch.n_sighted == 1
    # a whole cloud where one voxel moved (re-observed) and one vanished
    moved = pts(0.02, 2.02)
    moved[0, 0] = 0.03
    ch = s.replace(moved, stamp_ns=30)
    assert sightings(s, 0.03) == 3 and sightings(s, 2.02) == 1 and sightings(s, 1.02) is None
    assert len(ch.points) == 1 and len(s) == 2


def test_an_update_replayed_after_an_older_whole_cloud_is_not_counted_twice():
    s = CloudStore(0.05)
    s.update(pts(0.02), stamp_ns=10)
    newer = pts(0.02)
    newer[0, 0] = 0.04
    s.update(newer, stamp_ns=20)                      # frame 20 overtook the cloud of 10
    s.replace(pts(0.02), stamp_ns=10)                 # ... which arrives now
    s.update(newer, stamp_ns=20)                      # the node re-applies frame 20
    assert sightings(s, 0.04) == 2 and s.snapshot().sightings.tolist() == [2]


def test_bad_sighting_mode_is_refused():
    with pytest.raises(ValueError, match='sighted'):
        CloudStore().update(pts(0.0), sighted='sometimes')


def test_a_whole_cloud_is_merged_in_place_or_rebuilt_with_the_same_result():
    """A whole cloud naming every stored voxel once is merged in place (rows kept); one with
    a repeated cell, or without a stored voxel, rebuilds the store: last copy wins."""
    s = CloudStore(0.05)
    s.update(pts(0.02, 1.02), stamp_ns=10)
    rows_before = s.keys.copy()
    ch = s.replace(pts(1.02, 0.02, 2.02), stamp_ns=20)      # another order, one new voxel
    assert s.keys[:2].tolist() == rows_before.tolist() and len(s) == 3
    assert len(ch.points) == 1 and sightings(s, 2.02) == 1 and sightings(s, 0.02) == 1
    dup = pts(0.02, 1.02, 2.02, 0.03)                         # 0.03 repeats 0.02's cell
    s.replace(dup, stamp_ns=30)
    cell = np.flatnonzero(s.points[:, 0] < 0.05)
    assert len(s) == 3 and s.points[cell, 0].tolist() == [np.float32(0.03)]
    assert s.sightings[cell].tolist() == [2]                  # sighted at 10 and (moved) 30
    s.replace(pts(2.02), stamp_ns=40)                         # the others vanished
    assert len(s) == 1 and sightings(s, 2.02) == 1
