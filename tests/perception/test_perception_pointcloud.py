"""Back-projection and voxel accumulation against known answers."""

import logging

import numpy as np
import pytest

from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.perception.config import MappingConfig
from goal_core.perception.pointcloud import (PerceptionInputError, PointCloudMapper, backproject,
                                             depth_to_metres)
from goal_core.perception.voxel_map import VoxelHashMap, pack_keys, unpack_keys

K = CameraIntrinsics.from_hfov(64, 48, 79.0)


def plane(depth_m=2.0, shape=(48, 64)):
    return np.full(shape, depth_m, np.float32)


def test_plane_at_known_depth_backprojects_to_that_plane():
    b = backproject(plane(2.0), K, np.eye(4))
    assert len(b.points) == 64 * 48
    np.testing.assert_allclose(b.points[:, 2], 2.0, atol=1e-6)
    # the centre pixel ray is the optical axis; the corner pixel sits at (u-cx)/fx * z
    x_expected = (0 - K.cx) / K.fx * 2.0
    assert b.points[:, 0].min() == pytest.approx(x_expected, abs=1e-5)
    y_expected = (47 - K.cy) / K.fy * 2.0   # y is down: bottom row has the largest y
    assert b.points[:, 1].max() == pytest.approx(y_expected, abs=1e-5)


def test_camera_on_robot_sees_floor_plane_at_z0():
    # a forward-looking camera at 0.88 m: a horizontal plane 0.88 m below it in the optical
    # frame (y = +0.88, pointing down) must land at map z = 0.
    T = camera_pose_from_base(Pose2D(1.0, 2.0, 0.3), 0.88)
    v = np.arange(48)[:, None] * np.ones((1, 64))
    ray_y = (v - K.cy) / K.fy
    with np.errstate(divide='ignore'):
        depth = np.where(ray_y > 0.05, 0.88 / ray_y, np.nan).astype(np.float32)
    b = backproject(depth, K, T, max_depth_m=50)
    assert len(b.points) > 100
    np.testing.assert_allclose(b.points[:, 2], 0.0, atol=1e-4)


def test_poses_move_points_exactly():
    rng = np.random.default_rng(0)
    depth = rng.uniform(1.0, 4.0, (48, 64)).astype(np.float32)
    T = camera_pose_from_base(Pose2D(3.0, -1.0, 1.1), 0.88)
    base = backproject(depth, K, np.eye(4))
    moved = backproject(depth, K, T)
    expected = base.points.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(moved.points, expected, atol=1e-5)


def test_invalid_depth_values_are_dropped():
    d = plane(2.0)
    d[0, :] = np.nan
    d[1, :] = np.inf
    d[2, :] = -np.inf
    d[3, :] = 0.0
    d[4, :] = 0.2     # below min range
    d[5, :] = 9.0     # beyond max range
    b = backproject(depth_to_metres(d, 'm'), K, np.eye(4), min_depth_m=0.5, max_depth_m=5.0)
    assert len(b.points) == 64 * 42
    assert np.isfinite(b.points).all()
    mm = np.full((48, 64), 1500, np.uint16)
    mm[:10] = 0
    b = backproject(depth_to_metres(mm, 'mm'), K, np.eye(4))
    assert len(b.points) == 64 * 38
    np.testing.assert_allclose(b.points[:, 2], 1.5, atol=1e-6)


def test_pixel_stride_downsamples():
    b = backproject(plane(), K, np.eye(4), pixel_stride=4)
    assert len(b.points) == 16 * 12


def test_frame_seen_twice_does_not_double_points():
    m = PointCloudMapper(MappingConfig(max_pose_jump_m=0, pixel_stride=1))
    rgb = np.full((48, 64, 3), 200, np.uint8)
    T = camera_pose_from_base(Pose2D(0, 0, 0), 0.88)
    r1 = m.integrate(rgb, plane(2.0), K, T)
    n1 = len(m)
    r2 = m.integrate(rgb, plane(2.0), K, T)
    assert r1.n_points_added == r2.n_points_added == 64 * 48
    assert r2.n_new_voxels == 0 and len(m) == n1 > 0
    pts, cols = m.cloud()
    assert pts.dtype == np.float32 and cols.dtype == np.uint8 and pts.shape == (n1, 3)
    assert (cols == 200).all()


def test_running_mean_colour():
    m = PointCloudMapper(MappingConfig())
    T = np.eye(4)
    m.integrate(np.full((48, 64, 3), 100, np.uint8), plane(), K, T)
    m.integrate(np.full((48, 64, 3), 200, np.uint8), plane(), K, T)
    _, cols = m.cloud()
    # every voxel was seen equally often in both frames -> mean 150
    assert np.all(np.abs(cols.astype(int) - 150) <= 1)


def test_voxel_keys_round_trip_and_hash_lookup():
    rng = np.random.default_rng(1)
    ijk = rng.integers(-(1 << 20), 1 << 20, (5000, 3))
    np.testing.assert_array_equal(unpack_keys(pack_keys(ijk)), ijk)
    vm = VoxelHashMap(0.05, 30000)
    pts = rng.uniform(-5, 5, (20000, 3))
    vm.merge(pts, np.zeros_like(pts), 0)
    uniq = np.unique(pack_keys(np.floor(pts / 0.05).astype(np.int64)))
    assert vm.n == len(uniq)
    rows = vm.lookup(uniq)
    assert (rows >= 0).all() and len(np.unique(rows)) == vm.n
    assert (vm.lookup(uniq + (1 << 62) - 7) == -1).all()


