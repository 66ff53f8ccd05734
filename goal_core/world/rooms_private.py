"""Furnishing rules of the private rooms: bathrooms, bedrooms, closets (and desks)."""

from __future__ import annotations

import math
from typing import Optional

from goal_core.world.furnish_ctx import OPPOSITE, FurnishContext, side_of
from goal_core.world.scene import ObjectInstance


def bathroom(c: FurnishContext):
    x0, y0, x1, y1 = c.p.interior
    area = (x1 - x0) * (y1 - y0)
    wet = []
    if area > 5.0 and c.chance(0.6):
        tub = c.p.against_wall('bathtub', c.size((1.5, 1.7), (0.7, 0.8), (0.5, 0.6)), corner=True)
        wet.append(tub)
    both = 0.5 if c.version >= 3 else 0.3      # v3: more bathrooms with a tub and a shower
    if not [w for w in wet if w is not None] or c.chance(both):
        s = round(float(c.rng.uniform(0.8, 1.0)), 2)
        wet.append(c.p.against_wall('shower', (s, s, round(float(c.rng.uniform(2.0, 2.2)), 2)),
                                    corner=True))
    wet.append(_toilet_and_sink(c))
    for anchor in [w for w in wet if w is not None]:
        if c.chance(0.7):
            c.mounted_near(anchor, 'towel', c.rng.uniform(0.4, 0.7), c.rng.uniform(0.5, 0.8),
                           c.rng.uniform(1.0, 1.3))
    if c.chance(0.3):
        c.cabinet(w=(0.4, 0.6), d=(0.3, 0.4), h=(0.8, 1.8))
    if c.chance(0.15):
        c.plant()
    if c.chance(0.2):
        c.pictures(1)
    if c.chance(0.1):
        c.p.against_wall('clothes', c.size((0.35, 0.5), (0.35, 0.5), (0.4, 0.6)), corner=True)


def _toilet_and_sink(c: FurnishContext) -> Optional[ObjectInstance]:
    """A toilet with a vanity sink beside it (or failing that, within 1.5 m); returns the sink."""
    tsize = c.size((0.38, 0.42), (0.65, 0.72), (0.75, 0.8))
    size = c.size((0.5, 0.9), (0.45, 0.55), (0.8, 0.9))
    toilet = None
    for _ in range(8):
        toilet = c.p.against_wall('toilet', tsize, tries=4)
        if toilet is None:
            continue
        for side in c.rng.permutation([-1, 1]):
            if c.version >= 3 and c.rng.random() < 0.5:
                sink = _vanity_beside(c, toilet, int(side))
            else:
                sink = c.p.beside(toilet, 'sink', size, int(side), gap=c.rng.uniform(0.15, 0.35))
            if sink is not None:
                return sink
        c.p.remove(toilet)
    if toilet is None:
        toilet = c.p.against_wall('toilet', tsize)
    for k in range(24):
        small = (0.45, 0.4, size[2]) if k % 2 else size
        sink = c.p.against_wall('sink', small, tries=1)
        if sink is not None:
            if toilet is None or math.dist(sink.center[:2], toilet.center[:2]) <= 1.5:
                return sink
            c.p.remove(sink)
    if toilet is not None:      # no sink fits near it: no toilet either (toilets sit by sinks)
        c.p.remove(toilet)
    return None


def _vanity_beside(c: FurnishContext, toilet: ObjectInstance, side: int) -> Optional[ObjectInstance]:
    """A vanity counter beside ``toilet`` with a basin on top (version 3); returns the basin."""
    counter = c.p.beside(toilet, 'counter', c.size((0.6, 1.2), (0.48, 0.56), (0.82, 0.9)), side,
                         gap=c.rng.uniform(0.15, 0.35))
    if counter is None:
        return None
    sink = c.p.on_top(counter, 'sink', c.size((0.4, 0.5), (0.35, 0.42), (0.12, 0.18)),
                      c.rng.uniform(-0.15, 0.15) * counter.size[0], 0.0)
    if sink is None:
        c.p.remove(counter)
    return sink


