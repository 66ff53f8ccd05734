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
V3_APPROACH_M = 0.5      # the same for the wider version-3 check
MIN_POCKET_M2 = 0.25     # version 3: no free region this large is cut off inside a room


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
        furnish_room(placer, room.kind, cfg.object_density, cfg.version)
        _keep_doors_reachable(placer, cfg)
        objects.extend(placer.objects)
        next_id = placer.next_id
    objects = [replace(o, id=i) for i, o in enumerate(objects)]
    return Scene(layout.width_m, layout.depth_m, layout.rooms, layout.doors, objects,
                 wall_height_m=cfg.wall_height_m, wall_thickness_m=cfg.wall_thickness_m,
                 seed=int(seed), category_set='mp3d21', name=f'house_{int(seed)}',
                 metadata=_metadata(cfg, layout))


def _metadata(cfg: HouseConfig, layout) -> dict:
    """The scene's metadata; ``object_style`` only when it is not the default box, so that
    the scenes of every earlier world stay what they were."""
    meta = {'generator': 'goal_core.world.house', 'version': cfg.version,
            'shape': layout.shape, 'room_kinds': [r.kind for r in layout.rooms]}
    if cfg.object_style != 'box':
        meta['object_style'] = cfg.object_style
    return meta


def door_approach_points(room: Room, doors: List[Door],
                         approach_m: float = DOOR_APPROACH_M) -> List[tuple]:
    """For each door of ``room``, a point ``approach_m`` inside the room."""
    pts = []
    cx, cy = room.center
    for d in doors:
        if room.id not in d.rooms:
            continue
        x, y = d.center
        if d.axis == 'x':
            y += approach_m if cy > y else -approach_m
        else:
            x += approach_m if cx > x else -approach_m
        pts.append((x, y))
    return pts


def room_doors_connected(room: Room, doors: List[Door], objects: List[ObjectInstance],
                         wall_thickness_m: float, radius_m: float,
                         min_pocket_m2: float = 0.0,
                         approach_m: float = DOOR_APPROACH_M) -> bool:
    """Whether every door of ``room`` is reachable from every other inside the room for an
    agent of ``radius_m``; with ``min_pocket_m2`` > 0 also that no free region of at least
    that area is cut off from the doors (8-connected cells)."""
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
    labels, n = ndimage.label(nav, structure=np.ones((3, 3), bool) if min_pocket_m2 > 0 else None)
    seen = set()
    for x, y in door_approach_points(room, doors, approach_m):
        r, c = geo.world_to_cell(x, y)
        if not geo.contains(r, c) or labels[r, c] == 0:
            return False
        seen.add(int(labels[r, c]))
    if len(seen) > 1:
        return False
    if min_pocket_m2 > 0 and n > 1:
        sizes = np.bincount(labels.ravel())[1:] * res * res
        big = {k + 1 for k in np.flatnonzero(sizes >= min_pocket_m2)}
        return big <= seen if seen else len(big) <= 1
    return True


def _keep_doors_reachable(placer: RoomPlacer, cfg: HouseConfig) -> None:
    """Drop the last-placed floor objects until the room's doors connect (version 3: for
    an agent ``passage_margin_m`` wider than its radius, with no pocket of free floor
    cut off from them)."""
    args = (placer.room, placer.doors)
    kw = dict(wall_thickness_m=cfg.wall_thickness_m, radius_m=cfg.agent_radius_m)
    if cfg.version >= 3:
        kw.update(radius_m=cfg.agent_radius_m + cfg.passage_margin_m,
                  min_pocket_m2=MIN_POCKET_M2, approach_m=V3_APPROACH_M)
    while not room_doors_connected(*args, placer.objects, **kw):
        blockers = [o for o in placer.objects if is_obstacle(o)
                    and support_of(placer.objects, o) is None]
        if not blockers:
            logger.warning('room %d (%s) has unreachable doors even when empty',
                           placer.room.id, placer.room.kind)
            return
        victim = blockers[-1]
        dependents = [o for o in placer.objects if support_of(placer.objects, o) == victim.id]
        gone = dependents + [victim]
        for o in gone + _orphaned_toilets(placer.objects, gone):
            placer.remove(o)
        logger.debug('room %d: dropped %s to keep doors reachable', placer.room.id,
                     victim.category)


def _orphaned_toilets(objects: List[ObjectInstance], removed: List[ObjectInstance]):
    """Toilets that lose their last sink within 1.5 m when ``removed`` go (toilets by sinks)."""
    gone = [o for o in removed if o.category == 'sink']
    if not gone:
        return []
    ids = {o.id for o in removed}
    sinks = [o for o in objects if o.category == 'sink' and o.id not in ids]
    return [t for t in objects if t.category == 'toilet' and t.id not in ids
            and any(math.dist(t.center[:2], g.center[:2]) <= 1.5 for g in gone)
            and not any(math.dist(t.center[:2], q.center[:2]) <= 1.5 for q in sinks)]
