"""SemanticMapper facade and the per-frame baseline's corruption."""

import numpy as np
import pytest

from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.perception.labels import FLOOR_LABEL, IGNORE_LABEL, WALL_LABEL
from goal_core.perception.perframe import CorruptionConfig, PerFrameLabeler, corrupt_labels
from goal_core.perception.segmenter import Segmentation
from goal_core.perception.semantic_mapper import SemanticMapper, SemanticMapperConfig

K = CameraIntrinsics.from_hfov(64, 48, 79.0)
T = camera_pose_from_base(Pose2D(0.0, 0.0, 0.0), 0.88)


def floor_and_box_frame():
    """Depth of a floor (0.88 m below the camera) and a 'chair' wall patch 2 m ahead."""
    v = np.arange(48)[:, None] * np.ones((1, 64))
    ray_y = (v - K.cy) / K.fy
    with np.errstate(divide='ignore'):
        depth = np.where(ray_y > 0.05, 0.88 / ray_y, np.inf)
    labels = np.full((48, 64), FLOOR_LABEL, np.int16)
    box = (np.arange(48)[:, None] >= 18) & (np.arange(48)[:, None] < 30) & \
        (np.arange(64)[None] >= 24) & (np.arange(64)[None] < 40)
    depth = np.where(box | (depth > 2.0), 2.0, depth).astype(np.float32)
    labels[box] = 0
    labels[~box & (depth >= 2.0)] = WALL_LABEL
    return depth, labels


class FakeSegmenter:
    """Labels points with z in 0.25..1.2 m 'chair', the rest floor (confidence 0.9)."""

    def __init__(self):
        self.calls = 0

    def segment(self, points, colors):
        self.calls += 1
        lab = np.where((points[:, 2] > 0.25) & (points[:, 2] < 1.2), 0, FLOOR_LABEL)
        return Segmentation(lab.astype(np.int16), np.full(len(points), 0.9, np.float32))


def test_semantic_mapper_segments_every_k_frames_and_projects():
    depth, _ = floor_and_box_frame()
    seg = FakeSegmenter()
    m = SemanticMapper(seg, SemanticMapperConfig(segment_every=2))
    for _ in range(3):
        m.integrate(None, depth, K, T)
    assert seg.calls == 1
    out = m.semantic_map()
    chair = out.semantic.category('chair') > 0
    assert chair.any()
    xs, ys = out.semantic.geometry.cell_to_world(*np.nonzero(chair))
    assert np.all(np.abs(xs - 2.0) < 0.1)          # the patch is 2 m ahead along +x
    assert (out.semantic.free > 0).any() and out.explored.sum() >= (out.semantic.free > 0).sum()
    g1 = out.semantic.geometry
    m.integrate(None, depth, K, camera_pose_from_base(Pose2D(0.3, 0.8, 0.0), 0.88))
    g2 = m.semantic_map().semantic.geometry
    assert g2.extent_m[3] > g1.extent_m[3]             # the map grew to the new view


def test_frame_labels_vote_and_window_mode():
    depth, labels = floor_and_box_frame()
    m = SemanticMapper(None, SemanticMapperConfig(map_mode='window', window_size_m=8.0))
    m.integrate(None, depth, K, T, labels=labels)
    out = m.semantic_map()
    assert out.semantic.geometry.shape == (160, 160)
    assert (out.semantic.category('chair') > 0).sum() > 3


def test_corruption_rates():
    rng = np.random.default_rng(0)
    labels = np.repeat(np.arange(21, dtype=np.int16), 40).reshape(21, 40).repeat(4, axis=0)
    inst = np.repeat(np.arange(21), 160).reshape(84, 40)
    clean = corrupt_labels(labels, inst, CorruptionConfig(0, 0, 0), rng)
    np.testing.assert_array_equal(clean, labels)
    flipped = corrupt_labels(labels, inst, CorruptionConfig(1.0, 0, 0), rng)
    assert (flipped != labels).all() and (flipped >= 0).all()
    dropped = corrupt_labels(labels, inst, CorruptionConfig(0, 1.0, 0), rng)
    assert (dropped == IGNORE_LABEL).all()
    eroded = corrupt_labels(labels, inst, CorruptionConfig(0, 0, 1), rng)
    assert (eroded[3] == IGNORE_LABEL).all() and (eroded[1] == labels[1]).all()
    structure = np.full((4, 4), WALL_LABEL, np.int16)
    assert (corrupt_labels(structure, None, CorruptionConfig(), rng) == IGNORE_LABEL).all()
    with pytest.raises(ValueError):
        CorruptionConfig(flip_rate=1.5)


def test_perframe_max_fusion_keeps_every_label_seen():
    depth, labels = floor_and_box_frame()
    pf = PerFrameLabeler(CorruptionConfig(0, 0, 0), fusion='max')
    pf.integrate(None, depth, K, T, labels)
    other = labels.copy()
    other[labels == 0] = 5                     # a second frame calls the chair a sofa
    pf.integrate(None, depth, K, T, other)
    sem = pf.semantic_map().semantic
    assert (sem.category('chair') > 0).any() and (sem.category('sofa') > 0).any()
    assert (sem.free > 0).sum() > 20            # unlabelled floor voxels still give free space
    vote = PerFrameLabeler(CorruptionConfig(0, 0, 0), fusion='vote')
    for lab in (labels, labels, other):
        vote.integrate(None, depth, K, T, lab)
    sem = vote.semantic_map().semantic
    assert (sem.category('chair') > 0).any() and not (sem.category('sofa') > 0).any()
