"""The adaptive waypoint (re-imagination) rule and the imagination policy, with fakes."""

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np
import pytest

from goal_core.agent.config import GoalUpdateConfig, PolicyConfig
from goal_core.agent.goal_rule import (CLOSE, DEADLOCK, FAR, NO_GOAL, OBSERVED, UNREACHABLE,
                                       GoalUpdateRule)
from goal_core.agent.policies.base import PolicyContext
from goal_core.agent.policies.imagination import ImaginationPolicy
from goal_core.maps import MapGeometry, SemanticMap


def test_rule_fires_exactly_on_its_conditions():
    rule = GoalUpdateRule(GoalUpdateConfig(close_cells=5, far_cells=320, far_min_steps=10,
                                           deadlock_steps=15, deadlock_radius_m=0.5))
    assert rule.decide(False, 100, 0).reason == NO_GOAL
    assert rule.decide(True, math.inf, 3).reason == UNREACHABLE
    assert rule.decide(True, 5.0, 3).reason == CLOSE
    assert not rule.decide(True, 5.01, 3).update
    assert not rule.decide(True, 320, 9).update          # far but too young
    assert rule.decide(True, 320, 10).reason == FAR
    assert not rule.decide(True, 319.9, 50).update
    assert not rule.decide(True, 100, 3, goal_observed=True).update  # paper rule: off


def test_deadlock_needs_fifteen_positions_within_half_a_metre():
    rule = GoalUpdateRule(GoalUpdateConfig())
    for k in range(14):
        rule.record_position((0.03 * k, 0.0))
    assert not rule.deadlocked() and not rule.decide(True, 100, 20).update
    rule.record_position((0.45, 0.0))
    assert rule.deadlocked()
    assert rule.decide(True, 100, 20).reason == DEADLOCK
    assert not rule.deadlocked()  # history cleared after firing
    moving = GoalUpdateRule(GoalUpdateConfig())
    for k in range(30):
        moving.record_position((0.25 * k, 0.0))
    assert not moving.deadlocked()


def test_observed_waypoint_rule_is_optional():
    rule = GoalUpdateRule(GoalUpdateConfig(replace_when_observed=True))
    assert rule.decide(True, 100, 3, goal_observed=True).reason == OBSERVED


@dataclass
class FakeResult:
    imagined: Optional[SemanticMap]
    target_prob: np.ndarray
    waypoint_cell: Optional[Tuple[int, int]]
    confident: bool
    elapsed_s: float = 0.0


class FakeImaginer:
    """Imagines the target at a fixed cell (or nowhere when not confident)."""

    def __init__(self, cell, confident=True):
        self.cell, self.confident, self.calls = cell, confident, 0

    def imagine(self, partial, target, n_steps=None, n_samples=1):
        self.calls += 1
        prob = np.zeros(partial.geometry.shape, np.float32)
        prob[self.cell] = 0.9
        prob[0, 0] = 0.95  # higher, but observed: must be ignored
        return FakeResult(partial, prob, self.cell, self.confident)


def _ctx(known_cols=10):
    geo = MapGeometry(30, 30, (0.0, 0.0), 0.05)
    sem = SemanticMap.empty(geo)
    sem.data[0, :, :known_cols] = 1.0
    known = sem.known_mask()
    return PolicyContext(sem, 'chair', (15, 5), np.ones(geo.shape, bool),
                         np.full(geo.shape, 2.0),               # every cell 2 m away
                         known, known.copy(), np.zeros(geo.shape, bool), 0,
                         np.random.default_rng(0))


def test_imagination_policy_takes_argmax_over_unobserved_cells():
    imaginer = FakeImaginer((20, 25))
    prop = ImaginationPolicy(imaginer, 'goal', PolicyConfig()).propose(_ctx())
    assert prop.cell == (20, 25) and prop.source == 'imagination' and imaginer.calls == 1


def test_confidence_is_judged_on_the_chosen_cell_not_the_imaginers_flag():
    # The flag says "confident" (the observed 0.95 peak), the chosen cell has only 0.9:
    # below a 0.92 threshold the policy falls back to PONI's area potential.
    prop = ImaginationPolicy(FakeImaginer((20, 25), confident=True), 'goal',
                             PolicyConfig(confidence_threshold=0.92)).propose(_ctx())
    assert prop.source == 'area_potential' and prop.cell[1] == 9  # the frontier column
    # The flag says "not confident", but the chosen cell passes 0.85: imagination wins.
    prop = ImaginationPolicy(FakeImaginer((20, 25), confident=False), 'goal',
                             PolicyConfig(confidence_threshold=0.85)).propose(_ctx())
    assert prop.source == 'imagination' and prop.cell == (20, 25)


def test_invalid_cells_are_never_chosen():
    ctx = _ctx()
    ctx.invalid[20, 25] = True
    prop = ImaginationPolicy(FakeImaginer((20, 25)), 'goal', PolicyConfig()).propose(ctx)
    assert prop.cell != (20, 25)


