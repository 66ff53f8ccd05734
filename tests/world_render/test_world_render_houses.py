"""Renderer, simulator, episodes and trajectories on generated houses (val seeds)."""

import math

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.seeds import SEED_RANGES
from goal_core.world.config import HouseConfig
from goal_core.world.episodes import sample_episodes
from goal_core.world.house import generate_house
from goal_core.world.maps import full_semantic_map
from goal_core.world.motion import WorldSim
from goal_core.world.render import Renderer
from goal_core.world.trajectories import random_trajectory

VAL_SEED = SEED_RANGES['val'][0] + 17
SMALL = HouseConfig.small()     # version-3 houses at the small end keep these tests fast


@pytest.fixture(scope='module')
def house():
    scene = generate_house(VAL_SEED, SMALL)
    return scene, full_semantic_map(scene)


def test_episodes_in_a_generated_house(house):
    scene, gt = house
    eps = sample_episodes(scene, 8, np.random.default_rng(0), gt=gt)
    assert len(eps) == 8
    assert [e.episode_id for e in eps] == [f'{VAL_SEED}-{k}' for k in range(8)]
    present = {o.category for o in scene.objects}
    assert all(e.target in present and math.isfinite(e.geodesic_m) for e in eps)
    again = sample_episodes(generate_house(VAL_SEED, SMALL), 8, np.random.default_rng(0))
    assert again == eps


def test_trajectory_walks_through_rooms_without_collisions(house):
    scene, gt = house
    poses = random_trajectory(scene, 300, np.random.default_rng(1), gt=gt)
    assert len(poses) == 300
    sim = WorldSim(scene)
    xy = np.array([(p.x, p.y) for p in poses])
    assert np.all(sim.collider.clearance(xy) >= -1e-9)
    steps = np.hypot(*np.diff(xy, axis=0).T)
    assert np.all(steps <= AgentConfig().forward_step_m + 1e-9)
    turns = np.array([abs(math.remainder(b.yaw - a.yaw, 2 * math.pi))
                      for a, b in zip(poses, poses[1:])])
    assert np.all(np.isclose(turns, 0.0, atol=1e-9) | np.isclose(turns, math.radians(30)))
    rows, cols = gt.geometry.world_to_cell(xy[:, 0], xy[:, 1])
    assert len(set(gt.rooms[rows, cols].tolist()) - {-1}) >= 2
    same = random_trajectory(scene, 300, np.random.default_rng(1), gt=gt)
    assert same == poses


def test_rendered_objects_are_scene_objects(house):
    scene, gt = house
    renderer = Renderer(scene, CameraConfig(width=96, height=72))
    poses = random_trajectory(scene, 40, np.random.default_rng(2), gt=gt)
    by_id = {o.id: MP3D21.index(o.category) for o in scene.objects}
    seen = set()
    for pose in poses[::4]:
        frame = renderer.render_base(pose)
        assert frame.depth_m.max() <= 5.0
        assert np.all(frame.labels >= 0)  # closed house: every ray hits something
        for inst in np.unique(frame.instances[frame.instances >= 0]):
            assert np.all(frame.labels[frame.instances == inst] == by_id[inst])
            seen.add(int(inst))
    assert seen
