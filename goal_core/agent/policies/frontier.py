"""Frontier exploration (the classical baseline), the random-goal baseline and PONI's
area potential (the imagination policies' fallback).

Frontiers follow SemExp / PONI: a square closing of the explored and free maps first
(striping holes in seen floor are not frontiers), then free cells with an unknown
4-neighbour, grouped into 8-connected segments. The frontier policy picks the segment
with the best explore_lite utility ``gain * length - cost * geodesic distance``; segments
closer than ``frontier_min_distance_m`` are only used when nothing else is left.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
from scipy import ndimage

from goal_core.agent.config import ExplorationConfig, PolicyConfig
from goal_core.agent.policies.base import Cell, PolicyContext, Proposal
from goal_core.planning.frontier import (close_explored, fill_pockets, frontier_mask,
                                         frontier_segments, near_mask)

_CROSS = ndimage.generate_binary_structure(2, 1)


@dataclass
class FrontierSegments:
    """Frontier segments of the agent's map.

    Attributes:
        labels: (H, W) int segment id per cell (0 = not a frontier).
        length_m: (N,) segment sizes (cells x cell side).
        targets: (N, 2) int (row, col) of each segment's goal cell (nearest its centroid).
        distance_m: (N,) geodesic metres from the agent to each goal cell (inf = unreachable).
    """

    labels: np.ndarray
    length_m: np.ndarray
    targets: np.ndarray
    distance_m: np.ndarray

    def __len__(self) -> int:
        return int(self.length_m.size)


def find_segments(ctx: PolicyContext, explore: ExplorationConfig = ExplorationConfig(),
                  invalid: Optional[np.ndarray] = None) -> FrontierSegments:
    """Closed-map frontier segments of ``ctx`` (blacklisted cells removed)."""
    res = ctx.semantic.geometry.resolution_m
    free, known = close_explored(ctx.free, ctx.known, ctx.occupied, explore.closing_cells)
    if explore.pocket_max_m2 > 0:
        known = fill_pockets(known, int(round(explore.pocket_max_m2 / res ** 2)))
    front = frontier_mask(free, known)
    front &= ~(ctx.invalid if invalid is None else invalid)
    min_cells = max(1, int(round(explore.min_segment_m / res)))
    labels, sizes, targets = frontier_segments(front, min_cells)
    dist = (ctx.distance_from_agent_m[targets[:, 0], targets[:, 1]] if len(targets)
            else np.zeros(0))
    return FrontierSegments(labels, sizes * res, targets, np.asarray(dist, np.float64))


def pick_segment(seg: FrontierSegments, score: np.ndarray,
                 min_distance_m: float) -> Optional[Cell]:
    """Goal cell of the reachable segment with the highest ``score``, preferring those at
    least ``min_distance_m`` away; ties go to the nearer segment."""
    if not len(seg):
        return None
    reach = np.isfinite(seg.distance_m)
    for pool in (reach & (seg.distance_m >= min_distance_m), reach):
        if pool.any():
            order = np.lexsort((seg.distance_m, -np.where(pool, score, -np.inf)))
            k = int(order[0])
            return int(seg.targets[k, 0]), int(seg.targets[k, 1])
    return None


class FrontierPolicy:
    """Go to the frontier segment with the best size-vs-distance utility."""

    name = 'frontier'

    def __init__(self, cfg: PolicyConfig = PolicyConfig(),
                 explore: ExplorationConfig = ExplorationConfig()):
        self.cfg = cfg
        self.explore = explore
        self._source = 'none'
        self._last = None

    def reset(self, target: str, seed: Optional[int] = None) -> None:
        self._source = 'none'
        self._last = None

    def propose(self, ctx: PolicyContext) -> Proposal:
        seg = find_segments(ctx, self.explore)
        return self.choose(ctx, seg, self.utility(ctx, seg))

    def utility(self, ctx: PolicyContext, seg: FrontierSegments) -> np.ndarray:
        """(N,) explore_lite utility of each segment, with the hysteresis bonus."""
        ex = self.explore
        utility = ex.gain_per_m * seg.length_m - ex.cost_per_m * seg.distance_m
        if self._last is not None and len(seg):
            # Hysteresis: the segment next to the last waypoint keeps a bonus, so two
            # similar segments far apart do not make the agent dither between them.
            near = np.hypot(seg.targets[:, 0] - self._last[0], seg.targets[:, 1] - self._last[1])
            res = ctx.semantic.geometry.resolution_m
            utility = utility + np.where(near * res <= ex.stick_radius_m, ex.stick_bonus, 0.0)
        return utility

    def choose(self, ctx: PolicyContext, seg: FrontierSegments, utility: np.ndarray,
               source: str = 'frontier') -> Proposal:
        """The segment of highest ``utility`` (random reachable cell when there is none)."""
        cell = pick_segment(seg, utility, self.cfg.frontier_min_distance_m)
        prop = Proposal(cell, source) if cell is not None else \
            random_reachable(ctx, source='frontier_random')
        self._source = 'frontier' if prop.source == source else prop.source
        self._last = prop.cell
        return prop

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        """A frontier waypoint is stale once no (closed-map) frontier lies within 2 cells."""
        if self._source != 'frontier':
            return False
        return not frontier_near(ctx, cell, self.explore.closing_cells)


def frontier_near(ctx: PolicyContext, cell: Cell, closing_cells: int, radius: int = 2) -> bool:
    """Whether a closed-map frontier cell lies within ``radius`` cells of ``cell``."""
    r, c = cell
    k = radius + closing_cells + 2
    h, w = ctx.free.shape
    r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, h), max(c - k, 0), min(c + k + 1, w)
    occ = ctx.occupied[r0:r1, c0:c1] if ctx.occupied is not None else None
    free, known = close_explored(ctx.free[r0:r1, c0:c1], ctx.known[r0:r1, c0:c1], occ,
                                 closing_cells)
    return near_mask(frontier_mask(free, known), (r - r0, c - c0), radius)


class RandomPolicy:
    """A uniformly random reachable cell of the agent's own map (the "random goal" baseline:
    no preference for unexplored cells; the agent's map is the active window)."""

    name = 'random'

    def __init__(self, cfg: PolicyConfig = PolicyConfig()):
        self.cfg = cfg

    def reset(self, target: str, seed: Optional[int] = None) -> None:
        pass

    def propose(self, ctx: PolicyContext) -> Proposal:
        reach = np.isfinite(ctx.distance_from_agent_m) & ~ctx.invalid
        idx = np.flatnonzero(reach)
        if not idx.size:
            return Proposal(None, 'none')
        k = int(ctx.rng.choice(idx))
        return Proposal(tuple(int(v) for v in np.unravel_index(k, reach.shape)), 'random')

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        return False


