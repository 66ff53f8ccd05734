"""Floor plans: a rectangular footprint cut into typed rooms joined by doors.

``plan_layout(rng, cfg)`` draws a footprint, splits it by recursive guillotine cuts
(optionally carving a corridor), types the rooms under adjacency rules (bathrooms and
closets open only onto bedrooms or hallways, the kitchen lies beside the dining or living
room) and places doors on a spanning tree so that every room is reachable.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Tuple

import numpy as np

from goal_core.world.config import HouseConfig
from goal_core.world.scene import Door, Room

logger = logging.getLogger(__name__)

ROOM_KINDS = ('living_room', 'kitchen', 'dining_room', 'bedroom', 'bathroom', 'office',
              'hallway', 'gym', 'closet')
LEAF_KINDS = ('bathroom', 'closet')         # open only onto these hosts:
LEAF_HOSTS = ('bedroom', 'hallway')
KITCHEN_NEIGHBOURS = ('dining_room', 'living_room')

# Preferred floor area (m^2) per kind; outside it the typing pays a log-ratio cost.
_AREA_M2 = {'living_room': (16, 45), 'kitchen': (7, 20), 'dining_room': (9, 22),
            'bedroom': (8, 22), 'bathroom': (3, 9), 'office': (6, 14), 'hallway': (3, 30),
            'gym': (9, 25), 'closet': (1.5, 6)}
_EXTRA_WEIGHTS = {'bedroom': 3.0, 'bathroom': 1.5, 'dining_room': 1.5, 'office': 1.0,
                  'gym': 0.5, 'closet': 1.0}
_EXTRA_MAX = {'bedroom': 5, 'bathroom': 3, 'dining_room': 1, 'office': 2, 'gym': 1, 'closet': 2}
_GOOD_PAIRS = {frozenset(p) for p in (('living_room', 'kitchen'), ('living_room', 'dining_room'),
                                      ('kitchen', 'dining_room'))}

Rect = Tuple[float, float, float, float]  # x0, y0, x1, y1


class LayoutError(RuntimeError):
    """No valid floor plan was found within ``HouseConfig.max_layout_attempts``."""


@dataclass(frozen=True)
class Layout:
    width_m: float
    depth_m: float
    rooms: List[Room]
    doors: List[Door]
    shape: str = 'rect'     # footprint shape (``config.HOUSE_SHAPES``)


@dataclass(frozen=True)
class _Edge:
    """Two rooms sharing a wall segment long enough for a door."""

    a: int
    b: int
    axis: str       # 'x': wall along x at y = fixed; 'y': wall along y at x = fixed
    fixed: float
    lo: float
    hi: float


def plan_layout(rng: np.random.Generator, cfg: HouseConfig) -> Layout:
    """Draw footprint, rooms and doors; retries until the rules hold."""
    for attempt in range(cfg.max_layout_attempts):
        width = _snap(rng.uniform(*cfg.width_range_m), cfg.grid_m)
        depth = _snap(rng.uniform(*cfg.depth_range_m), cfg.grid_m)
        n_rooms = _room_count(rng, width * depth, cfg)
        rects, corridors = _split(rng, (0.0, 0.0, width, depth), n_rooms, cfg)
        edges = _edges(rects, cfg)
        if not _connected(len(rects), edges, set(range(len(rects)))):
            continue
        kinds = _assign_kinds(rng, rects, corridors, edges)
        if kinds is None:
            continue
        rooms = [Room(i, k, *r) for i, (k, r) in enumerate(zip(kinds, rects))]
        doors = _place_doors(rng, rooms, edges, cfg)
        logger.debug('layout after %d attempts: %d rooms, %d doors', attempt + 1,
                     len(rooms), len(doors))
        return Layout(width, depth, rooms, doors)
    raise LayoutError(f'no valid floor plan in {cfg.max_layout_attempts} attempts; '
                      'widen HouseConfig.width_range_m/depth_range_m or lower min_room_side_m')


def _snap(v: float, grid: float) -> float:
    return round(round(v / grid) * grid, 6)


def _room_count(rng, area: float, cfg: HouseConfig) -> int:
    lo, hi = cfg.rooms_range
    n = int(round(area / cfg.m2_per_room + rng.normal(0.0, 1.0)))
    return int(np.clip(n, lo, hi))


def _split(rng, root: Rect, n_rooms: int, cfg: HouseConfig):
    """Guillotine-split ``root`` into up to ``n_rooms`` rectangles; returns (rects, corridor set)."""
    rects: List[Rect] = [root]
    corridors: set = set()
    if n_rooms >= 6 and rng.random() < cfg.hallway_prob:
        carved = _carve_corridor(rng, root, cfg)
        if carved is not None:
            rects = [carved[0], carved[2]] + [carved[1]]
            corridors.add(carved[1])
    while len(rects) < n_rooms:
        candidates = [r for r in rects if r not in corridors and _can_split(r, cfg)]
        if not candidates:
            break
        areas = np.array([(r[2] - r[0]) * (r[3] - r[1]) for r in candidates])
        pick = candidates[rng.choice(len(candidates), p=areas ** 1.5 / (areas ** 1.5).sum())]
        rects.remove(pick)
        rects.extend(_cut(rng, pick, cfg))
    return rects, corridors


def _can_split(r: Rect, cfg: HouseConfig) -> bool:
    return max(r[2] - r[0], r[3] - r[1]) >= 2 * cfg.min_room_side_m


def _cut(rng, r: Rect, cfg: HouseConfig) -> Tuple[Rect, Rect]:
    x0, y0, x1, y1 = r
    w, d = x1 - x0, y1 - y0
    along_x = w > d if abs(w - d) > 0.5 else rng.random() < 0.5
    if along_x and w < 2 * cfg.min_room_side_m:
        along_x = False
    if not along_x and d < 2 * cfg.min_room_side_m:
        along_x = True
    length = w if along_x else d
    lo = max(cfg.min_room_side_m, 0.3 * length)
    hi = min(length - cfg.min_room_side_m, 0.7 * length)
    t = _snap(rng.uniform(lo, hi) if hi > lo else length / 2, cfg.grid_m)
    if along_x:
        return (x0, y0, x0 + t, y1), (x0 + t, y0, x1, y1)
    return (x0, y0, x1, y0 + t), (x0, y0 + t, x1, y1)


def _carve_corridor(rng, r: Rect, cfg: HouseConfig) -> Optional[Tuple[Rect, Rect, Rect]]:
    """Split ``r`` across its long side into (A, corridor, B)."""
    x0, y0, x1, y1 = r
    along_x = (x1 - x0) >= (y1 - y0)      # corridor runs along the short side, cutting the long one
    length = (x1 - x0) if along_x else (y1 - y0)
    cw = _snap(rng.uniform(*cfg.hallway_width_range_m), cfg.grid_m)
    lo, hi = cfg.min_room_side_m * 1.5, length - cfg.min_room_side_m * 1.5 - cw
    if hi <= lo:
        return None
    t = _snap(rng.uniform(lo, hi), cfg.grid_m)
    if along_x:
        return (x0, y0, x0 + t, y1), (x0 + t, y0, x0 + t + cw, y1), (x0 + t + cw, y0, x1, y1)
    return (x0, y0, x1, y0 + t), (x0, y0 + t, x1, y0 + t + cw), (x0, y0 + t + cw, x1, y1)


def _edges(rects: List[Rect], cfg: HouseConfig) -> List[_Edge]:
    need = cfg.door_width_m + 2 * (cfg.door_corner_clearance_m + cfg.wall_thickness_m)
    out = []
    for i, a in enumerate(rects):
        for j in range(i + 1, len(rects)):
            b = rects[j]
            for axis, fa, fb, (alo, ahi), (blo, bhi) in (
                    ('y', a[2], b[0], (a[1], a[3]), (b[1], b[3])),
                    ('y', a[0], b[2], (a[1], a[3]), (b[1], b[3])),
                    ('x', a[3], b[1], (a[0], a[2]), (b[0], b[2])),
                    ('x', a[1], b[3], (a[0], a[2]), (b[0], b[2]))):
                lo, hi = max(alo, blo), min(ahi, bhi)
                if abs(fa - fb) < 1e-6 and hi - lo >= need:
                    out.append(_Edge(i, j, axis, fa, lo, hi))
    return out


def _connected(n: int, edges: List[_Edge], nodes: set) -> bool:
    """Whether ``nodes`` are connected using only edges inside ``nodes``."""
    return _connected_nbrs(_neighbours(n, edges), nodes)


def _neighbours(n: int, edges: List[_Edge]) -> Dict[int, set]:
    nbrs: Dict[int, set] = {i: set() for i in range(n)}
    for e in edges:
        nbrs[e.a].add(e.b)
        nbrs[e.b].add(e.a)
    return nbrs


def _connected_nbrs(nbrs: Dict[int, set], nodes: set) -> bool:
    if not nodes:
        return True
    start = next(iter(nodes))
    seen, stack = {start}, [start]
    while stack:
        for q in nbrs[stack.pop()]:
            if q in nodes and q not in seen:
                seen.add(q)
                stack.append(q)
    return seen == nodes


def _program(rng, n_free: int, extra_weights: Dict[str, float] = None,
             extra_max: Dict[str, int] = None) -> List[str]:
    """The multiset of room kinds for ``n_free`` non-corridor rooms (extras drawn by
    ``extra_weights`` up to ``extra_max`` each; defaults: the version-2 tables)."""
    extra_weights = extra_weights or _EXTRA_WEIGHTS
    extra_max = extra_max or _EXTRA_MAX
    if n_free <= 3:
        base = ['living_room', 'kitchen', 'bedroom'] if rng.random() < 0.5 else \
            ['living_room', 'bedroom', 'bathroom']
        return base[:n_free]
    kinds = ['living_room', 'kitchen', 'bedroom', 'bathroom']
    counts: Dict[str, int] = {k: 0 for k in extra_weights}
    while len(kinds) < n_free:
        names = [k for k in extra_weights if counts[k] < extra_max[k]]
        if not names:
            raise LayoutError(f'no room kinds left for {n_free} rooms; raise the extra caps')
        w = np.array([extra_weights[k] for k in names])
        k = names[rng.choice(len(names), p=w / w.sum())]
        counts[k] += 1
        kinds.append(k)
    return kinds


def _assign_kinds(rng, rects: List[Rect], corridors: set, edges: List[_Edge], program=None,
                  extra_cost=None):
    """Type the rooms: hill-climb over swaps of a size-sorted assignment; None if rules fail.

    ``program(rng, areas_m2 of the non-corridor rooms) -> kinds`` draws the room kinds
    (default: ``_program`` by count only); ``extra_cost(kinds) -> float`` adds soft terms
    to the typing cost (version 3: zoning)."""
    free = [i for i, r in enumerate(rects) if r not in corridors]
    kinds: List[str] = ['hallway' if r in corridors else '' for r in rects]
    program = program(rng, [_rect_area(rects[i]) for i in free]) if program else \
        _program(rng, len(free))
    areas = {i: (rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1]) for i in free}
    order = sorted(free, key=lambda i: -areas[i] * rng.uniform(0.8, 1.25))
    mean_area = {k: np.mean(_AREA_M2[k]) for k in ROOM_KINDS}
    for i, k in zip(order, sorted(program, key=lambda k: -mean_area[k])):
        kinds[i] = k
    nbrs = _neighbours(len(rects), edges)
    total = (lambda k: _kind_cost(k, rects, nbrs) + extra_cost(k)) if extra_cost else \
        (lambda k: _kind_cost(k, rects, nbrs))
    cost = total(kinds)
    for _ in range(40 * len(free)):
        if len(free) < 2:
            break
        a, b = rng.choice(free, size=2, replace=False)
        if kinds[a] == kinds[b]:
            continue
        kinds[a], kinds[b] = kinds[b], kinds[a]
        c = total(kinds)
        if c <= cost:
            cost = c
        else:
            kinds[a], kinds[b] = kinds[b], kinds[a]
    return kinds if cost < 100.0 else None


def _rect_area(r: Rect) -> float:
    return (r[2] - r[0]) * (r[3] - r[1])


def area_misfit(kind: str, area_m2: float) -> float:
    """Log-ratio of ``area_m2`` to the kind's preferred area range (0 inside it)."""
    lo, hi = _AREA_M2[kind]
    return math.log(lo / area_m2) if area_m2 < lo else math.log(area_m2 / hi) if area_m2 > hi else 0.0