def test_max_voxels_cap_evicts_least_recently_seen():
    vm = VoxelHashMap(1.0, max_voxels=100, evict_fraction=0.1)
    old = np.stack([np.arange(60) + 0.5, np.zeros(60) + 0.5, np.zeros(60) + 0.5], 1)
    new = old + [0, 10, 0]
    vm.merge(old, np.zeros_like(old), 0)
    vm.merge(old[:20], np.zeros((20, 3)), 1)  # refresh the first 20
    stats = vm.merge(new, np.zeros_like(new), 2)
    assert vm.n <= 100 and stats.n_evicted > 0
    kept = unpack_keys(vm.keys[:vm.n])
    # the 60 new voxels and the 20 refreshed ones survive; stale ones went first
    assert ((kept[:, 1] == 10).sum()) == 60
    assert set(kept[kept[:, 1] == 0, 0]) <= set(range(20)) | set(range(60))
    assert set(range(20)) <= set(kept[kept[:, 1] == 0, 0])
    # the table still finds every stored voxel
    assert (vm.lookup(vm.keys[:vm.n]) == np.arange(vm.n)).all()


def test_frame_larger_than_cap_is_truncated_not_crashing():
    vm = VoxelHashMap(1.0, max_voxels=10)
    pts = np.stack([np.arange(50) + 0.5, np.zeros(50), np.zeros(50)], 1)
    vm.merge(pts, np.zeros_like(pts), 0, labels=None)
    assert vm.n == 10


def test_label_histogram_majority():
    m = PointCloudMapper(MappingConfig(n_label_classes=24))
    lab = np.full((48, 64), 3, np.int16)
    m.integrate(None, plane(), K, np.eye(4), labels=lab)
    m.integrate(None, plane(), K, np.eye(4), labels=lab)
    m.integrate(None, plane(), K, np.eye(4), labels=np.full((48, 64), 5, np.int16))
    assert (m.voxels.majority_labels() == 3).all()


# ------------------------------------------------------------------ bad input
def test_bad_intrinsics_raise():
    with pytest.raises(ValueError):
        CameraIntrinsics(64, 48, 0.0, 10.0, 32, 24)
    with pytest.raises(ValueError):
        CameraIntrinsics(64, 48, -5.0, 10.0, 32, 24)


def test_image_size_mismatch_raises_and_map_untouched():
    m = PointCloudMapper()
    with pytest.raises(PerceptionInputError, match='intrinsics'):
        m.integrate(None, plane(shape=(40, 64)), K, np.eye(4))
    with pytest.raises(PerceptionInputError, match='rgb shape'):
        m.integrate(np.zeros((10, 10, 3), np.uint8), plane(), K, np.eye(4))
    with pytest.raises(PerceptionInputError):
        m.integrate(None, plane().astype(np.uint16), K, np.eye(4), depth_unit='m')
    with pytest.raises(PerceptionInputError):
        m.integrate(None, plane(), K, np.eye(4), depth_unit='cm')
    assert len(m) == 0


def test_all_nan_depth_is_skipped(caplog):
    """The result says why; the library only logs it at debug (a robot facing a wall skips
    many frames in a row; the nodes report skips throttled)."""
    m = PointCloudMapper()
    with caplog.at_level(logging.WARNING):
        r = m.integrate(None, np.full((48, 64), np.nan, np.float32), K, np.eye(4))
    assert r.skipped and 'no valid depth' in r.skipped_reason and len(m) == 0
    assert caplog.text == ''
    with caplog.at_level(logging.DEBUG, logger='goal_core.perception.pointcloud'):
        m.integrate(None, np.full((48, 64), np.nan, np.float32), K, np.eye(4))
    assert 'no valid depth' in caplog.text


def test_non_finite_pose_is_skipped():
    m = PointCloudMapper()
    T = np.eye(4)
    T[0, 3] = np.nan
    r = m.integrate(None, plane(), K, T)
    assert r.skipped and 'non-finite' in r.skipped_reason and len(m) == 0
    S = np.eye(4)
    S[:3, :3] *= 2
    assert 'orthonormal' in m.integrate(None, plane(), K, S).skipped_reason


def test_pose_jump_is_skipped_then_accepted_when_consistent():
    m = PointCloudMapper(MappingConfig(max_pose_jump_m=1.0, pose_jump_accept_after=3))
    assert not m.integrate(None, plane(), K, np.eye(4)).skipped
    n = len(m)
    far = np.eye(4)
    far[0, 3] = 5.0
    r = m.integrate(None, plane(), K, far)
    assert r.skipped and 'pose jump' in r.skipped_reason and len(m) == n
    assert m.integrate(None, plane(), K, far).skipped
    assert not m.integrate(None, plane(), K, far).skipped  # third consistent frame accepted
    assert len(m) > n


def test_far_away_pose_and_huge_depth_do_not_corrupt_the_map():
    m = PointCloudMapper(MappingConfig(max_pose_jump_m=0, max_pose_jump_deg=0))
    m.integrate(None, plane(), K, np.eye(4))
    before = m.cloud()[0].copy()
    far = np.eye(4)
    far[0, 3] = 1e9
    r = m.integrate(None, plane(), K, far)
    assert r.skipped and 'beyond' in r.skipped_reason
    huge = plane()
    huge[:] = 1e30
    assert m.integrate(None, huge, K, np.eye(4)).skipped
    np.testing.assert_array_equal(m.cloud()[0], before)
