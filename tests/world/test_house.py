"""House generator: determinism, floor-plan rules, furnishing rules, reachability."""

import math

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.planning.fmm import geodesic_distance
from goal_core.world.config import HouseConfig
from goal_core.world.house import generate_house
from goal_core.world.layout import LEAF_HOSTS, LEAF_KINDS, ROOM_KINDS


def test_same_seed_same_house_and_different_seeds_differ():
    a, b, c = generate_house(123), generate_house(123), generate_house(124)
    assert a == b
    assert a != c


def test_footprint_is_tiled_by_rooms_in_range(houses):
    cfg = HouseConfig()
    for seed, (scene, _) in houses.items():
        assert cfg.width_range_m[0] - 0.1 <= scene.width_m <= cfg.width_range_m[1] + 0.1
        assert cfg.depth_range_m[0] - 0.1 <= scene.depth_m <= cfg.depth_range_m[1] + 0.1
        assert cfg.rooms_range[0] <= len(scene.rooms) <= cfg.rooms_range[1]
        total = sum(r.area_m2 for r in scene.rooms)
        assert total == pytest.approx(scene.width_m * scene.depth_m, abs=1e-6), seed
        for r in scene.rooms:
            assert r.kind in ROOM_KINDS
            assert 0 <= r.x0 < r.x1 <= scene.width_m + 1e-9
            assert 0 <= r.y0 < r.y1 <= scene.depth_m + 1e-9
            for q in scene.rooms:        # no two rooms overlap
                if q.id != r.id:
                    ox = min(r.x1, q.x1) - max(r.x0, q.x0)
                    oy = min(r.y1, q.y1) - max(r.y0, q.y0)
                    assert ox <= 1e-9 or oy <= 1e-9


def test_room_kinds_vary_and_essentials_exist(houses):
    mixes = {tuple(sorted(r.kind for r in s.rooms)) for s, _ in houses.values()}
    assert len(mixes) >= len(houses) // 2
    for scene, _ in houses.values():
        kinds = [r.kind for r in scene.rooms]
        assert 'living_room' in kinds and 'bedroom' in kinds


def test_adjacency_rules(houses):
    for seed, (scene, _) in houses.items():
        kind = {r.id: r.kind for r in scene.rooms}
        for room in scene.rooms:
            others = [kind[d.rooms[1] if d.rooms[0] == room.id else d.rooms[0]]
                      for d in scene.doors if room.id in d.rooms]
            assert others, f'seed {seed}: room {room.id} has no door'
            if room.kind in LEAF_KINDS:
                assert all(o in LEAF_HOSTS for o in others), (seed, room.kind, others)
            if room.kind == 'kitchen':
                assert _touches(scene, room, ('dining_room', 'living_room')), seed


def _touches(scene, room, kinds):
    for q in scene.rooms:
        if q.kind in kinds:
            share_x = min(room.x1, q.x1) - max(room.x0, q.x0)
            share_y = min(room.y1, q.y1) - max(room.y0, q.y0)
            if (share_x > 0.5 and (abs(room.y0 - q.y1) < 1e-6 or abs(room.y1 - q.y0) < 1e-6)) or \
                    (share_y > 0.5 and (abs(room.x0 - q.x1) < 1e-6 or abs(room.x1 - q.x0) < 1e-6)):
                return True
    return False


def test_every_room_is_reachable_and_door_centres_navigable(houses):
    for seed, (scene, gt) in houses.items():
        nav = gt.navigable
        geo = gt.geometry
        start_room = scene.rooms[0]
        goal = nav & (gt.rooms == start_room.id)
        assert goal.any(), seed
        dist = geodesic_distance(nav, goal, geo.resolution_m)
        for room in scene.rooms:
            cells = nav & (gt.rooms == room.id)
            share = cells.sum() / (gt.rooms == room.id).sum()
            assert share > 0.15, f'seed {seed}: room {room.id} ({room.kind}) {share:.0%} navigable'
            assert np.isfinite(dist[cells]).any(), f'seed {seed}: room {room.id} unreachable'
        for d in scene.doors:
            r, c = geo.world_to_cell(*d.center)
            assert nav[r, c], f'seed {seed}: door at {d.center} blocked'


def test_objects_are_valid_and_inside_their_rooms(houses):
    for seed, (scene, _) in houses.items():
        ids = [o.id for o in scene.objects]
        assert ids == list(range(len(ids)))
        for o in scene.objects:
            assert o.category in MP3D21
            assert all(s > 0 for s in o.size)
            assert o.center[2] - o.size[2] / 2 >= -1e-6
            assert o.center[2] + o.size[2] / 2 <= scene.wall_height_m + 1e-6
            room = scene.room(o.room)
            assert room.x0 <= o.center[0] <= room.x1 and room.y0 <= o.center[1] <= room.y1


def _nearest(objs, cat, others):
    return [min((math.dist(o.center[:2], q.center[:2]) for q in others), default=math.inf)
            for o in objs if o.category == cat]


def test_functional_placement_rules(houses):
    chairs_near, chairs = 0, 0
    for seed, (scene, _) in houses.items():
        objs = scene.objects
        by = lambda c: [o for o in objs if o.category == c]  # noqa: E731
        for d in _nearest(objs, 'toilet', by('sink')):
            assert d < 1.5, f"seed {seed}: toilet {d:.2f} m from the nearest sink"
        near = _nearest(objs, 'chair', by('table'))
        chairs += len(near)
        chairs_near += sum(d < 1.2 for d in near)
        for c in by('cushion'):
            supports = [o for o in objs if o.category in ('sofa', 'bed', 'seating')
                        and abs(o.center[2] + o.size[2] / 2 - (c.center[2] - c.size[2] / 2)) < 1e-3]
            assert supports, f'seed {seed}: cushion {c.id} rests on no sofa/bed/seating'
        for t in by('towel'):
            wet = by('shower') + by('bathtub') + by('sink') + by('gym_equipment')
            assert min((math.dist(t.center[:2], w.center[:2]) for w in wet), default=0) < 2.0 or \
                scene.room(t.room).kind == 'gym'
    assert chairs > 20 and chairs_near / chairs > 0.9


def test_object_density_zero_keeps_only_core_furniture():
    sparse = generate_house(5, HouseConfig(object_density=0.0))
    dense = generate_house(5)
    assert 0 < len(sparse.objects) < len(dense.objects)


def test_bad_seed_is_refused():
    with pytest.raises(ValueError, match='non-negative integer'):
        generate_house(-3)
