"""Habitat-style episode rules on hand-made houses (goal_core.world.episodes)."""

import math

import numpy as np
import pytest

from goal_core.eval.visibility import target_visible
from goal_core.world.episodes import (Episode, EpisodeRules, TargetDistances, keep_probability,
                                      sample_objectnav_episodes)
from goal_core.world.maps import full_semantic_map
from goal_core.world.scene import Door, ObjectInstance, Room, Scene


def test_keep_probability_is_habitats_ratio_rule():
    assert keep_probability(5.0, 5.0) == pytest.approx(20 * 0.02 ** 2)      # r = 1
    assert keep_probability(5.25, 5.0) == pytest.approx(20 * 0.07 ** 2)     # r = 1.05
    assert keep_probability(5.5, 5.0) == 1.0                                 # r = 1.1
    assert keep_probability(9.0, 3.0) == 1.0
    assert keep_probability(2.0, 0.0) == 1.0


def corridor():
    scene = Scene(12.0, 2.0, [Room(0, 'hall', 0, 0, 12, 2)], [],
                  [ObjectInstance(0, 'plant', (11.6, 1.0, 0.5), (0.4, 0.4, 1.0))], seed=3)
    return scene, full_semantic_map(scene)


def test_straight_line_episodes_are_mostly_rejected():
    scene, gt = corridor()
    rules = EpisodeRules(max_tries_per_episode=10)
    kept = sample_objectnav_episodes(scene, 20, np.random.default_rng(0), rules, gt=gt)
    free = sample_objectnav_episodes(scene, 20, np.random.default_rng(0),
                                     EpisodeRules(ratio_threshold=0.0), gt=gt)
    assert len(free) == 20 and len(kept) < 5          # p(keep) ~ 0.01 in a corridor
    for e in free:
        assert e.geodesic_m / e.euclidean_m < 1.1
        assert 1.0 <= e.geodesic_m <= 30.0


def two_rooms():
    rooms = [Room(0, 'a', 0, 0, 5, 4), Room(1, 'b', 5, 0, 10, 4)]
    objects = [ObjectInstance(0, 'plant', (9.5, 3.5, 0.5), (0.4, 0.4, 1.0)),
               ObjectInstance(1, 'chair', (1.0, 3.5, 0.45), (0.45, 0.45, 0.9))]
    scene = Scene(10.0, 4.0, rooms, [Door((0, 1), (5.0, 0.6), 0.9, 'y')], objects, seed=5)
    return scene, full_semantic_map(scene)


def test_targets_in_view_from_the_start_pose_are_rejected_and_turns_flagged():
    scene, gt = two_rooms()

    def visible(target, pose):
        return target_visible(gt.semantic, target, pose, heights_m=gt.heights_m)

    # (Ratio rule off: same-room starts, from which a turn shows the target, stay in.)
    eps = sample_objectnav_episodes(scene, 30, np.random.default_rng(1),
                                    EpisodeRules(ratio_threshold=0.0), visible=visible, gt=gt)
    assert len(eps) == 30
    for e in eps:
        assert not visible(e.target, e.start)
        assert e.visible_after_turn is not None
        assert e.euclidean_m <= e.geodesic_m + 0.1
    assert any(e.visible_after_turn for e in eps) and not all(e.visible_after_turn for e in eps)


def test_max_geodesic_and_map_offset_limit_the_starts():
    scene, gt = two_rooms()
    short = sample_objectnav_episodes(scene, 20, np.random.default_rng(2),
                                      EpisodeRules(max_geodesic_m=3.0, ratio_threshold=0.0),
                                      gt=gt)
    assert short and all(1.0 <= e.geodesic_m <= 3.0 for e in short)
    dist = TargetDistances(gt)
    near = sample_objectnav_episodes(scene, 20, np.random.default_rng(2),
                                     EpisodeRules(max_target_offset_m=2.0, ratio_threshold=0.0),
                                     categories=['plant'], gt=gt)
    region = dist.success_region('plant')
    rr, cc = np.nonzero(region)
    xs, ys = gt.geometry.cell_to_world(rr, cc)
    for e in near:   # some view point within 2 m in x and in y of the start
        assert (np.maximum(abs(xs - e.start.x), abs(ys - e.start.y)) <= 2.1).any()


def test_episode_round_trip_keeps_the_new_fields_and_reads_old_files():
    e = sample_objectnav_episodes(*two_rooms()[:1], 1, np.random.default_rng(0))[0]
    assert Episode.from_dict(e.to_dict()) == e
    old = {'episode_id': 'x', 'seed': 1, 'start': {'x': 1, 'y': 2, 'yaw': 0}, 'target': 'bed',
           'geodesic_m': 3.0}
    back = Episode.from_dict(old)
    assert math.isnan(back.euclidean_m) and back.visible_after_turn is None
