"""Observation -> map: ground-truth-label projection and 2-D visibility, known answers."""

import math

import numpy as np

from goal_core.agent.detection import DetectionConfig
from goal_core.agent.label_mapper import LabelMapper
from goal_core.agent.observation import Observation
from goal_core.eval.visibility import VisibilityConfig, visible_evidence
from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.maps import MapGeometry, SemanticMap


def test_label_projection_puts_a_wall_and_a_chair_where_they_are():
    k = CameraIntrinsics.from_hfov(16, 12, 79.0)
    geo = MapGeometry(100, 100, (-2.5, -2.5), 0.05)
    mapper = LabelMapper(k, detection=DetectionConfig(min_points_per_cell=1))
    mapper.reset(geo)
    depth = np.full((12, 16), 2.0, np.float32)
    labels = np.full((12, 16), 21, np.int16)      # wall
    labels[9:, :] = 0                             # chair in the lower rows
    labels[0, :] = -1                             # nothing hit
    pose = Pose2D(0.0, 0.0, 0.0)                  # looking along +x
    obs = Observation(pose, depth_m=depth, labels=labels,
                      T_map_optical=camera_pose_from_base(pose, 0.88))
    sem = mapper.update(obs).semantic
    rows, cols = np.nonzero(sem.obstacle > 0.5)
    xs, ys = geo.cell_to_world(rows, cols)
    assert np.allclose(xs, 2.0, atol=0.05)        # the wall plane, 2 m ahead
    half_width = 2.0 * math.tan(math.radians(79.0 / 2))
    assert ys.min() >= -half_width - 0.05 and ys.max() <= half_width + 0.05
    chair = sem.category('chair') > 0.5
    assert chair.any() and np.allclose(geo.cell_to_world(*np.nonzero(chair))[0], 2.0, atol=0.05)
    assert not (sem.free > 0.5).any()             # no floor label: no free space


def test_visibility_stops_at_walls_and_sees_over_low_furniture():
    geo = MapGeometry(40, 80, (0.0, 0.0), 0.05)
    truth = SemanticMap.empty(geo)
    truth.data[0] = 1.0
    truth.data[1, :, 60] = 1.0                    # a tall wall at x = 3.0 m
    truth.data[0, :, 60] = 0.0
    truth.data[1, 18:22, 40] = 1.0                # a low box at x = 2.0 m
    heights = np.zeros(geo.shape, np.float32)
    heights[:, 60] = 2.5
    heights[18:22, 40] = 0.4
    pose = Pose2D(0.5, 1.0, 0.0)
    seen = visible_evidence(truth, pose, VisibilityConfig(floor_min_m=0.5), heights_m=heights)
    known = seen.known_mask()
    assert known[20, 50] and known[20, 60]        # behind the low box, and the wall itself
    assert not known[20, 65]                      # behind the wall
    assert not known[20, 12]                      # floor in the blind zone
    assert not known[38, 11]                      # outside the field of view (beside)
