"""Version-3 floor plans: MP3D-scale houses of rectangular wings joined by corridors.

``plan_wings_layout(rng, cfg)`` draws

1. a footprint area (log-normal, ``HouseConfig.footprint_area_*``) and a shape from
   ``HouseConfig.shape_weights``: a *main wing* along x with *arms* (perpendicular wings)
   on its long sides -- L (one arm at an end), T (one in the middle), U (both ends, one
   side), H (both ends, both sides), E (ends and middle, one side), Z (opposite ends,
   opposite sides), cross (middle, both sides) or a plain rectangle;
2. a corridor along every wing: double-loaded (rooms on both sides) in wide wings, along
   one side in narrow ones; an arm's corridor runs on through the main wing's room strip
   (a *spur*) to the main corridor, so the corridors form one tree. A corridor stops short
   of a wing's end (``end_room_prob``) at a room spanning the whole wing, or runs to the
   outer wall (a dead end). Short arms get no corridor; their rooms open onto the rooms
   (or corridor) of the main wing;
3. *blocks* (the strips beside each corridor, cut by the spurs, and the wing ends), each
   cut into rooms by guillotine cuts, so some rooms lie behind others and are reached only
   through them;
4. room kinds by ``layout``'s rules (bathrooms and closets open onto a bedroom or hallway,
   the kitchen beside the dining or living room) and doors on a spanning tree
   (``layout._place_doors``); corridor junctions are full-width openings.

Every coordinate is on the ``grid_m`` grid; the house is shifted so that its bounding box
starts at (0, 0).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import List, Optional

import numpy as np

from goal_core.world.config import HouseConfig
from goal_core.world.layout import (Layout, LayoutError, Rect, _assign_kinds, _can_split,
                                    _connected, _cut, _edges, _place_doors, _program, _snap,
                                    area_misfit)
from goal_core.world.scene import Room

logger = logging.getLogger(__name__)

STRIP_MIN_M = 3.0          # room depth on each side of a double-loaded corridor
ARM_GAP_M = 3.0            # outer wall between two arms on the same side
MID_CLEARANCE_M = 2.5      # a middle arm stays this far from the main wing's ends
ARM_CORRIDOR_MIN_M = 5.5   # shorter arms get no corridor of their own
END_ROOM_RANGE_M = (2.5, 4.5)

# Extra room kinds beyond living room, kitchen, bedroom and bathroom (weights, caps).
_EXTRA_WEIGHTS = {'bedroom': 3.0, 'bathroom': 2.0, 'closet': 1.5, 'dining_room': 1.5,
                  'office': 1.0, 'gym': 0.5, 'living_room': 0.5}
_EXTRA_MAX = {'bedroom': 8, 'bathroom': 6, 'closet': 5, 'dining_room': 1, 'office': 3,
              'gym': 1, 'living_room': 1}


@dataclass(frozen=True)
class _Arm:
    side: int      # +1: on the main wing's north side (y = T), -1: south (y = 0)
    at: str        # 'start' (x = 0), 'end' (x = L) or 'mid'


def _arms_of(rng, shape: str) -> List[_Arm]:
    s = 1 if rng.random() < 0.5 else -1
    end = 'start' if rng.random() < 0.5 else 'end'
    other = 'end' if end == 'start' else 'start'
    return {'rect': [], 'L': [_Arm(s, end)], 'T': [_Arm(s, 'mid')],
            'U': [_Arm(s, 'start'), _Arm(s, 'end')],
            'H': [_Arm(1, 'start'), _Arm(1, 'end'), _Arm(-1, 'start'), _Arm(-1, 'end')],
            'E': [_Arm(s, 'start'), _Arm(s, 'mid'), _Arm(s, 'end')],
            'Z': [_Arm(s, end), _Arm(-s, other)],
            'cross': [_Arm(1, 'mid'), _Arm(-1, 'mid')]}[shape]


def _footprint_area(rng, cfg: HouseConfig) -> float:
    lo, hi = cfg.footprint_area_range_m2
    a = cfg.footprint_area_median_m2 * math.exp(cfg.footprint_area_sigma * rng.normal())
    return float(np.clip(a, lo, hi))


def _pick_shape(rng, cfg: HouseConfig) -> str:
    names = [s for s, _ in cfg.shape_weights]
    w = np.array([w for _, w in cfg.shape_weights], dtype=float)
    return names[rng.choice(len(names), p=w / w.sum())]


def _corridor_offset(rng, width: float, cw: float) -> float:
    """Offset of a corridor of width ``cw`` across a wing of ``width``: double-loaded
    when both strips can be ``STRIP_MIN_M`` deep, else along one side."""
    if width - cw >= 2 * STRIP_MIN_M - 1e-6:
        return float(rng.uniform(STRIP_MIN_M, max(STRIP_MIN_M, width - STRIP_MIN_M - cw)))
    return 0.0 if rng.random() < 0.5 else width - cw


@dataclass
class _Plan:
    corridors: List[Rect]
    blocks: List[Rect]
    area_m2: float


def _wing_plan(rng, shape: str, area: float, cfg: HouseConfig) -> Optional[_Plan]:
    """Corridors and room blocks of one shape, or None when the draw does not fit."""
    g = cfg.grid_m
    arms = _arms_of(rng, shape)
    wlo, whi = cfg.wing_width_range_m
    whi = max(wlo, min(whi, 5.0 + area / 60.0))     # small houses have narrow wings
    if not arms:    # a plain rectangle: wider, at most 3.5 times as long as wide
        wlo, whi = max(wlo, math.sqrt(area / 3.5)), max(whi, math.sqrt(area / 1.6))
    tm = _snap(rng.uniform(wlo, whi), g)
    ta = [_snap(rng.uniform(wlo, whi), g) for _ in arms]
    if shape == 'cross':
        ta[1] = ta[0]
    # Main wing length: long enough for its arms side by side, the rest of the area
    # shared by the arms.
    need = 1.2 * tm
    for side in (1, -1):
        on = [(a, w) for a, w in zip(arms, ta) if a.side == side]
        need = max(need, sum(w for _, w in on) + ARM_GAP_M * (len(on) - 1)
                   + 2 * MID_CLEARANCE_M * any(a.at == 'mid' for a, _ in on))
    most = (area - cfg.min_arm_length_m * sum(ta)) / tm
    if most < need:
        return None
    lm = _snap(float(np.clip(rng.uniform(0.35, 0.65) * area / tm if arms else area / tm,
                             need, most)), g)
    share = rng.uniform(0.7, 1.3, len(arms))
    rest = area - lm * tm
    la = [_snap(rest * f / share.sum() / w, g) for f, w in zip(share, ta)]
    if any(v < cfg.min_arm_length_m for v in la):
        return None
    # Arm positions along the main wing.
    ax0 = []
    for arm, w in zip(arms, ta):
        ax0.append(0.0 if arm.at == 'start' else lm - w if arm.at == 'end' else None)
    for i, arm in enumerate(arms):
        if arm.at != 'mid':
            continue
        same = [(ax0[j], ax0[j] + ta[j]) for j, a in enumerate(arms) if a.side == arm.side and j != i]
        lo = max([MID_CLEARANCE_M] + [b + ARM_GAP_M for _, b in same if b <= lm / 2 + 1e-6])
        hi = min([lm - MID_CLEARANCE_M] + [a - ARM_GAP_M for a, _ in same if a >= lm / 2 - 1e-6]) - ta[i]
        if hi < lo:
            return None
        ax0[i] = _snap(rng.uniform(lo, hi), g)
    if shape == 'cross':
        ax0[1] = ax0[0]
    for side in (1, -1):
        spans = sorted((ax0[i], ax0[i] + ta[i]) for i, a in enumerate(arms) if a.side == side)
        for (a0, a1), (b0, b1) in zip(spans, spans[1:]):
            if b0 - a1 < ARM_GAP_M - 1e-6:
                return None
    # Main corridor across y, arm corridors (spurs) across x.
    cw = _snap(rng.uniform(*cfg.corridor_width_range_m), g)
    yc0 = _snap(_corridor_offset(rng, tm, cw), g)
    yc1 = round(yc0 + cw, 6)
    corridors, blocks, spurs = [], [], []
    for arm, x0, w, length in zip(arms, ax0, ta, la):
        x1 = round(x0 + w, 6)
        base, far = (tm, tm + length) if arm.side > 0 else (0.0, -length)
        if length < ARM_CORRIDOR_MIN_M:
            blocks.append(_rect(x0, base, x1, far))
            continue
        acw = _snap(rng.uniform(*cfg.corridor_width_range_m), g)
        cx0 = round(x0 + _snap(_corridor_offset(rng, w, acw), g), 6)
        cx1 = round(cx0 + acw, 6)
        e = 0.0
        if rng.random() < cfg.end_room_prob:
            e = _snap(rng.uniform(*END_ROOM_RANGE_M), g)
            if length - e < 2.0:
                e = 0.0
        end = round(far - arm.side * e, 6)
        spur = _rect(cx0, yc1 if arm.side > 0 else yc0, cx1, end)
        corridors.append(spur)
        spurs.append((arm.side, cx0, cx1))
        blocks += [_rect(x0, base, cx0, end), _rect(cx1, base, x1, end)]
        if e > 0:
            blocks.append(_rect(x0, end, x1, far))
    # Main corridor extent: covers every spur, stops short of an end for an end room.
    u0 = _snap(rng.uniform(*END_ROOM_RANGE_M), g) if rng.random() < cfg.end_room_prob else 0.0
    u1 = lm - _snap(rng.uniform(*END_ROOM_RANGE_M), g) if rng.random() < cfg.end_room_prob else lm
    if spurs:
        first, last = min(s[1] for s in spurs), max(s[2] for s in spurs)
        u0 = first if first < u0 or first - u0 < cfg.min_room_side_m else u0
        u1 = last if last > u1 or u1 - last < cfg.min_room_side_m else u1
    u0 = 0.0 if u0 < cfg.min_room_side_m else round(u0, 6)
    u1 = lm if lm - u1 < cfg.min_room_side_m else round(u1, 6)
    corridors.insert(0, _rect(u0, yc0, u1, yc1))
    blocks += [_rect(0.0, 0.0, u0, tm), _rect(u1, 0.0, lm, tm)]
    for side, y0, y1 in ((-1, 0.0, yc0), (1, yc1, tm)):
        cuts = sorted((a, b) for s, a, b in spurs if s == side)
        start = u0
        for a, b in cuts:
            blocks.append(_rect(start, y0, a, y1))
            start = b
        blocks.append(_rect(start, y0, u1, y1))
    blocks = [b for b in blocks if b[2] - b[0] > 1e-6 and b[3] - b[1] > 1e-6]
    if any(min(b[2] - b[0], b[3] - b[1]) < cfg.min_room_side_m - 1e-6 for b in blocks):
        return None
    total = lm * tm + sum(w * v for w, v in zip(ta, la))
    return _Plan(corridors, blocks, total)


def _rect(x0, y0, x1, y1) -> Rect:
    return (round(min(x0, x1), 6), round(min(y0, y1), 6), round(max(x0, x1), 6),
            round(max(y0, y1), 6))


def _area(r: Rect) -> float:
    return (r[2] - r[0]) * (r[3] - r[1])


def _room_count(rng, free_area: float, n_corridors: int, cfg: HouseConfig) -> int:
    """Rooms besides the corridors: ``free_area / m2_per_room`` plus noise, so that the
    total (corridors included) lies in ``rooms_range``."""
    lo, hi = cfg.rooms_range
    n = round(free_area / cfg.m2_per_room + rng.normal(0.0, 1.5)) + n_corridors
    return int(np.clip(n, lo, hi)) - n_corridors


def _fill_blocks(rng, blocks: List[Rect], n_rooms: int, cfg: HouseConfig) -> List[Rect]:
    """Cut the blocks into about ``n_rooms`` rooms (at least one per block)."""
    counts = [1] * len(blocks)
    for _ in range(max(0, n_rooms - len(blocks))):
        score = np.array([_area(b) / c * rng.uniform(0.7, 1.3) for b, c in zip(blocks, counts)])
        counts[int(np.argmax(score))] += 1
    rooms: List[Rect] = []
    for block, n in zip(blocks, counts):
        pieces = [block]
        while len(pieces) < n:
            cand = [p for p in pieces if _can_split(p, cfg)]
            if not cand:
                break
            areas = np.array([_area(p) for p in cand])
            pick = cand[rng.choice(len(cand), p=areas ** 1.5 / (areas ** 1.5).sum())]
            pieces.remove(pick)
            pieces.extend(_cut(rng, pick, cfg))
        rooms += pieces
    return rooms


def _program_v3(rng, areas: List[float]) -> List[str]:
    """Room kinds for non-corridor rooms of ``areas`` (m^2): living room, kitchen, bedroom
    and bathroom first, then one extra kind per remaining room, drawn by ``_EXTRA_WEIGHTS``
    times how well the room's size suits the kind (a 28 m^2 room is rarely a bathroom)."""
    if len(areas) <= 3:
        return _program(rng, len(areas))
    left = sorted(areas, reverse=True)
    kinds = ['living_room', 'kitchen', 'bedroom', 'bathroom']
    for k in kinds:      # the rooms these take: the best fit for each
        left.remove(min(left, key=lambda a: area_misfit(k, a) + 1e-3 * abs(a - left[0])))
    counts = {k: 0 for k in _EXTRA_WEIGHTS}
    for a in left:
        names = [k for k in _EXTRA_WEIGHTS if counts[k] < _EXTRA_MAX[k]]
        if not names:
            raise LayoutError(f'no room kinds left for {len(areas)} rooms; raise the caps')
        w = np.array([_EXTRA_WEIGHTS[k] * math.exp(-3.0 * area_misfit(k, a)) for k in names])
        k = names[rng.choice(len(names), p=w / w.sum())]
        counts[k] += 1
        kinds.append(k)
    return kinds


