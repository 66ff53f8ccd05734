"""GOAL's waypoint policy: imagine the full map, go to the argmax of the target channel.

Also serves the ablations (``goal_no_llm``, ``independent_coupling``: the same class with
other weights), the prior-only baseline and the oracle (an imaginer that returns the true
map). Confidence is judged on the chosen cell: its imagined target probability must reach
the threshold (``PolicyConfig.confidence_threshold``, else the imaginer's calibrated
``waypoint_threshold``). Otherwise the waypoint is the frontier segment with the highest
PONI area potential computed on the imagined floor (the official GOAL fallback). With a
smoothing sigma (``PolicyConfig.waypoint_smoothing_m``, else the imaginer's
``waypoint_smoothing_m``) the argmax is taken on the Gaussian-smoothed target channel, as
``Imaginer.imagine`` does for its own waypoint.
"""

from __future__ import annotations

import logging
import time
from typing import Optional

import numpy as np
from scipy import ndimage

from goal_core.agent.config import ExplorationConfig, PolicyConfig
from goal_core.agent.policies.base import Cell, PolicyContext, Proposal
from goal_core.agent.policies.frontier import (FrontierPolicy, area_potential, find_segments,
                                               frontier_near, pick_segment, random_reachable)
from goal_core.imagination.smoothing import smooth_sparse
from goal_core.maps import FREE_CHANNEL

logger = logging.getLogger(__name__)

# Ties in the target probability are broken toward the agent: score = p - TIE_PER_M * d.
TIE_PER_M = 1e-4
# Imagination may place the target this far beyond sensor range of any pose so far (the
# agent's active window grows by it): 5 m + 7 m = 12 m, the half-side of the official GOAL
# 480 x 480 local map at 5 cm.
IMAGINATION_MARGIN_M = 7.0


class ImaginationPolicy:
    """Waypoint = argmax of the imagined target channel over reachable, unobserved,
    valid cells; frontier fallback when the imaginer is not confident."""

    def __init__(self, imaginer, name: str = 'goal', cfg: PolicyConfig = PolicyConfig(),
                 explore: ExplorationConfig = ExplorationConfig()):
        self.imaginer = imaginer
        self.name = name
        self.cfg = cfg
        self.explore = explore
        self.window_margin_m = IMAGINATION_MARGIN_M
        self._last_source = 'none'
        self._memo = None

    def reset(self, target: str, seed: Optional[int] = None) -> None:
        self._last_source = 'none'
        self._memo = None
        reseed = getattr(self.imaginer, 'reseed', None)
        if seed is not None and reseed is not None:
            reseed(seed)

    def propose(self, ctx: PolicyContext) -> Proposal:
        t0 = time.perf_counter()
        result, fresh = self.imagine_cached(ctx)
        elapsed = time.perf_counter() - t0 if fresh else 0.0
        cell = self.choose_cell(result.target_prob, ctx)
        if cell is not None and not self._confident(result, cell):
            cell = None
        if cell is None:
            prop = self.fallback(ctx, result.imagined)
            prop.imagined, prop.target_prob, prop.elapsed_s = (result.imagined,
                                                               result.target_prob, elapsed)
        else:
            prop = Proposal(cell, 'imagination', result.imagined, result.target_prob, elapsed)
        self._last_source = prop.source
        return prop

    def fallback(self, ctx: PolicyContext, imagined) -> Proposal:
        """The frontier segment with the highest area potential on the imagined floor."""
        seg = find_segments(ctx, self.explore)
        floor = None
        if imagined is not None:
            floor = np.asarray(imagined.data[FREE_CHANNEL]) > 0.5
            if not (floor & ~ctx.known).any():
                floor = None                      # nothing imagined: all unknown counts
        score = area_potential(ctx, seg, floor, self.explore)
        cell = pick_segment(seg, score, self.cfg.frontier_min_distance_m)
        if cell is None:
            return random_reachable(ctx, source='frontier_random')
        return Proposal(cell, 'area_potential')

    def imagine_cached(self, ctx: PolicyContext):
        """Imagine, or reuse the last imagination when the map has not changed since."""
        data = ctx.semantic.data
        key = (ctx.target, data.shape, float(data.sum()), int(np.count_nonzero(data)))
        if self._memo is not None and self._memo[0] == key:
            return self._memo[1], False
        result = self.imaginer.imagine(ctx.semantic, ctx.target, n_steps=self.n_steps())
        self._memo = (key, result)
        return result, True

    def n_steps(self) -> Optional[int]:
        """Euler steps per imagination: the configured count, else the model card's, else
        ``cfg.uncarded_n_steps`` for a learned imaginer that names none (None: the
        imaginer has no steps to choose, e.g. the prior or the oracle)."""
        if self.cfg.n_steps is not None:
            return self.cfg.n_steps
        if not hasattr(self.imaginer, 'card_n_steps'):
            return None
        return self.imaginer.card_n_steps or self.cfg.uncarded_n_steps

    def threshold(self) -> float:
        """Probability the chosen cell needs: the configured one, else the imaginer's."""
        if self.cfg.confidence_threshold is not None:
            return float(self.cfg.confidence_threshold)
        cfg = getattr(self.imaginer, 'cfg', None)
        for value in (getattr(cfg, 'waypoint_threshold', None),
                      getattr(self.imaginer, 'threshold', None)):
            if value is not None:
                return float(value)
        return 0.5

    def smoothing_m(self) -> float:
        """Sigma (metres) of the Gaussian the argmax is taken after: the configured one, else
        the imaginer's (0 = the plain argmax)."""
        if self.cfg.waypoint_smoothing_m is not None:
            return float(self.cfg.waypoint_smoothing_m)
        cfg = getattr(self.imaginer, 'cfg', None)
        return float(getattr(cfg, 'waypoint_smoothing_m', 0.0) or 0.0)

    def _confident(self, result, cell: Cell) -> bool:
        return float(result.target_prob[cell]) >= self.threshold()

    def choose_cell(self, target_prob: np.ndarray, ctx: PolicyContext) -> Optional[Cell]:
        """Argmax of ``target_prob`` (Gaussian-smoothed when ``smoothing_m()`` > 0) over
        reachable, unobserved, valid cells at least ``cfg.frontier_min_distance_m`` away;
        None if there are none or the chosen cell's own probability is too low."""
        prob = np.asarray(target_prob, dtype=np.float64)
        if prob.shape != ctx.known.shape:
            raise ValueError(f'imagined target map {prob.shape} does not match the agent map '
                             f'{ctx.known.shape}')
        dist = ctx.distance_from_agent_m
        # Cells nearer than frontier_min_distance_m (the camera's blind zone: turning
        # observes them) are never the waypoint: one within the update rule's 'close'
        # distance was replaced at once and proposed again, every step (val: 422 of the
        # 500 steps of one episode). With nothing farther, the fallback decides.
        ok = np.isfinite(dist) & ~ctx.known & ~ctx.invalid
        dist = np.where(ok, dist, 0.0)
        ok &= dist >= self.cfg.frontier_min_distance_m
        if not ok.any():
            return None
        sigma_cells = self.smoothing_m() / ctx.semantic.geometry.resolution_m
        value = smooth_sparse(prob, sigma_cells) if sigma_cells > 0 else prob
        score = np.where(ok, value - TIE_PER_M * dist, -np.inf)
        k = int(np.argmax(score))
        if prob.flat[k] <= self.cfg.min_target_prob:
            return None
        return tuple(int(v) for v in np.unravel_index(k, prob.shape))

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        if self._last_source == 'area_potential':
            return not frontier_near(ctx, cell, self.explore.closing_cells)
        return False


