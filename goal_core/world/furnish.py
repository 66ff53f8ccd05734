"""Furnishing rules: which objects each room kind gets, where, and how big (metres).

Each room kind's function (``rooms_common``, ``rooms_private``) places objects through a ``RoomPlacer`` by functional rules
(chairs around tables, cushions on sofas and beds, nightstands beside beds, towels near
showers, bathtubs and sinks, sinks beside toilets, stools at counters...). Optional
objects appear with a probability scaled by ``density``.
"""

from __future__ import annotations

import math
from typing import Callable, Dict, Optional

import numpy as np

from goal_core.world.furnish_ctx import FurnishContext
from goal_core.world.placement import RoomPlacer
from goal_core.world.rooms_common import (dining_room, gym, hallway, kitchen, living_room,
                                          office)
from goal_core.world.rooms_private import bathroom, bedroom, closet
from goal_core.world.scene import ObjectInstance

FURNISHERS: Dict[str, Callable[[FurnishContext], None]] = {
    'living_room': living_room, 'dining_room': dining_room, 'kitchen': kitchen,
    'bathroom': bathroom, 'bedroom': bedroom, 'office': office, 'hallway': hallway,
    'gym': gym, 'closet': closet,
}


def _side_table(c: FurnishContext):
    table = c.p.free_standing('table', c.size((0.6, 1.0), (0.6, 0.9), (0.7, 0.76)),
                              yaw=float(c.rng.integers(2)) * math.pi / 2, margin=0.5)
    if table is not None:
        c.p.around(table, 'chair', c.size((0.42, 0.5), (0.45, 0.5), (0.85, 1.0)), c.count(1, 3))


_FILLERS = {
    'living_room': (('seating', 3), ('plant', 2), ('cabinet', 2), ('side_table', 1),
                    ('chest_of_drawers', 1)),
    'bedroom': (('chest_of_drawers', 2), ('seating', 1), ('plant', 1), ('clothes', 1),
                ('cabinet', 1), ('side_table', 1)),
    'kitchen': (('cabinet', 2), ('side_table', 1), ('plant', 1)),
    'dining_room': (('cabinet', 2), ('plant', 1), ('seating', 1)),
    'office': (('cabinet', 2), ('seating', 1), ('plant', 1)),
    'gym': (('gym_equipment', 3), ('seating', 1)),
}


def _fill_large_room(c: FurnishContext, kind: str) -> None:
    """Extra plausible objects in rooms above 14 m^2 (one try per 8 m^2 more)."""
    x0, y0, x1, y1 = c.p.interior
    extra = int(((x1 - x0) * (y1 - y0) - 14.0) / 8.0)
    options = _FILLERS.get(kind, ())
    if extra <= 0 or not options:
        return
    w = np.array([k for _, k in options], dtype=float)
    for _ in range(extra):
        what = options[c.rng.choice(len(options), p=w / w.sum())][0]
        if what == 'side_table':
            _side_table(c)
        elif what == 'plant':
            c.plant()
        elif what == 'cabinet':
            c.cabinet()
        elif what == 'seating':
            c.p.against_wall('seating', c.size((0.7, 0.9), (0.7, 0.85), (0.8, 0.95)))
        elif what == 'chest_of_drawers':
            c.p.against_wall('chest_of_drawers', c.size((0.6, 1.2), (0.4, 0.5), (0.7, 1.0)))
        elif what == 'clothes':
            c.p.free_standing('clothes', c.size((0.4, 0.6), (0.4, 0.6), (0.15, 0.35)))
        elif what == 'gym_equipment':
            c.p.against_wall('gym_equipment', c.size((0.5, 1.2), (0.5, 1.8), (0.5, 1.6)))


def furnish_room(placer: RoomPlacer, kind: str, density: float = 1.0, version: int = 3) -> None:
    """Place the objects of a ``kind`` room through ``placer`` (rules of generator
    ``version``: 3 adds bathroom vanity counters and footstools)."""
    ctx = FurnishContext(placer, density, version)
    FURNISHERS[kind](ctx)
    if density > 0:
        _fill_large_room(ctx, kind)


def support_of(objects, obj: ObjectInstance) -> Optional[int]:
    """Id of the object ``obj`` rests on (its bottom at the other's top, centre inside)."""
    bottom = obj.center[2] - obj.size[2] / 2.0
    for o in objects:
        if o.id != obj.id and abs(o.center[2] + o.size[2] / 2.0 - bottom) < 1e-3 and \
                np.hypot(o.center[0] - obj.center[0], o.center[1] - obj.center[1]) < \
                max(o.size[0], o.size[1]) / 2.0:
            return o.id
    return None