def _kind_cost(kinds: List[str], rects: List[Rect], nbrs: Dict[int, set]) -> float:
    cost = 0.0
    for i, k in enumerate(kinds):
        lo, hi = _AREA_M2[k]
        area = (rects[i][2] - rects[i][0]) * (rects[i][3] - rects[i][1])
        cost += abs(math.log(area / lo)) if area < lo else abs(math.log(area / hi)) if area > hi else 0
        if k in LEAF_KINDS and not any(kinds[j] in LEAF_HOSTS for j in nbrs[i]):
            cost += 100.0
        if k == 'kitchen' and not any(kinds[j] in KITCHEN_NEIGHBOURS for j in nbrs[i]):
            cost += 100.0
    core = {i for i, k in enumerate(kinds) if k not in LEAF_KINDS}
    if not _connected_nbrs(nbrs, core):
        cost += 100.0
    return cost


def _pair_cost(a: str, b: str) -> float:
    if frozenset((a, b)) in _GOOD_PAIRS or 'hallway' in (a, b):
        return 0.0
    if 'living_room' in (a, b):
        return 0.5
    if {a, b} & {'kitchen'} or a == b == 'bedroom':
        return 3.0
    return 1.5


def _place_doors(rng, rooms: List[Room], edges: List[_Edge], cfg: HouseConfig) -> List[Door]:
    kinds = [r.kind for r in rooms]
    core = [e for e in edges if kinds[e.a] not in LEAF_KINDS and kinds[e.b] not in LEAF_KINDS]
    # Corridor junctions first, so the corridors form one network (version 3).
    weighted = sorted(core, key=lambda e: _pair_cost(kinds[e.a], kinds[e.b]) + rng.random()
                      - 10.0 * (kinds[e.a] == kinds[e.b] == 'hallway'))
    parent = list(range(len(rooms)))

    def find(u):
        while parent[u] != u:
            parent[u] = parent[parent[u]]
            u = parent[u]
        return u

    chosen = []
    for e in weighted:
        ra, rb = find(e.a), find(e.b)
        if ra != rb:
            parent[ra] = rb
            chosen.append(e)
        elif _pair_cost(kinds[e.a], kinds[e.b]) <= 0.5 and rng.random() < cfg.extra_door_prob:
            chosen.append(e)
    for i, k in enumerate(kinds):
        if k in LEAF_KINDS:
            hosts = [e for e in edges if i in (e.a, e.b)
                     and kinds[e.b if e.a == i else e.a] in LEAF_HOSTS]
            chosen.append(hosts[rng.integers(len(hosts))])
    return [_door_on(rng, e, kinds, cfg) for e in chosen]


