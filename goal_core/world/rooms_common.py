"""Furnishing rules of the shared rooms: living and dining rooms, kitchen, office, hallway, gym.

Sizes are metres ``(w, d, h)``; optional objects appear with a probability scaled by the
house's ``object_density``.
"""

from __future__ import annotations

import math

from goal_core.world.furnish_ctx import OPPOSITE, FurnishContext, side_of
from goal_core.world.rooms_private import desk
from goal_core.world.scene import ObjectInstance


def living_room(c: FurnishContext):
    sofa = c.p.against_wall('sofa', c.size((1.6, 2.4), (0.85, 1.0), (0.65, 0.85)))
    if sofa is not None:
        n = c.count(2, 4)
        for k in range(n):
            u = (k + 0.5) / n * sofa.size[0] - sofa.size[0] / 2
            w, d, h = c.size((0.38, 0.5), (0.35, 0.45), (0.12, 0.2))
            c.p.on_top(sofa, 'cushion', (min(w, sofa.size[0] / n - 0.04), d, h), u,
                       -sofa.size[1] / 2 + 0.25)
        c.p.in_front(sofa, 'table', c.size((0.8, 1.2), (0.5, 0.7), (0.4, 0.5)),
                     c.rng.uniform(0.35, 0.5))
        _tv_facing(c, sofa)
        for side in (-1, 1):
            if c.chance(0.45):
                chair = c.p.beside(sofa, 'seating', c.size((0.7, 0.9), (0.75, 0.9), (0.8, 0.95)),
                                   side, gap=c.rng.uniform(0.2, 0.5))
                if chair is not None and c.chance(0.5):
                    c.p.on_top(chair, 'cushion', c.size((0.35, 0.45), (0.35, 0.45), (0.12, 0.18)))
                if chair is not None and c.version >= 3 and c.chance(0.35):   # a footstool
                    c.p.in_front(chair, 'stool', c.size((0.4, 0.55), (0.4, 0.55), (0.35, 0.45)),
                                 c.rng.uniform(0.25, 0.45))
    if c.chance(0.3):
        fire = c.p.against_wall('fireplace', c.size((1.2, 1.8), (0.4, 0.6), (1.0, 1.3)))
        if fire is not None and c.version >= 3 and c.chance(0.6):   # a picture above it
            c.mounted_near(fire, 'picture', c.rng.uniform(0.6, 1.2), c.rng.uniform(0.4, 0.8),
                           c.rng.uniform(1.7, 1.9), max_dist=0.8)
    if c.chance(0.6):
        c.cabinet()
    c.pictures(c.count(1, 3))
    for _ in range(c.count(0, 2)):
        c.plant()
    if c.chance(0.2):
        c.p.free_standing('chair', c.size((0.45, 0.55), (0.45, 0.55), (0.8, 1.0)))


def _tv_facing(c: FurnishContext, sofa: ObjectInstance):
    """A tv 1.8-3.2 m in front of the sofa on a low cabinet, else on the opposite wall."""
    if not c.chance(0.9):
        return
    for _ in range(4):
        stand = c.p.in_front(sofa, 'cabinet', c.size((1.0, 1.6), (0.4, 0.5), (0.45, 0.6)),
                             c.rng.uniform(1.8, 3.2), facing_back=True)
        if stand is not None:
            c.p.on_top(stand, 'tv_monitor', c.size((0.9, 1.3), (0.08, 0.15), (0.55, 0.75)))
            return
    c.p.mounted('tv_monitor', c.rng.uniform(0.9, 1.4), c.rng.uniform(0.55, 0.8),
                c.rng.uniform(1.1, 1.4), depth=0.08, sides=(OPPOSITE[side_of(sofa)],))


def dining_room(c: FurnishContext, small: bool = False):
    x0, y0, x1, y1 = c.p.interior
    long_x = (x1 - x0) >= (y1 - y0)
    w, d = ((0.8, 1.2), (0.7, 0.8)) if small else ((1.2, 2.0), (0.8, 1.0))
    table = None
    for scale in (1.0, 0.8, 0.65):
        size = c.size(w, d, (0.72, 0.78))
        size = (size[0] * scale, size[1] * scale, size[2])
        center = ((x0 + x1) / 2 + c.rng.uniform(-0.3, 0.3), (y0 + y1) / 2 + c.rng.uniform(-0.3, 0.3))
        table = c.p.add('table', center, size, 0.0 if long_x else math.pi / 2)
        if table is not None:
            break
    if table is not None:
        c.p.around(table, 'chair', c.size((0.42, 0.52), (0.45, 0.52), (0.85, 1.0)),
                   c.count(2, 4) if small else c.count(4, 8))
    if small:
        return
    if c.chance(0.7):
        c.cabinet(d=(0.4, 0.5), h=(0.8, 1.0))
    if c.chance(0.5):
        c.plant()
    c.pictures(c.count(0, 2))
    if c.chance(0.1):
        c.p.mounted('tv_monitor', c.rng.uniform(0.8, 1.2), c.rng.uniform(0.5, 0.7), 1.3, depth=0.08)


def _stools_at(c: FurnishContext, counter: ObjectInstance, n: int):
    size = c.size((0.35, 0.45), (0.35, 0.45), (0.65, 0.8))
    for k in range(n):
        u = (k + 0.5) / n * counter.size[0] - counter.size[0] / 2
        v = counter.size[1] / 2 + size[1] / 2 + 0.05
        x = counter.center[0] + math.cos(counter.yaw) * u - math.sin(counter.yaw) * v
        y = counter.center[1] + math.sin(counter.yaw) * u + math.cos(counter.yaw) * v
        c.p.add('stool', (x, y), size, counter.yaw + math.pi)