def random_reachable(ctx: PolicyContext, source: str) -> Proposal:
    """A random reachable cell, preferring unobserved ones; ``cell=None`` if none is reachable."""
    reach = np.isfinite(ctx.distance_from_agent_m) & ~ctx.invalid
    for pool in (reach & ~ctx.known, reach):
        idx = np.flatnonzero(pool)
        if idx.size:
            k = int(ctx.rng.choice(idx))
            return Proposal(tuple(int(v) for v in np.unravel_index(k, pool.shape)), source)
    return Proposal(None, 'none')


def area_potential(ctx: PolicyContext, seg: FrontierSegments,
                   imagined_free: Optional[np.ndarray],
                   explore: ExplorationConfig = ExplorationConfig()) -> np.ndarray:
    """PONI's area potential of each segment, in [0, 1].

    PONI (Ramakrishnan et al. 2022) scores a frontier by the unexplored floor area reachable
    through it: 4-connected components of *floor and unobserved*, each grown by a 5x5
    kernel, add their area to every frontier segment they touch; the score is that area
    over ``area_norm_m2`` (40 m^2 in the MP3D script), clipped to 1; only the
    ``area_segments`` longest segments get a score. PONI learns to predict this map; here
    the floor comes from the imagined map (``imagined_free``, (H, W) bool) and, without
    one, every unobserved cell counts as floor.
    """
    n = len(seg)
    out = np.zeros(n)
    if n == 0:
        return out
    res = ctx.semantic.geometry.resolution_m
    floor = ~ctx.known if imagined_free is None else (np.asarray(imagined_free, bool)
                                                      & ~ctx.known)
    comps, nc = ndimage.label(floor, structure=_CROSS)
    if nc == 0:
        return out
    comp_area = np.bincount(comps.ravel(), minlength=nc + 1) * res * res
    comp_area[0] = 0.0
    longest = np.argsort(-seg.length_m, kind='stable')[:max(1, explore.area_segments)]
    for k in longest:
        mask = seg.labels == k + 1
        rr, cc = np.nonzero(mask)
        r0, r1 = max(rr.min() - 3, 0), rr.max() + 4
        c0, c1 = max(cc.min() - 3, 0), cc.max() + 4
        grown = ndimage.binary_dilation(mask[r0:r1, c0:c1], structure=np.ones((5, 5), bool))
        touched = np.unique(comps[r0:r1, c0:c1][grown])
        out[k] = comp_area[touched].sum()
    return np.clip(out / explore.area_norm_m2, 0.0, 1.0)
