"""House generator: determinism, floor-plan rules, furnishing rules, reachability.

The ``houses`` fixture holds version-3 (default) houses; version 2 is checked for exact
reproduction of its known answers.
"""

import hashlib
import json
import math
from collections import deque

import numpy as np
import pytest
from scipy import ndimage

from goal_core.categories import MP3D21
from goal_core.planning.fmm import geodesic_distance
from goal_core.world.config import HOUSE_SHAPES, HouseConfig
from goal_core.world.house import DOOR_APPROACH_M, GENERATOR_VERSION, generate_house
from goal_core.world.layout import LEAF_HOSTS, LEAF_KINDS, ROOM_KINDS
from goal_core.world.scene_io import scene_to_dict


def test_same_seed_same_house_and_different_seeds_differ():
    a, b, c = generate_house(123), generate_house(123), generate_house(124)
    assert a == b
    assert a != c
    assert a.metadata['version'] == GENERATOR_VERSION == 3


def _digest(scene) -> str:
    d = scene_to_dict(scene)
    d.pop('metadata', None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def test_version_2_is_reproduced_exactly():
    """Digests of version-2 houses made by the code before version 3 existed."""
    assert _digest(generate_house(123, HouseConfig.v2())) == '95e4e0797b32d744'
    assert _digest(generate_house(2000000, HouseConfig.v2())) == '451e16990df3dd86'
    v2 = generate_house(123, HouseConfig.v2())
    assert v2.metadata['version'] == 2
    assert sum(r.area_m2 for r in v2.rooms) == pytest.approx(v2.width_m * v2.depth_m)


def test_version_3_is_pinned():
    """Known answers of the default generator: a change here changes every benchmark house
    and dataset; bump GENERATOR_VERSION (and keep the old one reachable) instead."""
    assert _digest(generate_house(1000000)) == '3be9fd58e28619d0'
    assert _digest(generate_house(2000000)) == 'f4a4b6a8114437f2'


def _check_tiling(scene):
    for r in scene.rooms:
        assert r.kind in ROOM_KINDS
        assert 0 <= r.x0 < r.x1 <= scene.width_m + 1e-9
        assert 0 <= r.y0 < r.y1 <= scene.depth_m + 1e-9
        for q in scene.rooms:        # no two rooms overlap
            if q.id != r.id:
                ox = min(r.x1, q.x1) - max(r.x0, q.x0)
                oy = min(r.y1, q.y1) - max(r.y0, q.y0)
                assert ox <= 1e-9 or oy <= 1e-9, (r, q)


def test_rooms_tile_a_footprint_in_range(houses):
    cfg = HouseConfig()
    lo, hi = cfg.footprint_area_range_m2
    areas, counts = [], []
    for seed, (scene, _) in houses.items():
        _check_tiling(scene)
        area = sum(r.area_m2 for r in scene.rooms)
        assert 0.95 * lo <= area <= 1.05 * hi, seed
        assert cfg.rooms_range[0] <= len(scene.rooms) <= cfg.rooms_range[1], seed
        areas.append(area)
        counts.append(len(scene.rooms))
    # MP3D scale (docs/world.md has the distribution over 200 val seeds).
    assert np.median(areas) >= 170 and max(areas) >= 300
    assert np.median(counts) >= 9 and max(counts) >= 15


def test_every_shape_is_drawn_and_only_rect_fills_its_bounding_box():
    for shape in HOUSE_SHAPES:
        cfg = HouseConfig(shape_weights=((shape, 1.0),), footprint_area_median_m2=420.0,
                          footprint_area_sigma=0.1)
        scene = generate_house(1, cfg)
        assert scene.metadata['shape'] == shape
        _check_tiling(scene)
        area = sum(r.area_m2 for r in scene.rooms)
        box = scene.width_m * scene.depth_m
        if shape == 'rect':
            assert area == pytest.approx(box)
        else:   # the wings leave at least one arm's worth of the box empty
            assert box - area >= cfg.min_arm_length_m * cfg.wing_width_range_m[0], \
                (shape, area, box)


def test_small_preset_is_small():
    for seed in range(4):
        scene = generate_house(seed, HouseConfig.small())
        assert 0.95 * 80 <= sum(r.area_m2 for r in scene.rooms) <= 1.05 * 140
        assert 6 <= len(scene.rooms) <= 9


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match='version'):
        HouseConfig(version=4)
    with pytest.raises(ValueError, match='shape_weights'):
        HouseConfig(shape_weights=(('O', 1.0),))


def _door_graph(scene):
    nbrs = {r.id: set() for r in scene.rooms}
    for d in scene.doors:
        a, b = d.rooms
        nbrs[a].add(b)
        nbrs[b].add(a)
    return nbrs


