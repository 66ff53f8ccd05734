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
