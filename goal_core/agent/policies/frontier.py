"""Nearest-frontier exploration (the classical baseline) and the frontier fallback."""

from __future__ import annotations

import numpy as np

from goal_core.agent.config import PolicyConfig
from goal_core.agent.policies.base import Cell, PolicyContext, Proposal
from goal_core.planning.frontier import frontier_mask, frontier_targets, near_mask, nearest_cell


class FrontierPolicy:
    """Go to the geodesically nearest frontier beyond ``frontier_min_distance_m``."""

    name = 'frontier'

    def __init__(self, cfg: PolicyConfig = PolicyConfig()):
        self.cfg = cfg

    def reset(self, target: str) -> None:
        pass

    def frontiers(self, ctx: PolicyContext) -> np.ndarray:
        front = frontier_mask(ctx.free, ctx.known, self.cfg.frontier_min_cluster_cells)
        return front & ~ctx.invalid

    def propose(self, ctx: PolicyContext) -> Proposal:
        front = self.frontiers(ctx)
        targets = frontier_targets(front, self.cfg.frontier_min_cluster_cells)
        reach = np.isfinite(ctx.distance_from_agent_m)
        # Cluster mid-points first; any frontier cell when no mid-point is reachable.
        cell = nearest_cell(targets & reach, ctx.distance_from_agent_m,
                            self.cfg.frontier_min_distance_m)
        if cell is None:
            cell = nearest_cell(front, ctx.distance_from_agent_m, self.cfg.frontier_min_distance_m)
        if cell is None:
            return random_reachable(ctx, source='frontier')
        return Proposal(cell, 'frontier')

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        """The waypoint no longer has a frontier within 2 cells (computed on a window)."""
        r, c = cell
        k = 4
        h, w = ctx.free.shape
        r0, r1, c0, c1 = max(r - k, 0), min(r + k + 1, h), max(c - k, 0), min(c + k + 1, w)
        win = frontier_mask(ctx.free[r0:r1, c0:c1], ctx.known[r0:r1, c0:c1])
        return not near_mask(win, (r - r0, c - c0), 2)


class RandomPolicy:
    """A uniformly random reachable, unobserved cell (the "random goal" baseline)."""

    name = 'random'

    def __init__(self, cfg: PolicyConfig = PolicyConfig()):
        self.cfg = cfg

    def reset(self, target: str) -> None:
        pass

    def propose(self, ctx: PolicyContext) -> Proposal:
        return random_reachable(ctx, source='random')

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
