"""Discrete agent motion: exact turns and steps, collisions with walls and objects."""

import math

import numpy as np
import pytest

from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.geometry import Pose2D, camera_pose_from_base
from goal_core.world.mesh import WALL_LABEL_ID
from goal_core.world.motion import FootprintCollider, UnknownActionError, WorldSim
from goal_core.world.scene import Box, ObjectInstance

from world_render_scenes import box_room

R = AgentConfig().radius_m


def test_forward_steps_are_exact_and_accumulate_path_length():
    sim = WorldSim(box_room(6.0, 3.0))
    sim.reset(Pose2D(1.0, 1.5, 0.0))
    for k in range(1, 5):
        res = sim.step('move_forward')
        assert not res.collided and res.moved_m == pytest.approx(0.25)
        assert res.pose.x == pytest.approx(1.0 + 0.25 * k, abs=1e-12)
        assert res.pose.y == pytest.approx(1.5, abs=1e-12)
    assert sim.state.path_length_m == pytest.approx(1.0)
    assert sim.state.steps == 4 and sim.state.collisions == 0


def test_turns_are_exact():
    sim = WorldSim(box_room())
    sim.reset(Pose2D(1.0, 1.5, 0.25))
    for _ in range(3):
        sim.step('turn_left')
    assert sim.pose.yaw == pytest.approx(0.25 + math.pi / 2, abs=1e-12)
    for _ in range(9):
        sim.step(2)  # turn_left by its Habitat index
    assert sim.pose.yaw == pytest.approx(0.25, abs=1e-9)
    sim.step('turn_right')
    assert sim.pose.yaw == pytest.approx(0.25 - math.radians(30), abs=1e-12)
    assert (sim.pose.x, sim.pose.y) == (1.0, 1.5) and sim.state.path_length_m == 0.0


def test_walking_into_a_wall_stops_before_it():
    sim = WorldSim(box_room(4.0, 3.0))
    sim.reset(Pose2D(1.0, 1.5, 0.0))
    results = [sim.step('move_forward') for _ in range(15)]
    limit = 3.95 - R  # inner wall face minus the radius
    xs = np.array([r.pose.x for r in results])
    assert np.all(xs <= limit + 1e-9)
    assert xs[-1] == pytest.approx(limit, abs=0.011)
    first = next(i for i, r in enumerate(results) if r.collided)
    assert xs[first - 1] == pytest.approx(1.0 + 0.25 * first)  # free steps were full ones
    assert all(r.collided for r in results[first:])
    assert all(r.moved_m == 0.0 for r in results[first + 1:])
    assert sim.state.collisions == len(results) - first
    assert sim.state.path_length_m == pytest.approx(xs[-1] - 1.0)


def test_objects_block_but_wall_pictures_do_not():
    chest = ObjectInstance(1, 'chest_of_drawers', (2.5, 1.5, 0.4), (0.5, 0.8, 0.8),
                           math.radians(45))
    picture = ObjectInstance(2, 'picture', (1.5, 0.5, 1.0), (0.6, 0.05, 0.5))  # low, not solid
    sim = WorldSim(box_room(4.0, 3.0, [chest, picture]))
    sim.reset(Pose2D(1.0, 1.5, 0.0))
    for _ in range(8):
        sim.step('move_forward')
    # Stopped by the yawed box, within one 1 cm sub-step of touching it.
    c = FootprintCollider([Box(chest.center, chest.size, chest.yaw, 'chest_of_drawers')], 0.0)
    assert 1.0 < sim.pose.x < 2.5 - R and sim.state.collisions > 0
    assert c.clearance(np.array([[sim.pose.x, 1.5]]))[0] == pytest.approx(R, abs=0.011)
    sim.reset(Pose2D(1.5, 1.5, -math.pi / 2))
    for _ in range(8):
        sim.step('move_forward')
    assert sim.pose.y == pytest.approx(0.05 + R, abs=0.011)  # passes the picture's box


def test_sliding_along_a_wall_is_optional():
    scene = box_room(4.0, 3.0)
    start = Pose2D(1.0, 2.6, math.radians(45))
    stuck, slide = WorldSim(scene), WorldSim(scene, allow_sliding=True)
    for sim in (stuck, slide):
        sim.reset(start)
        res = sim.step('move_forward')
        assert res.collided
        assert sim.pose.y == pytest.approx(2.95 - R, abs=0.011)
    assert stuck.pose.x - 1.0 < 0.2
    assert slide.pose.x == pytest.approx(1.0 + 0.25 * math.cos(math.radians(45)), abs=0.011)


def test_an_overlapping_start_can_back_out_but_not_go_deeper():
    sim = WorldSim(box_room(4.0, 3.0))
    sim.reset(Pose2D(3.85, 1.5, 0.0))  # 0.1 m from the wall: overlapping
    assert sim.step('move_forward').collided and sim.pose.x == 3.85
    sim.step('turn_left')
    sim.step('turn_left')
    sim.step('turn_left')
    sim.step('turn_left')
    sim.step('turn_left')
    sim.step('turn_left')
    res = sim.step('move_forward')
    assert not res.collided and sim.pose.x == pytest.approx(3.6)


def test_camera_and_observation_follow_the_agent():
    camera = CameraConfig(width=80, height=60)
    sim = WorldSim(box_room(4.0, 3.0), camera_cfg=camera)
    sim.reset(Pose2D(1.0, 1.5, 0.0))
    sim.step('move_forward')
    np.testing.assert_allclose(sim.camera_pose(),
                               camera_pose_from_base(Pose2D(1.25, 1.5, 0.0), 0.88, 0.0))
    frame = sim.observe()
    assert frame.labels[30, 40] == WALL_LABEL_ID
    assert frame.depth_m[30, 40] == pytest.approx(3.95 - 1.25, abs=1e-4)


def test_bad_actions_and_missing_reset():
    sim = WorldSim(box_room())
    with pytest.raises(RuntimeError, match='reset'):
        sim.step('stop')
    sim.reset(Pose2D(1.0, 1.0, 0.0))
    with pytest.raises(UnknownActionError, match='move_forward'):
        sim.step('jump')
    with pytest.raises(UnknownActionError):
        sim.step(7)
    res = sim.step('stop')
    assert res.state.stopped and not res.collided and res.moved_m == 0.0


def test_tiled_free_mask_equals_the_brute_force_test(scene_two_rooms):
    from goal_core.world.motion import blocking_boxes
    collider = FootprintCollider(blocking_boxes(scene_two_rooms), R)
    xy = np.random.default_rng(0).uniform([-0.5, -0.5], [9.5, 4.5], (4000, 2))
    brute = collider.clearance(xy) >= 0.0
    assert 0.2 < brute.mean() < 0.95
    np.testing.assert_array_equal(collider.free_mask(xy, tile_m=0.7), brute)


def test_navigable_collision_mode_keeps_the_agent_on_the_ground_truth_grid():
    from goal_core.world.maps import full_semantic_map
    scene = box_room(4.0, 3.0)
    gt = full_semantic_map(scene)
    sim = WorldSim(scene, collision='navigable', gt=gt)
    sim.reset(Pose2D(1.0, 1.5, 0.0))
    results = [sim.step('move_forward') for _ in range(15)]
    assert any(r.collided for r in results)
    r, c = gt.geometry.world_to_cell(sim.pose.x, sim.pose.y)
    assert gt.navigable[r, c]
    # The last navigable column ends where the eroded free space ends (about 3.95 - R).
    assert sim.pose.x == pytest.approx(3.95 - R, abs=0.06)
    with pytest.raises(ValueError, match='collision mode'):
        WorldSim(scene, collision='ghost')