def bedroom(c: FurnishContext):
    single = c.rng.random() < 0.3
    bw = (0.9, 1.0) if single else (1.4, 1.8)
    bed = c.p.against_wall('bed', c.size(bw, (1.95, 2.1), (0.45, 0.6)), tries=24)
    if bed is not None:
        n = 1 if single else c.count(1, 2)
        for k in range(n):
            u = (k + 0.5) / n * bed.size[0] - bed.size[0] / 2
            c.p.on_top(bed, 'cushion', c.size((0.5, 0.65), (0.3, 0.4), (0.12, 0.18)), u,
                       -bed.size[1] / 2 + 0.3)
        if c.chance(0.3):
            c.p.on_top(bed, 'cushion', c.size((0.35, 0.45), (0.35, 0.45), (0.12, 0.18)), 0.0,
                       -bed.size[1] / 2 + 0.6)
        for side in (-1, 1):
            if c.chance(0.85 if not single or side < 0 else 0.3):
                c.p.beside(bed, 'chest_of_drawers', c.size((0.4, 0.55), (0.35, 0.45), (0.5, 0.65)),
                           side, gap=0.05)
        if c.chance(0.35):
            c.p.on_top(bed, 'clothes', c.size((0.4, 0.6), (0.3, 0.5), (0.06, 0.12)),
                       c.rng.uniform(-0.2, 0.2) * bed.size[0], 0.35)
        if c.chance(0.6):
            c.p.mounted('picture', c.rng.uniform(0.6, 1.2), c.rng.uniform(0.4, 0.8),
                        c.rng.uniform(1.3, 1.6), sides=(side_of(bed),))
        if c.chance(0.3):
            c.p.mounted('tv_monitor', c.rng.uniform(0.8, 1.2), c.rng.uniform(0.5, 0.7),
                        c.rng.uniform(1.1, 1.4), depth=0.08, sides=(OPPOSITE[side_of(bed)],))
    if c.chance(0.8):
        c.cabinet(w=(0.8, 2.0), d=(0.55, 0.65), h=(1.9, 2.2))
    if c.chance(0.4):
        dresser = c.p.against_wall('chest_of_drawers', c.size((0.8, 1.4), (0.45, 0.55), (0.8, 1.1)))
        if dresser is not None and c.chance(0.3):
            c.p.on_top(dresser, 'clothes', c.size((0.3, 0.5), (0.3, 0.4), (0.05, 0.1)))
    if c.chance(0.3):
        desk(c)
    if c.chance(0.2):
        c.p.against_wall('seating', c.size((0.7, 0.85), (0.7, 0.85), (0.8, 0.95)), corner=True)
    if c.chance(0.3):
        c.p.free_standing('clothes', c.size((0.4, 0.6), (0.4, 0.6), (0.15, 0.35)))
    if c.chance(0.3):
        c.plant()
    c.pictures(c.count(0, 1))


def desk(c: FurnishContext, monitor_prob: float = 0.4):
    desk = c.p.against_wall('table', c.size((1.0, 1.6), (0.6, 0.8), (0.72, 0.76)))
    if desk is None:
        return None
    c.p.in_front(desk, 'chair', c.size((0.45, 0.55), (0.45, 0.55), (0.85, 1.1)), -0.15,
                 facing_back=True, ignore_anchor=True)
    if c.chance(monitor_prob):
        c.p.on_top(desk, 'tv_monitor', c.size((0.5, 0.7), (0.15, 0.25), (0.35, 0.5)), 0.0,
                   -desk.size[1] / 2 + 0.15)
    return desk


def closet(c: FurnishContext):
    for _ in range(c.count(1, 3)):
        if c.rng.random() < 0.5:
            c.p.against_wall('clothes', c.size((0.8, 1.5), (0.45, 0.6), (1.5, 1.8)))
        else:
            c.p.against_wall('clothes', c.size((0.4, 0.6), (0.4, 0.6), (0.2, 0.5)), corner=True)
    if c.chance(0.5):
        c.cabinet(w=(0.6, 1.2), d=(0.4, 0.6), h=(1.6, 2.2))
    if c.chance(0.4):
        chest = c.p.against_wall('chest_of_drawers', c.size((0.6, 1.0), (0.4, 0.5), (0.7, 1.0)))
        if chest is not None and c.chance(0.4):
            c.p.on_top(chest, 'clothes', c.size((0.3, 0.5), (0.3, 0.4), (0.05, 0.1)))
