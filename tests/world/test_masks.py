"""Path sampling and the square / egocentric visibility masks, on hand-made grids."""

import math

import numpy as np
import pytest

from goal_core.world.config import MaskConfig
from goal_core.world.masks import (PathSample, PathSamplingError, apply_mask,
                                   egocentric_path_mask, path_mask, sample_path,
                                   square_path_mask)


def _one(r, c, heading=0.0):
    wp = np.array([(r, c)])
    return PathSample(wp, wp, np.array([heading]), 0.0)


def test_square_mask_is_union_of_poni_squares():
    path = PathSample(np.zeros((0, 2), int), np.array([(50, 50), (50, 100)]), np.zeros(2), 2.5)
    m = square_path_mask((200, 200), path, MaskConfig(square_side_m=3.0))
    expected = np.zeros((200, 200), bool)
    expected[20:80, 20:80] = True
    expected[20:80, 70:130] = True
    np.testing.assert_array_equal(m, expected)


def test_sample_path_is_connected_navigable_and_long_enough():
    nav = np.zeros((60, 120), bool)
    nav[5:55, 5:115] = True
    nav[0:45, 60:62] = False                 # a wall with a gap at the top (rows 45..54)
    cfg = MaskConfig(min_path_m=3.0)
    p = sample_path(nav, np.random.default_rng(3), cfg)
    steps = np.abs(np.diff(p.cells, axis=0))
    assert steps.max() <= 1 and (steps.sum(axis=1) > 0).all()
    assert nav[p.cells[:, 0], p.cells[:, 1]].all()
    assert p.length_m >= 3.0
    assert (p.waypoints[0] == p.cells[0]).all() and (p.waypoints[-1] == p.cells[-1]).all()
    assert len(p.waypoints) == math.ceil((len(p.cells) - 1) / 5) + 1
    again = sample_path(nav, np.random.default_rng(3), cfg)
    np.testing.assert_array_equal(p.cells, again.cells)


def test_sample_path_without_navigable_cells_raises():
    with pytest.raises(PathSamplingError):
        sample_path(np.zeros((10, 10), bool), np.random.default_rng(0))


def test_egocentric_fan_respects_fov_range_and_occlusion():
    occ = np.zeros((300, 300), bool)
    occ[100:200, 200] = True                 # a wall 50 cells (2.5 m) east of the agent
    cfg = MaskConfig(hfov_deg=79.0, view_range_m=5.0)
    m = egocentric_path_mask(occ, _one(150, 150, heading=0.0), cfg)   # looking along +x (cols)
    assert m[150, 190] and m[150, 200]       # in front, and the wall cell itself
    assert not m[150, 210]                   # behind the wall
    r30 = 150 + int(40 * math.sin(math.radians(30)))
    assert m[r30, 150 + int(40 * math.cos(math.radians(30)))]        # 30 deg off axis, 2 m
    r50 = 150 + int(40 * math.sin(math.radians(50)))
    assert not m[r50, 150 + int(40 * math.cos(math.radians(50)))]    # outside the 39.5 deg half-FOV
    assert not m[150, 100]                   # behind the camera
    free = egocentric_path_mask(np.zeros_like(occ), _one(150, 150), cfg)
    assert free[150, 248] and not free[150, 252]                      # 5 m range = 100 cells


def test_path_masks_on_a_generated_house(houses):
    scene, gt = houses[0]
    full = gt.semantic.data > 0.5
    for kind in ('square', 'egocentric'):
        m = path_mask(gt, kind, np.random.default_rng(1))
        assert m.shape == gt.geometry.shape and 0.01 < m.mean() < 0.9
        part = apply_mask(full, m)
        assert not part[:, ~m].any() and (part[:, m] == full[:, m]).all()
        np.testing.assert_array_equal(m, path_mask(gt, kind, np.random.default_rng(1)))
    with pytest.raises(ValueError, match='unknown mask kind'):
        path_mask(gt, 'circle', np.random.default_rng(0))
