"""Frontier closing, segments, the size-vs-distance utility and PONI's area potential."""

import numpy as np
import pytest

from goal_core.agent.config import ExplorationConfig, PolicyConfig
from goal_core.agent.policies.base import PolicyContext
from goal_core.agent.policies.frontier import (FrontierPolicy, RandomPolicy, area_potential,
                                               find_segments)
from goal_core.maps import MapGeometry, SemanticMap
from goal_core.planning.frontier import (close_explored, fill_pockets, frontier_mask,
                                         frontier_segments)


def test_closing_removes_striping_holes_but_never_opens_a_wall():
    free = np.zeros((40, 40), bool)
    free[5:35, 5:35] = True
    free[10:30:3, 8:32] = False            # depth striping: one-cell rows of "unknown"
    occupied = np.zeros_like(free)
    occupied[20, 5:35] = True               # a one-cell wall across the room
    free &= ~occupied
    known = free | occupied
    raw = frontier_mask(free, known)
    cf, ck = close_explored(free, known, occupied, 5)
    closed = frontier_mask(cf, ck)
    assert raw[10:30, 8:32].sum() > 100     # holes make frontiers inside seen floor
    assert closed[10:30, 8:32].sum() == 0   # after the closing only the outline is left
    assert not cf[occupied].any()


def test_fill_pockets_fills_small_enclosed_unknown_regions_only():
    known = np.ones((30, 30), bool)
    known[5:8, 5:9] = False                 # 12 cells, enclosed
    known[15:25, 15:25] = False             # 100 cells, enclosed
    known[0:3, 20:24] = False               # 12 cells touching the border: the unexplored rest
    known[10, 10] = known[11, 11] = False   # two 1-cell pockets touching only diagonally
    out = fill_pockets(known, 13)
    assert out[5:8, 5:9].all() and out[10, 10] and out[11, 11]
    assert not out[15:25, 15:25].any()      # too large: it may be a room
    assert not out[0:3, 20:24].any()        # reaches the border: never filled
    assert (fill_pockets(known, 0) == known).all()
    assert not fill_pockets(known, 12)[5:8, 5:9].any()   # strictly smaller than max_cells


def test_pocket_behind_furniture_is_no_frontier_but_the_open_edge_stays():
    ctx = _ctx()
    # Inside the seen square, floor hidden behind a sofa (obstacle cells below it).
    ctx.known[24:28, 24:34] = False
    ctx.free[24:28, 24:34] = False
    ctx.occupied[28, 24:34] = True
    ctx.known[28, 24:34] = True
    ex = ExplorationConfig(closing_cells=1, min_segment_m=0.1, pocket_max_m2=0.0)
    plain = find_segments(ctx, ex)
    filled = find_segments(ctx, ExplorationConfig(closing_cells=1, min_segment_m=0.1,
                                                  pocket_max_m2=0.2))
    pocket = np.zeros((60, 60), bool)
    pocket[23:29, 23:35] = True
    assert (plain.labels[pocket] > 0).any()        # the pocket's rim is a frontier ...
    assert not (filled.labels[pocket] > 0).any()   # ... until pockets are filled (40 cells)
    assert len(filled) >= 1 and (filled.labels[19:41, 19:41] > 0).sum() > 60   # outline kept


def test_segments_are_counted_and_centred():
    front = np.zeros((20, 20), bool)
    front[2, 2:12] = True                   # 10 cells
    front[15, 15:18] = True                 # 3 cells: dropped at min 5
    labels, sizes, targets = frontier_segments(front, 5)
    assert sizes.tolist() == [10] and labels.max() == 1
    assert tuple(targets[0]) in ((2, 6), (2, 7))


def _ctx(dist_fn=None):
    geo = MapGeometry(60, 60, (0.0, 0.0), 0.05)
    sem = SemanticMap.empty(geo)
    sem.data[0, 20:40, 20:40] = 1.0         # a seen 1 x 1 m square of floor
    known = sem.known_mask()
    rr, cc = np.mgrid[0:60, 0:60]
    dist = np.hypot(rr - 30, cc - 30) * 0.05 if dist_fn is None else dist_fn(rr, cc)
    return PolicyContext(sem, 'chair', (30, 30), np.ones(geo.shape, bool), dist, known,
                         known.copy(), np.zeros(geo.shape, bool), 0, np.random.default_rng(0),
                         np.zeros(geo.shape, bool))


def test_utility_trades_segment_length_against_distance():
    ctx = _ctx()
    # Cut the square's outline into a long side (left) and shorter pieces.
    ctx.known[20:40, 19] = True
    ctx.free[25:40, 20] = True
    seg = find_segments(ctx, ExplorationConfig(closing_cells=1, min_segment_m=0.1))
    assert len(seg) >= 1
    near = FrontierPolicy(PolicyConfig(frontier_min_distance_m=0.0),
                          ExplorationConfig(closing_cells=1, min_segment_m=0.1, gain_per_m=0.0,
                                            cost_per_m=1.0))
    long_ = FrontierPolicy(PolicyConfig(frontier_min_distance_m=0.0),
                           ExplorationConfig(closing_cells=1, min_segment_m=0.1, gain_per_m=1.0,
                                             cost_per_m=0.0))
    pn, pl = near.propose(ctx), long_.propose(ctx)
    k_near = int(np.argmin(seg.distance_m))
    k_long = int(np.argmax(seg.length_m))
    assert pn.cell == tuple(seg.targets[k_near]) and pn.source == 'frontier'
    assert pl.cell == tuple(seg.targets[k_long])


def test_area_potential_counts_the_imagined_floor_behind_each_segment():
    ctx = _ctx()
    # A seen corridor (rows 27-33, cols 20-40) walled above and below: two frontier
    # segments, one at each open end.
    ctx.known[:] = False
    ctx.free[:] = False
    ctx.free[28:33, 20:41] = True
    ctx.known[27:34, 20:41] = True
    ctx.occupied[27, 20:41] = ctx.occupied[33, 20:41] = True
    ex = ExplorationConfig(closing_cells=1, min_segment_m=0.1, area_norm_m2=1.0)
    seg = find_segments(ctx, ex)
    assert len(seg) == 2
    floor = np.zeros((60, 60), bool)
    floor[20:40, 41:60] = True              # imagined floor only beyond the right end
    score = area_potential(ctx, seg, floor, ex)
    right = int(np.argmax(seg.targets[:, 1]))
    assert score[right] > 0 and score[1 - right] == 0
    assert score[right] == pytest.approx(0.95)   # 20 x 19 cells x 0.0025 m^2 over 1 m^2
    clipped = area_potential(ctx, seg, floor, ExplorationConfig(area_norm_m2=0.5))
    assert clipped[right] == 1.0
    assert (area_potential(ctx, seg, np.zeros((60, 60), bool), ex) == 0).all()


def test_random_goals_are_anywhere_reachable_not_only_unexplored():
    ctx = _ctx()
    pol = RandomPolicy()
    cells = [pol.propose(ctx).cell for _ in range(200)]
    seen = sum(bool(ctx.known[c]) for c in cells)
    assert 0 < seen < 200                   # the seen square is ~11 % of the map
