"""Procedural houses, deterministic from an integer seed.

``generate_house(seed, cfg)`` draws a floor plan (``layout.plan_layout``), furnishes every
room by its kind's rules (``furnish``), then drops objects (last placed first) from any
room where they would cut a door off from the others for an agent of
``cfg.agent_radius_m``. All randomness comes from ``numpy.random.default_rng(seed)``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import List

import numpy as np
from scipy import ndimage

from goal_core.maps import CELL_SIZE_M, MapGeometry
from goal_core.world.config import HouseConfig, MapConfig
from goal_core.world.furnish import furnish_room, support_of
from goal_core.world.floorplan import plan_wings_layout
from goal_core.world.layout import plan_layout
from goal_core.world.maps import is_obstacle, navigable_from_free, object_corners, \
    polygon_mask, rect_mask
from goal_core.world.placement import RoomPlacer
from goal_core.world.scene import Door, ObjectInstance, Room, Scene

logger = logging.getLogger(__name__)

GENERATOR_VERSION = 3   # the default; HouseConfig.version = 2 still reproduces version 2
# 1: development builds before 2026-12-13 08:40 UTC; 2: single-rectangle houses (3-12 rooms)
DOOR_APPROACH_M = 0.35   # a door counts as reachable from a room through this point


def generate_house(seed: int, cfg: HouseConfig = None) -> Scene:
    """A furnished house for ``seed`` (same seed and config -> same house)."""
    cfg = cfg or HouseConfig()
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f'house seed must be a non-negative integer, got {seed!r}')
    rng = np.random.default_rng(int(seed))
    layout = plan_wings_layout(rng, cfg) if cfg.version == 3 else plan_layout(rng, cfg)
    objects: List[ObjectInstance] = []
    next_id = 0
    for room in layout.rooms:
        placer = RoomPlacer(room, layout.doors, cfg.wall_thickness_m, cfg.door_keepout_depth_m,
                            rng, next_id, cfg.wall_height_m)
        furnish_room(placer, room.kind, cfg.object_density)
        _keep_doors_reachable(placer, cfg)
        objects.extend(placer.objects)
        next_id = placer.next_id
    objects = [replace(o, id=i) for i, o in enumerate(objects)]
    return Scene(layout.width_m, layout.depth_m, layout.rooms, layout.doors, objects,
                 wall_height_m=cfg.wall_height_m, wall_thickness_m=cfg.wall_thickness_m,
                 seed=int(seed), category_set='mp3d21', name=f'house_{int(seed)}',
                 metadata={'generator': 'goal_core.world.house', 'version': cfg.version,
                           'shape': layout.shape, 'room_kinds': [r.kind for r in layout.rooms]})


def door_approach_points(room: Room, doors: List[Door]) -> List[tuple]:
    """For each door of ``room``, a point ``DOOR_APPROACH_M`` inside the room."""
    pts = []
    cx, cy = room.center
    for d in doors:
        if room.id not in d.rooms:
            continue
        x, y = d.center
        if d.axis == 'x':
            y += DOOR_APPROACH_M if cy > y else -DOOR_APPROACH_M
        else:
            x += DOOR_APPROACH_M if cx > x else -DOOR_APPROACH_M
        pts.append((x, y))
    return pts


def room_doors_connected(room: Room, doors: List[Door], objects: List[ObjectInstance],
                         wall_thickness_m: float, radius_m: float) -> bool:
    """Whether every door of ``room`` is reachable from every other inside the room."""
    res = CELL_SIZE_M
    geo = MapGeometry(int(round((room.y1 - room.y0) / res)) + 8,
                      int(round((room.x1 - room.x0) / res)) + 8,
                      (room.x0 - 4 * res, room.y0 - 4 * res), res)
    t = wall_thickness_m / 2.0
    free = rect_mask(room.x0 + t, room.y0 + t, room.x1 - t, room.y1 - t, geo)
    cfg = MapConfig()
    for o in objects:
        if is_obstacle(o, cfg):
            polygon_mask(object_corners(o, res), geo, free, False)
    nav = navigable_from_free(free, radius_m, res)
    labels, _ = ndimage.label(nav)
    seen = set()
    for x, y in door_approach_points(room, doors):
        r, c = geo.world_to_cell(x, y)
        if not geo.contains(r, c) or labels[r, c] == 0:
            return False
        seen.add(int(labels[r, c]))
    return len(seen) <= 1


def _keep_doors_reachable(placer: RoomPlacer, cfg: HouseConfig) -> None:
    args = (placer.room, placer.doors)
    kw = dict(wall_thickness_m=cfg.wall_thickness_m, radius_m=cfg.agent_radius_m)
    while not room_doors_connected(*args, placer.objects, **kw):
        blockers = [o for o in placer.objects if is_obstacle(o)
                    and support_of(placer.objects, o) is None]
        if not blockers:
            logger.warning('room %d (%s) has unreachable doors even when empty',
                           placer.room.id, placer.room.kind)
            return
        victim = blockers[-1]
        dependents = [o for o in placer.objects if support_of(placer.objects, o) == victim.id]
        for o in dependents + [victim] + _orphaned_toilets(placer.objects, victim):
            placer.remove(o)
        logger.debug('room %d: dropped %s to keep doors reachable', placer.room.id,
                     victim.category)


def _orphaned_toilets(objects: List[ObjectInstance], removed: ObjectInstance):
    """Toilets that lose their only sink within 1.5 m when ``removed`` goes (toilets by sinks)."""
    if removed.category != 'sink':
        return []
    sinks = [o for o in objects if o.category == 'sink' and o.id != removed.id]
    return [t for t in objects if t.category == 'toilet'
            and math.dist(t.center[:2], removed.center[:2]) <= 1.5
            and not any(math.dist(t.center[:2], q.center[:2]) <= 1.5 for q in sinks)]
