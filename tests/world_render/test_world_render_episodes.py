"""Episode sampling and geodesic distances to the success region, with known answers."""

import dataclasses
import logging
import math

import numpy as np
import pytest

from goal_core.categories import UnknownCategoryError
from goal_core.geometry import Pose2D
from goal_core.world.episodes import (Episode, TargetDistances, distance_to_target,
                                      sample_episodes)
from goal_core.world.maps import full_semantic_map
from goal_core.world.motion import FootprintCollider, blocking_boxes
from goal_core.world.scene import ObjectInstance, Room, Scene

from world_render_scenes import box_room, two_rooms


def corridor_with_plant() -> Scene:
    plant = ObjectInstance(1, 'plant', (9.5, 1.5, 0.5), (0.4, 0.4, 1.0), 0.0, 0)
    return dataclasses.replace(box_room(10.0, 3.0, [plant]), seed=7)


def test_geodesic_distance_in_a_corridor_is_the_straight_line():
    scene = corridor_with_plant()
    # Success boundary: 1.0 m from the plant's footprint (x = 9.3) -> x = 8.3.
    assert distance_to_target(scene, 'plant', (1.0, 1.5)) == pytest.approx(7.3, abs=0.08)
    assert distance_to_target(scene, 'plant', (8.6, 1.5)) == 0.0
    assert distance_to_target(scene, 'chair', (1.0, 1.5)) == math.inf  # absent
    with pytest.raises(UnknownCategoryError, match='spaceship'):
        distance_to_target(scene, 'spaceship', (1.0, 1.5))


def test_positions_just_off_the_navigable_grid_snap_to_it():
    dist = TargetDistances(full_semantic_map(corridor_with_plant()))
    on_grid = dist.distance('plant', 1.0, 1.5)
    near_wall = dist.distance('plant', 1.0, 0.2)  # 0.15 m from the wall: not navigable
    assert math.isfinite(near_wall) and near_wall == pytest.approx(on_grid, abs=0.3)
    assert dist.distance('plant', -5.0, 1.5) == math.inf  # far outside the house


def test_sampled_episodes_are_valid(scene_two_rooms):
    scene = dataclasses.replace(scene_two_rooms, seed=11)
    gt = full_semantic_map(scene)
    episodes = sample_episodes(scene, 25, np.random.default_rng(0), gt=gt)
    assert [e.episode_id for e in episodes] == [f'11-{k}' for k in range(25)]
    present = {o.category for o in scene.objects}
    collider = FootprintCollider(blocking_boxes(scene), 0.18)
    dist = TargetDistances(gt)
    for e in episodes:
        assert e.seed == 11 and e.target in present
        assert 1.0 <= e.geodesic_m < 20.0
        assert collider.is_free(e.start.x, e.start.y)
        r, c = gt.geometry.world_to_cell(e.start.x, e.start.y)
        assert gt.navigable[r, c]
        assert dist.distance(e.target, e.start.x, e.start.y) == pytest.approx(e.geodesic_m)
        # Geodesic >= straight line to the nearest target footprint minus the 1 m radius.
        targets = [o for o in scene.objects if o.category == e.target]
        straight = min(math.hypot(e.start.x - o.center[0], e.start.y - o.center[1])
                       - max(o.size[:2]) for o in targets)
        assert e.geodesic_m >= straight - 1.0 - 0.1
    assert len({e.target for e in episodes}) >= 3


def test_targets_can_be_restricted_to_a_category_subset(scene_two_rooms):
    from goal_core.categories import HM3D6
    eps = sample_episodes(scene_two_rooms, 10, np.random.default_rng(0), categories=HM3D6)
    assert eps and {e.target for e in eps} <= set(HM3D6) & {'chair', 'sofa', 'plant'}


def test_sampling_is_deterministic_by_rng_seed(scene_two_rooms):
    a = sample_episodes(scene_two_rooms, 5, np.random.default_rng(3))
    b = sample_episodes(scene_two_rooms, 5, np.random.default_rng(3))
    c = sample_episodes(scene_two_rooms, 5, np.random.default_rng(4))
    assert a == b and a != c
    assert a[0].episode_id == '-1-0'  # scene without a seed
    assert Episode.from_dict(a[0].to_dict()) == a[0]


