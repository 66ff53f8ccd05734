"""DilationCache: the obstacle dilation of successive maps, recomputed on a window only."""

import numpy as np
import pytest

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


def _disk_dilation_reference(mask, radius_cells):
    """Brute force: a cell is set when a mask cell lies within the radius (squared, + 1e-9)."""
    rr, cc = np.nonzero(mask)
    yy, xx = np.mgrid[:mask.shape[0], :mask.shape[1]]
    out = np.zeros(mask.shape, bool)
    for r, c in zip(rr, cc):
        out |= (yy - r) ** 2 + (xx - c) ** 2 <= radius_cells ** 2 + 1e-9
    return out


@pytest.mark.parametrize('radius', [0.5, 1.0, 1.5, 2.0, 3.2, 5.0, 7.0710678, 10.000000000000002])
def test_dilate_matches_the_brute_force_disk(radius):
    rng = np.random.default_rng(int(radius * 100))
    for _ in range(20):
        h, w = rng.integers(1, 40, 2)
        mask = rng.random((h, w)) < 0.03
        assert np.array_equal(dilate(mask, radius), _disk_dilation_reference(mask, radius))


def test_dilate_large_radius_uses_the_distance_transform_with_the_same_cells():
    from goal_core.planning import traversible
    mask = np.zeros((150, 150), bool)
    mask[75, 75] = mask[10, 140] = True
    big = traversible._ROW_DILATION_MAX + 3.5
    expected = _disk_dilation_reference(mask, big)
    assert np.array_equal(dilate(mask, big), expected)                      # distance transform
    assert np.array_equal(traversible._dilate_rows(mask, big), expected)    # rows agree there
