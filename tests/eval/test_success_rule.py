"""The ObjectNav v2 success rule: near a view point AND the target in view."""

import math

import numpy as np

from goal_core.eval.success import SuccessConfig, judge_stop
from goal_core.geometry import Pose2D
from goal_core.world.episodes import TargetDistances
from goal_core.world.maps import full_semantic_map
from goal_core.world.scene import Door, ObjectInstance, Room, Scene


def corridor():
    """A 10 x 3 m room, a plant at x = 9.5 (footprint edge x = 9.3): view points reach
    x = 8.3, success extends 1 m further (geodesic) to x = 7.3."""
    scene = Scene(10.0, 3.0, [Room(0, 'living', 0, 0, 10, 3)], [],
                  [ObjectInstance(0, 'plant', (9.5, 1.5, 0.5), (0.4, 0.4, 1.0))])
    gt = full_semantic_map(scene)
    return gt, TargetDistances(gt)


def judge(gt, dist, pose, stop=True, cfg=SuccessConfig()):
    return judge_stop(dist, gt.semantic, gt.heights_m, 'plant', pose, stop, cfg)


def test_stop_near_a_view_point_facing_the_target_succeeds():
    gt, dist = corridor()
    check = judge(gt, dist, Pose2D(7.6, 1.5, 0.0))          # 0.7 m from a view point
    assert check.success and check.visible and 0.5 < check.distance_m < 0.9


def test_facing_away_or_too_far_or_no_stop_fails():
    gt, dist = corridor()
    away = judge(gt, dist, Pose2D(7.6, 1.5, math.pi))
    assert not away.success and not away.visible and away.distance_m < 1.0
    far = judge(gt, dist, Pose2D(6.8, 1.5, 0.0))             # 1.5 m from a view point
    assert far.visible and not far.success
    assert not judge(gt, dist, Pose2D(7.6, 1.5, 0.0), stop=False).success
    # Without the visibility clause facing away would count (the old rule).
    assert judge(gt, dist, Pose2D(7.6, 1.5, math.pi),
                 cfg=SuccessConfig(require_visible=False)).success


def test_a_target_behind_a_wall_is_not_in_view():
    rooms = [Room(0, 'a', 0, 0, 4, 3), Room(1, 'b', 4, 0, 8, 3)]
    scene = Scene(8.0, 3.0, rooms, [Door((0, 1), (4.0, 0.5), 0.9, 'y')],
                  [ObjectInstance(0, 'plant', (4.5, 2.5, 0.5), (0.4, 0.4, 1.0))])
    gt = full_semantic_map(scene)
    dist = TargetDistances(gt)
    # 0.75 m from the plant through the wall, facing it: close in a straight line, but the
    # wall hides it and the geodesic goes round through the door.
    check = judge_stop(dist, gt.semantic, gt.heights_m, 'plant', Pose2D(3.75, 2.5, 0.0), True)
    assert not check.visible and not check.success
    assert np.isfinite(check.distance_m) and check.distance_m > 1.0