def _hops(n: int, edges) -> np.ndarray:
    """(n, n) fewest shared-wall steps between rooms (n + 1 where unreachable)."""
    nbrs = [[] for _ in range(n)]
    for e in edges:
        nbrs[e.a].append(e.b)
        nbrs[e.b].append(e.a)
    out = np.full((n, n), n + 1, dtype=np.int32)
    for s0 in range(n):
        out[s0, s0] = 0
        frontier, d = [s0], 0
        while frontier:
            d += 1
            nxt = []
            for u in frontier:
                for q in nbrs[u]:
                    if out[s0, q] > d:
                        out[s0, q] = d
                        nxt.append(q)
            frontier = nxt
    return out


PUBLIC_KINDS = ('living_room', 'kitchen', 'dining_room')
PRIVATE_KINDS = ('bedroom', 'bathroom', 'closet')


def _zoning_cost(hops: np.ndarray, weight: float = 0.5):
    """Soft zoning for the room typing: the living room, kitchen and dining room close
    together (a day zone), every bathroom near a bedroom, bedrooms near each other (a
    night zone). Counted in shared-wall steps beyond the first."""
    rows = hops.tolist()     # plain ints: this runs a few hundred times per house

    def cost(kinds: List[str]) -> float:
        public, beds, baths = [], [], []
        seen = set()
        for i, k in enumerate(kinds):
            if k in PUBLIC_KINDS and k not in seen:
                seen.add(k)
                public.append(i)
            elif k == 'bedroom':
                beds.append(i)
            elif k == 'bathroom':
                baths.append(i)
        c = 0.0
        for a in range(len(public)):
            ra = rows[public[a]]
            for b in public[a + 1:]:
                c += max(0, ra[b] - 1)
        if beds:
            for i in baths:
                r = rows[i]
                c += 0.5 * max(0, min(r[j] for j in beds) - 2)
            if len(beds) > 1:
                for i in beds:
                    r = rows[i]
                    c += 0.5 * max(0, min(r[j] for j in beds if j != i) - 2)
        return weight * c
    return cost


