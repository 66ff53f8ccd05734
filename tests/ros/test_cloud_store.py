"""Incremental clouds: the per-frame updates rebuild exactly the mapper's cloud."""

import numpy as np

from foreign_bag import CAMERA_RPY_DEG, CAMERA_XYZ, BagSpec, base_pose, intrinsics, render
from goal_core.extrinsics import base_to_optical
from goal_core.geometry import CameraIntrinsics, Pose2D
from goal_core.perception.config import MappingConfig
from goal_ros import core
from goal_ros.cloud_store import CloudStore


def test_updates_rebuild_the_mappers_cloud():
    spec = BagSpec(width=80, height=60)
    mapper = core.make_mapper(MappingConfig(pixel_stride=1))
    intr = CameraIntrinsics(spec.width, spec.height, *intrinsics(spec))
    store = CloudStore(0.05)
    sizes = []
    for k in range(12):
        t = k * 0.25
        rgb, depth = render(t, spec)
        pose = Pose2D(*base_pose(t, spec)).matrix() @ base_to_optical(CAMERA_XYZ,
                                                                      CAMERA_RPY_DEG)
        assert not mapper.integrate(rgb, depth, intr, pose).skipped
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
    spec = BagSpec(width=80, height=60)
    mapper = core.make_mapper(MappingConfig(pixel_stride=1, n_label_classes=5))
    intr = CameraIntrinsics(spec.width, spec.height, *intrinsics(spec))
    partial = 0
    for k in range(6):
        t = k * 0.25
        rgb, depth = render(t, spec)
        labels = (np.arange(depth.size).reshape(depth.shape) + k) % 5
        pose = Pose2D(*base_pose(t, spec)).matrix() @ base_to_optical(CAMERA_XYZ,
                                                                      CAMERA_RPY_DEG)
        assert not mapper.integrate(rgb, depth, intr, pose, labels=labels).skipped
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
