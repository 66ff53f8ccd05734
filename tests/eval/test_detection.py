"""The one detection rule (goal_core.agent.detection) on hand-made point sets."""

import numpy as np
import pytest

from goal_core.agent.detection import DetectionConfig, ObjectDetector, column_levels
from goal_core.eval.world import EpisodeWorld, detectable_truth
from goal_core.world.episodes import TargetDistances
from goal_core.world.maps import full_semantic_map
from goal_core.world.scene import ObjectInstance, Room, Scene


def points(n, row=3, col=4, cat=2, z0=0.10, dz=0.05):
    """``n`` points in one cell, one per 5 cm voxel from ``z0`` up."""
    return (np.full(n, cat), np.full(n, row), np.full(n, col), z0 + dz * np.arange(n))


def test_five_distinct_voxels_mark_a_cell_four_do_not():
    det = ObjectDetector(5, (10, 10))
    assert det.update(*points(4)).size == 0
    assert not det.detected[2, 3, 4]
    # The same four voxels again add nothing (points are de-duplicated into voxels) ...
    assert det.update(*points(4)).size == 0
    # ... a fifth voxel in a later frame completes the column (evidence accumulates).
    newly = det.update(*points(1, z0=0.40))
    assert det.detected[2, 3, 4] and newly.tolist() == [np.ravel_multi_index((2, 3, 4),
                                                                               (5, 10, 10))]
    assert det.detected.sum() == 1


@pytest.mark.parametrize('bottom, top, levels', [
    (0.46, 0.61, 4),      # a 15 cm cushion on a sofa: never 5 voxels in one column
    (0.56, 0.66, 3),      # clothes on a bed
    (0.72, 1.20, 4),      # a towel hung from 0.72 m: only 0.72-0.85 is in the band
    (0.01, 0.46, 10),     # a sofa
    (0.90, 1.50, 0),      # a wall picture, above the band
])
def test_column_levels_says_what_the_point_rule_can_ever_detect(bottom, top, levels):
    assert column_levels(bottom, top) == levels
    # The detector agrees: a dense column of points over the object's extent is detected
    # exactly when it spans min_points_per_cell (5) levels.
    det = ObjectDetector(5, (10, 10))
    z = np.arange(bottom, top + 1e-9, 0.01)
    det.update(np.full(z.size, 2), np.full(z.size, 3), np.full(z.size, 4), z)
    assert bool(det.detected[2, 3, 4]) == (levels >= 5)


def test_points_above_the_height_band_are_dropped():
    det = ObjectDetector(5, (10, 10))
    det.update(*points(10, z0=0.90))               # all above 0.85 m: a wall picture
    assert not det.detected.any()
    det.update(*points(10, z0=0.40))               # 0.40 .. 0.85: nine voxels in the band
    assert det.detected[2, 3, 4]


def test_learned_mode_needs_confidence_and_repeated_sightings():
    cfg = DetectionConfig(min_points_per_cell=1, min_confidence=0.7, min_sightings=2,
                          window_frames=3)
    det = ObjectDetector(5, (10, 10), cfg)
    cat, r, c, z = points(3)
    det.update(cat, r, c, z, confidence=np.full(3, 0.5))   # too unsure: ignored
    assert not det.detected.any()
    det.update(cat, r, c, z, confidence=np.full(3, 0.9))   # first sighting
    assert not det.detected.any()
    det.update(cat, r, c, z, confidence=np.full(3, 0.9))   # second within the window
    assert det.detected[2, 3, 4]


def test_bad_detection_settings_are_refused():
    with pytest.raises(ValueError, match='min_sightings'):
        DetectionConfig(min_sightings=3, window_frames=2)
    with pytest.raises(ValueError, match='max_object_height_m'):
        DetectionConfig(max_object_height_m=0.0)


def test_objects_entirely_above_the_band_are_not_detectable_in_gt2d():
    scene = Scene(4.0, 3.0, [Room(0, 'living', 0, 0, 4, 3)], [], [
        ObjectInstance(0, 'chair', (1.0, 1.0, 0.45), (0.5, 0.5, 0.9)),
        ObjectInstance(1, 'picture', (3.9, 1.5, 1.6), (0.05, 0.8, 0.6))])   # bottom 1.3 m
    gt = full_semantic_map(scene)
    obs = detectable_truth(scene, gt)
    assert obs.category('chair').sum() == gt.semantic.category('chair').sum() > 0
    assert gt.semantic.category('picture').sum() > 0 and obs.category('picture').sum() == 0
    assert np.array_equal(obs.obstacle, gt.semantic.obstacle)
    world = EpisodeWorld('x', scene, gt, TargetDistances(gt))
    assert world.observable.category('picture').sum() == 0
