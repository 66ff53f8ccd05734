"""Floor-plan statistics of a generated house (what ``docs/world.md`` compares with MP3D)."""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

from goal_core.world.maps import GroundTruthMap
from goal_core.world.scene import Scene

CORRIDOR_KIND = 'hallway'


@dataclass(frozen=True)
class HouseStats:
    """Plain numbers about one house.

    Attributes:
        shape: footprint shape (``scene.metadata['shape']``, 'rect' for version 2).
        footprint_m2: floor area inside the rooms (wall centre lines).
        bbox_m2: area of the footprint's bounding box.
        navigable_m2: navigable cells (agent radius) times the cell area; None without a map.
        rooms: all rooms, corridors included.
        corridors: corridor rooms.
        corridor_length_m: summed long sides of the corridors.
        doors: doors and openings.
        rooms_behind_others: rooms whose every door path from a corridor passes through
            another room (two or more door steps from the nearest corridor; in a house
            without corridors, from the largest room).
        dead_end_corridors: corridor ends with no door within 1 m (the corridor stops at
            a wall).
        objects: object instances.
        per_category: instances per category.
    """

    shape: str
    footprint_m2: float
    bbox_m2: float
    navigable_m2: Optional[float]
    rooms: int
    corridors: int
    corridor_length_m: float
    doors: int
    rooms_behind_others: int
    dead_end_corridors: int
    objects: int
    per_category: Dict[str, int] = field(default_factory=dict)


def door_steps_from_corridors(scene: Scene) -> Dict[int, int]:
    """Room id -> fewest doors passed from a corridor (corridors 0; without corridors,
    from the largest room). Rooms no door path reaches are left out."""
    nbrs: Dict[int, List[int]] = {r.id: [] for r in scene.rooms}
    for d in scene.doors:
        a, b = d.rooms
        nbrs[a].append(b)
        nbrs[b].append(a)
    starts = [r.id for r in scene.rooms if r.kind == CORRIDOR_KIND]
    if not starts and scene.rooms:
        starts = [max(scene.rooms, key=lambda r: r.area_m2).id]
    depth = {s: 0 for s in starts}
    queue = deque(starts)
    while queue:
        u = queue.popleft()
        for q in nbrs[u]:
            if q not in depth:
                depth[q] = depth[u] + 1
                queue.append(q)
    return depth


def _dead_ends(scene: Scene, reach_m: float = 1.0) -> int:
    """Corridor ends with no door within ``reach_m`` of them (along the corridor)."""
    out = 0
    for r in scene.rooms:
        if r.kind != CORRIDOR_KIND:
            continue
        along_x = (r.x1 - r.x0) >= (r.y1 - r.y0)
        pos = [d.center[0] if along_x else d.center[1] for d in scene.doors if r.id in d.rooms]
        for end in ((r.x0, r.x1) if along_x else (r.y0, r.y1)):
            out += not any(abs(p - end) <= reach_m for p in pos)
    return out


def house_stats(scene: Scene, gt: Optional[GroundTruthMap] = None) -> HouseStats:
    """The ``HouseStats`` of ``scene`` (``gt`` adds the navigable area)."""
    footprint = float(sum(r.area_m2 for r in scene.rooms))
    halls = [r for r in scene.rooms if r.kind == CORRIDOR_KIND]
    nav = None
    if gt is not None:
        nav = float(np.count_nonzero(gt.navigable)) * gt.geometry.resolution_m ** 2
    depth = door_steps_from_corridors(scene)
    return HouseStats(
        shape=str(scene.metadata.get('shape', 'rect')),
        footprint_m2=footprint, bbox_m2=float(scene.width_m * scene.depth_m),
        navigable_m2=nav, rooms=len(scene.rooms), corridors=len(halls),
        corridor_length_m=float(sum(max(r.x1 - r.x0, r.y1 - r.y0) for r in halls)),
        doors=len(scene.doors), rooms_behind_others=sum(v >= 2 for v in depth.values()),
        dead_end_corridors=_dead_ends(scene), objects=len(scene.objects),
        per_category=dict(Counter(o.category for o in scene.objects)))