def test_cells_in_the_blind_zone_are_never_the_imagination_waypoint():
    """A waypoint the update rule calls 'close' at once was replaced and proposed again every
    step: unknown cells nearer than frontier_min_distance_m (1.5 m) are never chosen."""
    geo = MapGeometry(60, 60, (0.0, 0.0), 0.05)
    sem = SemanticMap.empty(geo)
    sem.data[0, :, :6] = 1.0
    known = sem.known_mask()
    rr, cc = np.mgrid[:60, :60]
    dist = np.hypot(rr - 30, cc - 5) * 0.05                      # metres from the agent
    ctx = PolicyContext(sem, 'chair', (30, 5), np.ones(geo.shape, bool), dist, known,
                        known.copy(), np.zeros(geo.shape, bool), 0, np.random.default_rng(0))

    class TwoPeaks(FakeImaginer):
        def imagine(self, partial, target, n_steps=None, n_samples=1):
            prob = np.zeros(partial.geometry.shape, np.float32)
            prob[30, 8] = 0.9                                    # 0.15 m away, unknown
            if self.cell is not None:
                prob[self.cell] = 0.6                            # 2.25 m away
            return FakeResult(partial, prob, (30, 8), True)

    policy = ImaginationPolicy(TwoPeaks((30, 50)), 'goal', PolicyConfig(confidence_threshold=0.5))
    assert policy.propose(ctx).cell == (30, 50)
    policy = ImaginationPolicy(TwoPeaks(None), 'goal', PolicyConfig(confidence_threshold=0.5))
    prop = policy.propose(ctx)               # only the near peak: the fallback decides
    assert prop.source == 'area_potential' and prop.cell != (30, 8)


def _band_ctx():
    """A 5 x 5 m map, a free band of columns 40-60 observed, the agent in its middle: two
    frontier segments of equal length and distance, left and right."""
    geo = MapGeometry(100, 100, (0.0, 0.0), 0.05)
    sem = SemanticMap.empty(geo)
    sem.data[0, :, 40:61] = 1.0
    known = sem.known_mask()
    rr, cc = np.mgrid[:100, :100]
    dist = np.hypot(rr - 50, cc - 50) * 0.05
    return PolicyContext(sem, 'chair', (50, 50), np.ones(geo.shape, bool), dist, known,
                         known.copy(), np.zeros(geo.shape, bool), 0, np.random.default_rng(0))


@pytest.mark.parametrize('peak_col, side', [(75, 'right'), (25, 'left')])
def test_imagined_frontier_policy_goes_to_the_segment_with_the_imagined_target(peak_col, side):
    from goal_core.agent.policies.imagination import ImaginedFrontierPolicy

    class Peak(FakeImaginer):
        def imagine(self, partial, target, n_steps=None, n_samples=1):
            prob = np.zeros(partial.geometry.shape, np.float32)
            if self.cell is not None:
                prob[self.cell] = 0.4                 # 0.75 m beyond one frontier
            return FakeResult(partial, prob, self.cell, True)

    ctx = _band_ctx()
    prop = ImaginedFrontierPolicy(Peak((50, peak_col)), reach_m=1.0).propose(ctx)
    assert prop.source == 'imagined_frontier'
    assert (prop.cell[1] > 50) == (side == 'right'), prop.cell
    far = ImaginedFrontierPolicy(Peak((50, peak_col)), reach_m=0.5).propose(_band_ctx())
    blank = ImaginedFrontierPolicy(Peak(None)).propose(_band_ctx())
    assert far.cell == blank.cell          # out of reach: nothing to add, frontier's choice
    # The weight and reach come from PolicyConfig when the constructor names none.
    from goal_core.agent.config import PolicyConfig
    policy = ImaginedFrontierPolicy(Peak(None), cfg=PolicyConfig(frontier_prob_weight=5.0,
                                                               frontier_prob_reach_m=1.0))
    assert (policy.weight, policy.reach_m) == (5.0, 1.0)
    weightless = ImaginedFrontierPolicy(Peak((50, peak_col)),
                                        cfg=PolicyConfig(frontier_prob_weight=0.0))
    assert weightless.propose(_band_ctx()).cell == blank.cell


class SpikeAndBlob(FakeImaginer):
    """One unknown cell at 0.9 on its own, and a 5 x 5 blob of 0.6 elsewhere (centre 0.7)."""

    def __init__(self, cfg=None):
        super().__init__((20, 15))
        if cfg is not None:
            self.cfg = cfg

    def imagine(self, partial, target, n_steps=None, n_samples=1):
        prob = np.zeros(partial.geometry.shape, np.float32)
        prob[5, 25] = 0.9                                       # the lone spike
        prob[18:23, 13:18] = 0.6
        prob[20, 15] = 0.7                                      # the blob's centre
        return FakeResult(partial, prob, (5, 25), True)


def test_smoothed_waypoint_reads_the_blob_not_the_spike():
    # Plain argmax: the spike. Sigma 0.1 m (2 cells): the blob's centre, whose own
    # probability (0.7) is what the confidence threshold is checked on.
    plain = ImaginationPolicy(SpikeAndBlob(), 'goal', PolicyConfig(confidence_threshold=0.5))
    assert plain.propose(_ctx()).cell == (5, 25)
    smooth = ImaginationPolicy(SpikeAndBlob(), 'goal', PolicyConfig(
        confidence_threshold=0.5, waypoint_smoothing_m=0.1))
    prop = smooth.propose(_ctx())
    assert prop.cell == (20, 15) and prop.source == 'imagination'
    strict = ImaginationPolicy(SpikeAndBlob(), 'goal', PolicyConfig(
        confidence_threshold=0.8, waypoint_smoothing_m=0.1))
    assert strict.propose(_ctx()).source == 'area_potential'   # 0.7 < 0.8 at the chosen cell


def test_policy_smoothing_defaults_to_the_imaginers_setting():
    from goal_core.imagination.config import ImaginationConfig
    imaginer = SpikeAndBlob(ImaginationConfig(waypoint_smoothing_m=0.1))
    policy = ImaginationPolicy(imaginer, 'goal', PolicyConfig(confidence_threshold=0.5))
    assert policy.smoothing_m() == 0.1 and policy.propose(_ctx()).cell == (20, 15)
    # An explicit 0 in the agent's config wins over the imaginer's sigma.
    policy = ImaginationPolicy(imaginer, 'goal', PolicyConfig(confidence_threshold=0.5,
                                                              waypoint_smoothing_m=0.0))
    assert policy.propose(_ctx()).cell == (5, 25)