def kitchen(c: FurnishContext):
    sides = sorted(('S', 'N', 'W', 'E'), key=lambda s: -c.p.wall_length(s) + c.rng.uniform(0, 1))
    counter = None
    for side in sides:
        length = min(c.p.wall_length(side) - 0.2, c.rng.uniform(1.8, 3.6))
        counter = c.p.against_wall('counter', (round(length, 2), 0.62, 0.9), sides=(side,),
                                   corner=True)
        if counter is not None:
            break
    if counter is not None:
        c.p.on_top(counter, 'sink', c.size((0.5, 0.8), (0.4, 0.48), (0.1, 0.2)),
                   c.rng.uniform(-0.3, 0.3) * counter.size[0], -0.05)
        if c.chance(0.5):
            s = [k for k in ('S', 'N', 'W', 'E') if k not in (side_of(counter), OPPOSITE[side_of(counter)])]
            c.p.against_wall('counter', (round(c.rng.uniform(1.2, 2.4), 2), 0.62, 0.9), sides=s,
                             corner=True)
    x0, y0, x1, y1 = c.p.interior
    island = None
    if (x1 - x0) * (y1 - y0) > 12 and c.chance(0.5):
        island = c.p.free_standing('counter', c.size((1.2, 2.0), (0.8, 1.0), (0.88, 0.92)),
                                   yaw=0.0 if (x1 - x0) > (y1 - y0) else math.pi / 2, margin=0.9)
    if island is not None:
        _stools_at(c, island, c.count(2, 3))
    elif counter is not None and c.chance(0.35):
        _stools_at(c, counter, c.count(1, 3))
    if c.chance(0.8):
        c.cabinet(w=(0.6, 0.9), d=(0.6, 0.7), h=(1.8, 2.1))
    if c.chance(0.5):
        c.cabinet(w=(0.6, 1.0), d=(0.35, 0.6), h=(0.85, 1.0))
    if (x1 - x0) * (y1 - y0) > 10 and island is None and c.chance(0.35):
        dining_room(c, small=True)
    if counter is not None and c.chance(0.3):
        c.mounted_near(counter, 'towel', c.rng.uniform(0.3, 0.5), c.rng.uniform(0.4, 0.6), 1.1)
    if c.chance(0.3):
        c.plant()
    if c.chance(0.3):
        c.pictures(1)


def office(c: FurnishContext):
    desk(c, monitor_prob=0.75)
    for _ in range(c.count(1, 2)):
        c.cabinet(w=(0.6, 1.2), d=(0.3, 0.45), h=(1.2, 2.0))
    if c.chance(0.3):
        sofa = c.p.against_wall('sofa', c.size((1.4, 1.8), (0.8, 0.9), (0.75, 0.85)))
        if sofa is not None and c.chance(0.6):
            c.p.on_top(sofa, 'cushion', c.size((0.38, 0.45), (0.35, 0.45), (0.12, 0.18)),
                       0.0, -sofa.size[1] / 2 + 0.25)
    elif c.chance(0.3):
        c.p.against_wall('seating', c.size((0.7, 0.85), (0.7, 0.85), (0.8, 0.95)), corner=True)
    if c.chance(0.2):
        c.p.against_wall('chest_of_drawers', c.size((0.5, 0.9), (0.4, 0.5), (0.6, 0.9)))
    if c.chance(0.5):
        c.plant()
    c.pictures(c.count(0, 2))


def hallway(c: FurnishContext):
    c.pictures(c.count(1, 3))
    if c.chance(0.4):
        c.plant()
    if c.chance(0.4):
        c.cabinet(w=(0.6, 1.2), d=(0.3, 0.4), h=(0.8, 1.0))
    if c.chance(0.2):
        c.p.against_wall('seating', c.size((1.0, 1.5), (0.35, 0.45), (0.42, 0.5)))
    if c.chance(0.15):
        c.p.against_wall('chest_of_drawers', c.size((0.6, 1.0), (0.35, 0.45), (0.7, 0.9)))


_GYM_KINDS = (((0.7, 0.9), (1.6, 2.0), (1.3, 1.5)),    # treadmill
              ((0.45, 0.6), (1.1, 1.4), (0.45, 0.55)),  # bench
              ((0.5, 0.6), (1.0, 1.3), (1.1, 1.3)),     # bike
              ((1.0, 1.5), (0.5, 0.7), (1.5, 2.0)),     # rack
              ((0.5, 0.8), (0.3, 0.5), (0.6, 0.9)))     # dumbbells


def gym(c: FurnishContext):
    for _ in range(c.count(2, 5)):
        w, d, h = _GYM_KINDS[c.rng.integers(len(_GYM_KINDS))]
        size = c.size(w, d, h)
        if c.p.against_wall('gym_equipment', size) is None:
            c.p.free_standing('gym_equipment', size, yaw=float(c.rng.integers(4)) * math.pi / 2,
                              margin=0.4)
    if c.chance(0.4):
        c.p.mounted('tv_monitor', c.rng.uniform(0.9, 1.3), c.rng.uniform(0.55, 0.75), 1.5,
                    depth=0.08)
    if c.chance(0.35):
        c.p.mounted('towel', c.rng.uniform(0.3, 0.6), c.rng.uniform(0.4, 0.7), 1.2)
    if c.chance(0.2):
        c.p.against_wall('seating', c.size((1.0, 1.5), (0.35, 0.45), (0.42, 0.5)))
    if c.chance(0.3):
        c.cabinet(w=(0.5, 1.0), d=(0.35, 0.5), h=(0.9, 1.8))
    if c.chance(0.3):
        c.plant()
    if c.chance(0.3):
        c.pictures(1)