class ImaginedFrontierPolicy:
    """An extension, not the paper's rule: explore_lite's frontier utility (``FrontierPolicy``)
    plus ``weight`` x the highest imagined target probability among the unobserved cells
    within ``reach_m`` of each segment (None: ``PolicyConfig.frontier_prob_weight`` and
    ``frontier_prob_reach_m``). The imagination ranks frontiers instead of naming a cell to
    drive to; with nothing imagined it is the frontier policy."""

    def __init__(self, imaginer, name: str = 'goal_frontier', cfg: PolicyConfig = PolicyConfig(),
                 explore: ExplorationConfig = ExplorationConfig(),
                 weight: Optional[float] = None, reach_m: Optional[float] = None):
        self.name = name
        self.explore = explore
        self.weight = float(cfg.frontier_prob_weight if weight is None else weight)
        self.reach_m = float(cfg.frontier_prob_reach_m if reach_m is None else reach_m)
        self.frontier = FrontierPolicy(cfg, explore)
        self.imagination = ImaginationPolicy(imaginer, name, cfg, explore)  # memo, steps, seed
        self.window_margin_m = IMAGINATION_MARGIN_M

    @property
    def imaginer(self):
        return self.imagination.imaginer

    def reset(self, target: str, seed: Optional[int] = None) -> None:
        self.frontier.reset(target, seed)
        self.imagination.reset(target, seed)

    def propose(self, ctx: PolicyContext) -> Proposal:
        t0 = time.perf_counter()
        result, fresh = self.imagination.imagine_cached(ctx)
        elapsed = time.perf_counter() - t0 if fresh else 0.0
        seg = find_segments(ctx, self.explore)
        bonus = self.weight * segment_target_prob(seg, result.target_prob, ctx.known,
                                                  self.reach_m / ctx.semantic.geometry.resolution_m)
        prop = self.frontier.choose(ctx, seg, self.frontier.utility(ctx, seg) + bonus,
                                    source='imagined_frontier')
        prop.imagined, prop.target_prob, prop.elapsed_s = (result.imagined, result.target_prob,
                                                           elapsed)
        return prop

    def is_stale(self, ctx: PolicyContext, cell: Cell) -> bool:
        return self.frontier.is_stale(ctx, cell)


def segment_target_prob(seg, target_prob: np.ndarray, known: np.ndarray,
                        reach_cells: float) -> np.ndarray:
    """(N,) per segment: the highest ``target_prob`` over unobserved cells within
    ``reach_cells`` (Chebyshev) of any of its cells; 0 for none."""
    n = len(seg)
    if n == 0:
        return np.zeros(0)
    prob = np.where(known, 0.0, np.nan_to_num(np.asarray(target_prob, np.float64)))
    size = 2 * int(round(reach_cells)) + 1
    near = ndimage.maximum_filter(prob, size=size, mode='constant', cval=0.0)
    return np.asarray(ndimage.maximum(near, seg.labels, index=np.arange(1, n + 1)), np.float64)