def test_unreachable_targets_are_skipped_with_a_log_line(caplog):
    # Two rooms without a door: the toilet in the small sealed room cannot be reached from
    # the big one, and every start inside the sealed room is within 1.5 m of success.
    rooms = [Room(0, 'living_room', 0.0, 0.0, 6.0, 4.0), Room(1, 'bathroom', 6.0, 0.0, 7.2, 2.0)]
    objects = [ObjectInstance(1, 'chair', (1.0, 1.0, 0.45), (0.45, 0.45, 0.9), 0.0, 0),
               ObjectInstance(2, 'toilet', (6.6, 1.6, 0.4), (0.4, 0.4, 0.8), 0.0, 1)]
    scene = Scene(7.2, 4.0, rooms, [], objects, seed=5, name='sealed')
    with caplog.at_level(logging.INFO, logger='goal_core.world.episodes'):
        eps = sample_episodes(scene, 10, np.random.default_rng(0), min_geodesic_m=1.5)
    assert len(eps) == 10 and {e.target for e in eps} == {'chair'}
    assert "'toilet' present but unreachable" in caplog.text
    assert distance_to_target(scene, 'toilet', (1.0, 3.0)) == math.inf
    assert distance_to_target(scene, 'toilet', (6.6, 0.5)) == 0.0
    with caplog.at_level(logging.WARNING):
        none = sample_episodes(box_room(4.0, 3.0), 3, np.random.default_rng(0))
    assert none == [] and 'no reachable target' in caplog.text


def test_no_episodes_requested():
    assert sample_episodes(two_rooms(), 0, np.random.default_rng(0)) == []
    with pytest.raises(ValueError):
        sample_episodes(two_rooms(), -1, np.random.default_rng(0))


def test_episode_start_is_a_valid_simulator_pose(scene_two_rooms):
    from goal_core.world.motion import WorldSim
    ep = sample_episodes(scene_two_rooms, 1, np.random.default_rng(1))[0]
    sim = WorldSim(scene_two_rooms)
    sim.reset(ep.start)
    assert isinstance(sim.pose, Pose2D)
    assert sim.collider.is_free(sim.pose.x, sim.pose.y)


def test_a_cushion_on_a_sofa_is_reached_across_the_sofa():
    sofa = ObjectInstance(1, 'sofa', (2.0, 2.5, 0.4), (2.0, 0.9, 0.8), 0.0, 0)
    cushion = ObjectInstance(2, 'cushion', (2.0, 2.6, 0.9), (0.4, 0.4, 0.2), 0.0, 0)
    scene = box_room(4.0, 3.0, [sofa, cushion])
    # The cushion's footprint starts 0.45 m behind the sofa's front edge (y = 2.05): the
    # success boundary is 1.0 m from the cushion, 0.55 m in front of the sofa (y = 1.4).
    d = distance_to_target(scene, 'cushion', (2.0, 0.5))
    assert d == pytest.approx(2.4 - 1.0 - 0.5, abs=0.1)
    assert distance_to_target(scene, 'cushion', (2.0, 1.45)) == 0.0


def test_episodes_round_trip_through_a_file(tmp_path, scene_two_rooms):
    from goal_core.world.episodes import EpisodeFormatError, load_episodes, save_episodes
    eps = sample_episodes(scene_two_rooms, 4, np.random.default_rng(0))
    save_episodes(tmp_path / 'eps.json', eps)
    assert load_episodes(tmp_path / 'eps.json') == eps
    (tmp_path / 'bad.json').write_text('{"episodes": [{"episode_id": "1-0", "seed": 1}]}')
    with pytest.raises(EpisodeFormatError, match=r'episodes\[0\].*start'):
        load_episodes(tmp_path / 'bad.json')


def _greedy_oracle(sim, dist, target, max_steps=300):
    """Descend the raw distance field: the best of 12 headings whose 0.25 m segment stays on
    finite cells; forward if it is the current heading, else turn toward it."""
    field, geo = dist.field(target), dist.geometry

    def raw(x, y):
        r, c = (int(v) for v in geo.world_to_cell(x, y))
        return field[r, c] if geo.contains(r, c) else math.inf

    for _ in range(max_steps):
        p = sim.pose
        if dist.distance(target, p.x, p.y) == 0.0:
            return True
        best_k, best = 0, math.inf
        for k in range(12):
            yaw = p.yaw + k * math.pi / 6
            vals = [raw(p.x + t * math.cos(yaw), p.y + t * math.sin(yaw))
                    for t in (0.05, 0.1, 0.15, 0.2, 0.25)]
            if np.all(np.isfinite(vals)) and vals[-1] < best - 1e-6:
                best_k, best = k, vals[-1]
        sim.step('move_forward' if best_k == 0 else 'turn_left' if best_k <= 6 else 'turn_right')
    return False


@pytest.mark.parametrize('collision', ['footprint', 'navigable'])
def test_episodes_are_solvable_in_the_simulator(scene_two_rooms, collision):
    from goal_core.world.motion import WorldSim
    gt = full_semantic_map(scene_two_rooms)
    dist = TargetDistances(gt)
    episodes = sample_episodes(scene_two_rooms, 6, np.random.default_rng(5), gt=gt)
    assert any(e.geodesic_m > 3.0 for e in episodes)
    for e in episodes:
        sim = WorldSim(scene_two_rooms, allow_sliding=True, collision=collision, gt=gt)
        sim.reset(e.start)
        assert _greedy_oracle(sim, dist, e.target), e
        assert sim.state.path_length_m <= 1.5 * e.geodesic_m + 0.5