def _door_on(rng, e: _Edge, kinds: List[str], cfg: HouseConfig) -> Door:
    if kinds[e.a] == kinds[e.b] == 'hallway':   # corridor junction: a full-width opening
        mid = round((e.lo + e.hi) / 2, 4)
        center = (mid, e.fixed) if e.axis == 'x' else (e.fixed, mid)
        return Door((e.a, e.b), (round(center[0], 4), round(center[1], 4)),
                    round(e.hi - e.lo - cfg.wall_thickness_m, 4), e.axis)
    width = cfg.door_width_m
    if frozenset((kinds[e.a], kinds[e.b])) in _GOOD_PAIRS and rng.random() < cfg.wide_opening_prob:
        width = _snap(rng.uniform(1.2, 1.6), cfg.grid_m)
    margin = cfg.door_corner_clearance_m + cfg.wall_thickness_m
    width = min(width, e.hi - e.lo - 2 * margin)
    lo, hi = e.lo + margin + width / 2, e.hi - margin - width / 2
    along = _snap(rng.uniform(lo, hi), cfg.grid_m / 2) if hi > lo else (e.lo + e.hi) / 2
    along = float(np.clip(along, lo, hi))
    center = (along, e.fixed) if e.axis == 'x' else (e.fixed, along)
    return Door((e.a, e.b), (round(center[0], 4), round(center[1], 4)), round(width, 4), e.axis)
