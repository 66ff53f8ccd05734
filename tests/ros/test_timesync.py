"""Approximate-time sync, pose interpolation and per-topic stamp resets (no DDS)."""

import math

import numpy as np
import pytest

from goal_core.extrinsics import base_to_optical, rpy_to_matrix
from goal_core.geometry import Pose2D, R_BODY_OPTICAL, quaternion_to_yaw, yaw_to_quaternion
from goal_core.timesync import ApproximateSync, PoseBuffer, StampWatch, interpolate_pose

MS = 1_000_000


def test_30hz_camera_with_offset_depth_matches_every_frame():
    s = ApproximateSync(('rgb', 'depth', 'info'), slop_ns=10 * MS, queue_size=5)
    out = []
    for k in range(30):
        t = k * 33 * MS
        # arrival order varies; depth is stamped 3 ms after the colour
        for slot, dt in (('depth', 3 * MS), ('rgb', 0), ('info', 0))[::(1 if k % 2 else -1)]:
            m = s.add(slot, t + dt, (slot, k))
            if m is not None:
                out.append(m)
    assert [m.values[0][1] for m in out] == list(range(30))
    assert all(m.values[1] == ('depth', m.values[0][1]) for m in out)
    assert all(m.spread_ns == 3 * MS for m in out)
    assert s.counts.matched == 30 and s.counts.unmatched == 0


def test_unmatched_late_and_duplicates_are_counted():
    s = ApproximateSync(('a', 'b'), slop_ns=5 * MS, queue_size=2)
    assert s.add('a', 0, 'a0') is None
    assert s.add('a', 100 * MS, 'a1') is None
    assert s.add('a', 200 * MS, 'a2') is None        # a0 pushed out: unmatched
    assert s.counts.unmatched == 1
    m = s.add('b', 201 * MS, 'b2')
    assert m.values == ('a2', 'b2')
    assert s.counts.unmatched == 2                   # a1 older than the match: dropped
    assert s.add('b', 150 * MS, 'late') is None and s.counts.late == 1
    assert s.add('a', 200 * MS, 'again') is None and s.counts.duplicates == 1
    assert s.add('b', 260 * MS, 'b3') is None        # no partner within slop
    assert s.add('a', 300 * MS, 'a3') is None        # 40 ms apart: still none
    s.reset()
    assert s.add('a', 0, 'x') is None and s.add('b', 1 * MS, 'y').values == ('x', 'y')


def test_exact_slop_zero_behaves_like_exact_sync():
    s = ApproximateSync(('a', 'b'), slop_ns=0)
    assert s.add('a', 10, 1) is None
    assert s.add('b', 11, 2) is None
    assert s.add('b', 10, 3).values == (1, 3)


def _pose(x, y, yaw):
    return Pose2D(x, y, yaw).matrix()


def test_pose_buffer_interpolates_holds_waits_and_refuses():
    b = PoseBuffer(max_age_ns=30 * MS)
    b.add(0, _pose(0, 0, 0))
    b.add(20 * MS, _pose(1.0, 0, math.pi / 2))
    look = b.lookup(5 * MS)
    assert look.status == 'interpolated'
    assert look.matrix[0, 3] == pytest.approx(0.25)
    assert math.atan2(look.matrix[1, 0], look.matrix[0, 0]) == pytest.approx(math.pi / 8)
    assert b.lookup(20 * MS).status == 'exact'
    assert b.lookup(45 * MS).status == 'held'
    assert b.lookup(60 * MS).status == 'waiting' and not b.lookup(60 * MS).ok
    assert b.lookup(-40 * MS).status == 'too_old'
    b.add(200 * MS, _pose(2, 0, 0))                   # a 180 ms gap: not interpolated across
    assert b.lookup(110 * MS).status == 'too_old'
    assert b.lookup(185 * MS).status == 'held'


def test_interpolation_takes_the_short_way_round():
    m = interpolate_pose(_pose(0, 0, math.radians(170)), _pose(0, 0, math.radians(-170)), 0.5)
    assert abs(abs(math.degrees(math.atan2(m[1, 0], m[0, 0]))) - 180) < 1e-6


def test_stamp_watch_resets_only_on_a_topics_own_jump():
    w = StampWatch()
    # odometry newer than every image: never a reset
    for k in range(50):
        assert not w.jumped_back('odom', 1000 + k * 20)
        assert not w.jumped_back('rgb', 1000 + k * 33 - 40)
    assert w.jumped_back('rgb', 5)                    # a new episode / bag loop
    assert not w.jumped_back('odom', 6)               # the other topics start over
    assert not w.jumped_back('rgb', 5)                # an equal stamp is a re-publication
    assert w.jumps == 1


def test_camera_mount_six_dof():
    t = base_to_optical((0.12, -0.03, 0.25), (0.0, 0.0, 90.0))
    assert np.allclose(t[:3, 3], (0.12, -0.03, 0.25))
    assert np.allclose(t[:3, 2], (0, 1, 0))           # optical z looks along base +y (yaw 90)
    down = base_to_optical((0, 0, 1), (0, 30, 0))
    assert down[2, 2] == pytest.approx(-0.5)           # pitch > 0 looks down
    assert np.allclose(rpy_to_matrix(0, 0, 0) @ R_BODY_OPTICAL, base_to_optical(
        (0, 0, 0), (0, 0, 0))[:3, :3])
    with pytest.raises(ValueError):
        base_to_optical((0, 0), (0, 0, 0))


def test_quaternion_to_yaw_normalises():
    q = [1.01 * v for v in yaw_to_quaternion(math.pi / 2)]
    assert math.degrees(quaternion_to_yaw(*q)) == pytest.approx(90.0)