def plan_wings_layout(rng: np.random.Generator, cfg: HouseConfig) -> Layout:
    """Draw a version-3 plan (module docstring); retries until the rules hold."""
    for attempt in range(cfg.max_layout_attempts):
        area = _footprint_area(rng, cfg)
        plan, shape = None, 'rect'
        for k in range(12):     # a shape that does not fit the area gets three tries
            shape = _pick_shape(rng, cfg) if k % 3 == 0 else shape
            plan = _wing_plan(rng, shape, area, cfg)
            if plan is not None:
                break
        if plan is None:
            shape = 'rect'
            plan = _wing_plan(rng, shape, area, cfg)
            if plan is None:
                continue
        n_free = _room_count(rng, sum(_area(b) for b in plan.blocks), len(plan.corridors), cfg)
        rects = plan.corridors + _fill_blocks(rng, plan.blocks, n_free, cfg)
        if not cfg.rooms_range[0] <= len(rects) <= cfg.rooms_range[1]:
            continue    # more blocks than rooms allowed (or blocks too small to cut)
        ox, oy = min(r[0] for r in rects), min(r[1] for r in rects)
        rects = [(round(r[0] - ox, 6), round(r[1] - oy, 6), round(r[2] - ox, 6),
                  round(r[3] - oy, 6)) for r in rects]
        corridors = set(rects[:len(plan.corridors)])
        edges = _edges(rects, cfg)
        if not _connected(len(rects), edges, set(range(len(rects)))):
            continue
        kinds = _assign_kinds(rng, rects, corridors, edges, program=_program_v3,
                              extra_cost=_zoning_cost(_hops(len(rects), edges)))
        if kinds is None:
            continue
        rooms = [Room(i, k, *r) for i, (k, r) in enumerate(zip(kinds, rects))]
        doors = _place_doors(rng, rooms, edges, cfg)
        width = round(max(r[2] for r in rects), 6)
        depth = round(max(r[3] for r in rects), 6)
        logger.debug('%s plan after %d attempts: %.0f m^2, %d rooms, %d doors', shape,
                     attempt + 1, plan.area_m2, len(rooms), len(doors))
        return Layout(width, depth, rooms, doors, shape=shape)
    raise LayoutError(f'no valid version-3 floor plan in {cfg.max_layout_attempts} attempts; '
                      'widen HouseConfig.footprint_area_range_m2 or lower min_room_side_m')


def corridor_length_m(room: Room) -> float:
    """Length of a corridor room (its long side)."""
    return max(room.x1 - room.x0, room.y1 - room.y0)

