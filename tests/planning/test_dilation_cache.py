"""DilationCache: the obstacle dilation of successive maps, recomputed on a window only."""

import numpy as np

from goal_core.planning.traversible import DilationCache, dilate, traversible_from_occupancy
from goal_core.planning.config import PlannerConfig


def test_dilation_cache_equals_dilate_through_a_sequence_of_edits():
    rng = np.random.default_rng(3)
    mask = rng.random((120, 150)) < 0.01
    cache = DilationCache()
    radius = 4.6
    for step in range(60):
        if step % 20 == 7:                      # a burst of changes far apart
            mask[rng.random(mask.shape) < 0.002] ^= True
        else:                                   # a small patch, as a new frame adds
            r, c = rng.integers(0, 120), rng.integers(0, 150)
            patch = mask[r:r + 6, c:c + 9]
            patch[rng.random(patch.shape) < 0.3] ^= True
        if step == 30:
            mask[:] = False                      # everything removed
        out = cache(mask, radius)
        np.testing.assert_array_equal(out, dilate(mask, radius), err_msg=f'step {step}')
        out[:] = ~out                            # the answer is the caller's own copy
    assert cache.windowed > 40 and cache.full >= 1
    # a new shape or a new radius recomputes it all, and is still right
    full = cache.full
    grown = np.pad(mask, ((0, 10), (5, 0)))
    np.testing.assert_array_equal(cache(grown, radius), dilate(grown, radius))
    np.testing.assert_array_equal(cache(grown, 2.0), dilate(grown, 2.0))
    assert cache.full == full + 2


def test_dilation_cache_edges_and_known_answer():
    cache = DilationCache()
    mask = np.zeros((9, 9), bool)
    cache(mask, 1.0)
    mask[0, 0] = True                             # a change at the corner: window clipped
    out = cache(mask, 1.0)
    expect = np.zeros((9, 9), bool)
    expect[0, 0] = expect[0, 1] = expect[1, 0] = True
    np.testing.assert_array_equal(out, expect)
    occ = np.zeros((30, 30), bool)
    occ[10, 10:20] = True
    cfg = PlannerConfig()
    plain = traversible_from_occupancy(occ, np.ones_like(occ), cfg)
    cached = traversible_from_occupancy(occ, np.ones_like(occ), cfg, dilation=DilationCache())
    np.testing.assert_array_equal(plain.traversible, cached.traversible)