def test_corridors_join_the_wings_and_some_rooms_lie_behind_others(houses):
    behind = 0
    for seed, (scene, _) in houses.items():
        kind = {r.id: r.kind for r in scene.rooms}
        halls = [i for i, k in kind.items() if k == 'hallway']
        arms = {'rect': 0, 'L': 1, 'T': 1, 'U': 2, 'Z': 2, 'cross': 2, 'H': 4, 'E': 3}
        assert len(halls) >= 1, seed
        assert len(halls) <= 1 + arms[scene.metadata['shape']], seed
        nbrs = _door_graph(scene)
        # The corridors form one network through corridor-to-corridor openings.
        seen, todo = {halls[0]}, [halls[0]]
        while todo:
            for q in nbrs[todo.pop()]:
                if kind[q] == 'hallway' and q not in seen:
                    seen.add(q)
                    todo.append(q)
        assert seen == set(halls), seed
        # Door steps from the corridors: rooms at 2 or more are reached through others.
        depth = {h: 0 for h in halls}
        queue = deque(halls)
        while queue:
            u = queue.popleft()
            for q in nbrs[u]:
                if q not in depth:
                    depth[q] = depth[u] + 1
                    queue.append(q)
        assert set(depth) == set(kind), seed
        behind += sum(v >= 2 for v in depth.values())
    assert behind >= len(houses)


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


def test_door_approaches_are_navigable_on_both_sides_in_one_component(houses):
    for seed, (scene, gt) in houses.items():
        labels, _ = ndimage.label(gt.navigable)
        comps = set()
        for d in scene.doors:
            for rid in d.rooms:
                room = scene.room(rid)
                x, y = d.center
                if d.axis == 'x':
                    y += DOOR_APPROACH_M if room.center[1] > y else -DOOR_APPROACH_M
                else:
                    x += DOOR_APPROACH_M if room.center[0] > x else -DOOR_APPROACH_M
                assert gt.rooms[gt.geometry.world_to_cell(x, y)] == rid, (seed, d)
                lab = labels[gt.geometry.world_to_cell(x, y)]
                assert lab > 0, f'seed {seed}: approach to {d} in room {rid} not navigable'
                comps.add(int(lab))
        assert len(comps) == 1, f'seed {seed}: door approaches in {len(comps)} components'


def test_wider_agent_still_reaches_every_room_without_cut_off_pockets(houses):
    """Version 3 keeps passages for radius + passage_margin_m: at that clearance the free
    floor is one region up to scraps (what trajectory walkers and planners with a safety
    margin need)."""
    cfg = HouseConfig()
    for seed, (scene, gt) in houses.items():
        clear = ndimage.distance_transform_edt(gt.navigable) * gt.geometry.resolution_m
        labels, _ = ndimage.label(clear > cfg.passage_margin_m, structure=np.ones((3, 3), bool))
        sizes = np.bincount(labels.ravel())[1:] * gt.geometry.resolution_m ** 2
        main = int(np.argmax(sizes)) + 1
        second = np.sort(sizes)[-2] if len(sizes) > 1 else 0.0
        assert second < 0.5, f'seed {seed}: a {second:.2f} m^2 region is cut off'
        for room in scene.rooms:
            assert ((labels == main) & (gt.rooms == room.id)).any(), (seed, room)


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


# Where the furnishing rules put the room-specific categories (docs/world.md, Houses 5).
ROOM_OF = {'toilet': {'bathroom'}, 'shower': {'bathroom'}, 'bathtub': {'bathroom'},
           'bed': {'bedroom'}, 'counter': {'kitchen', 'bathroom'},
           'stool': {'kitchen', 'living_room'},
           'gym_equipment': {'gym'}, 'fireplace': {'living_room'},
           'sofa': {'living_room', 'office'}, 'sink': {'bathroom', 'kitchen'}}


def test_room_specific_objects_are_in_rooms_of_their_kind(houses):
    seen = set()
    for seed, (scene, _) in houses.items():
        for o in scene.objects:
            if o.category in ROOM_OF:
                assert scene.room(o.room).kind in ROOM_OF[o.category], (seed, o)
                seen.add(o.category)
        kinds = {r.kind for r in scene.rooms}
        cats = {o.category for o in scene.objects}
        assert 'bedroom' not in kinds or 'bed' in cats, seed
        assert 'bathroom' not in kinds or 'toilet' in cats, seed
    assert seen >= {'toilet', 'bed', 'counter', 'sofa', 'sink'}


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


def test_house_config_round_trips_through_json():
    from goal_core.config import from_dict, to_dict
    cfg = HouseConfig(shape_weights=(('U', 2.0), ('H', 1.0)))
    doc = json.loads(json.dumps(to_dict(cfg)))
    assert doc['shape_weights'] == [['U', 2.0], ['H', 1.0]]
    assert from_dict(HouseConfig, doc) == cfg
