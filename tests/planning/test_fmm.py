"""Geodesic distance fields against hand-computed answers."""

import math

import numpy as np
import pytest

from goal_core.planning.fmm import geodesic_distance


def test_empty_grid_matches_euclidean_within_grid_error():
    n = 81
    trav = np.ones((n, n), bool)
    goal = np.zeros((n, n), bool)
    goal[40, 40] = True
    d = geodesic_distance(trav, goal, cell_size_m=0.05)
    rows, cols = np.mgrid[:n, :n]
    euclid = np.hypot(rows - 40, cols - 40) * 0.05
    assert d[40, 40] == 0.0
    # Second-order FMM from a point source: within half a cell everywhere.
    assert np.abs(d - euclid).max() < 0.5 * 0.05
    assert d[40, 80] == pytest.approx(2.0, abs=0.01)


def test_wall_forces_the_detour():
    # 60 x 60 cells of 1 m; a wall on column 30 from row 0 to row 49 (gap at rows 50..59).
    trav = np.ones((60, 60), bool)
    trav[0:50, 30] = False
    goal = np.zeros_like(trav)
    goal[10, 20] = True
    d = geodesic_distance(trav, goal, cell_size_m=1.0)
    # From (10, 40): the straight line is blocked; the shortest path wraps the wall's end,
    # whose corners (cell edges) are (49.5, 29.5) and (49.5, 30.5).
    detour = 2 * math.hypot(49.5 - 10, 29.5 - 20) + 1.0
    assert d[10, 40] == pytest.approx(detour, rel=0.03)
    assert d[10, 40] > 20.0 * 1.5  # much longer than the 20 m straight line


def test_unreachable_and_blocked_cells_are_inf():
    trav = np.ones((20, 20), bool)
    trav[:, 10] = False
    goal = np.zeros_like(trav)
    goal[5, 2] = True
    d = geodesic_distance(trav, goal, 0.05)
    assert np.isinf(d[5, 15]) and np.isinf(d[5, 10])
    assert np.isfinite(d[5, 5])
    assert np.isinf(geodesic_distance(trav, np.zeros_like(trav), 0.05)).all()


def test_shape_mismatch_is_a_clear_error():
    with pytest.raises(ValueError, match='same 2-D shape'):
        geodesic_distance(np.ones((3, 3), bool), np.ones((3, 4), bool))


def test_goal_covering_every_free_cell():
    trav = np.zeros((5, 5), bool)
    goal = np.zeros_like(trav)
    goal[2, 2] = True
    d = geodesic_distance(trav, goal, 0.05)
    assert d[2, 2] == 0.0 and np.isinf(d[0, 0])


def test_walled_in_goal_is_unreachable_not_an_error():
    trav = np.ones((9, 9), bool)
    trav[3:6, 3:6] = False
    goal = np.zeros_like(trav)
    goal[4, 4] = True
    d = geodesic_distance(trav, goal, 0.05)
    assert d[4, 4] == 0.0 and np.isinf(d[0, 0])
