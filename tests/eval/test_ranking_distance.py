"""Distances the agent ranks candidate waypoints by (``ranking_distance``): never through a wall."""

import numpy as np
from scipy import ndimage

from goal_core.agent.agent import ranking_distance, spread_distance
from goal_core.planning.fmm import coarse_geodesic_distance

RES = 0.05


def walled_room():
    """60 x 60 cells; a one-cell wall at column 30 from row 0 to row 49 (a gap above it).
    The planner's grid is traversible right up to the wall (visited disks punch through the
    inflation band), as it is along the agent's own path."""
    occupied = np.zeros((60, 60), bool)
    occupied[:50, 30] = True
    return ~occupied, occupied


def test_a_cell_just_behind_a_wall_is_as_far_as_the_way_round():
    traversible, occupied = walled_room()
    agent, behind = (10, 27), (10, 33)
    detour_m = RES * ((50 - 10) * 2 + 6)           # up to the gap, across, and back down
    dist = ranking_distance(traversible, occupied, agent, RES, 0.25)
    assert dist[behind] > 0.8 * detour_m
    assert dist[10, 25] < 0.2                      # the agent's own side stays near
    assert np.isinf(dist[occupied]).all()          # the wall itself is no waypoint distance


def test_the_old_ranking_bridged_the_wall():
    """The measurement this guards against: the 2x-coarse FMM plus a minimum filter over the
    inflation band put the cell behind the wall 0.3 m away."""
    traversible, occupied = walled_room()
    start = np.zeros(traversible.shape, bool)
    start[10, 27] = True
    old = coarse_geodesic_distance(traversible, start, RES)
    old = ndimage.minimum_filter(old, size=11, mode='constant', cval=np.inf)
    assert old[10, 33] < 0.5


def test_spread_distance_fills_the_band_from_its_own_side_only():
    occupied = np.zeros((5, 9), bool)
    occupied[:, 4] = True                           # a wall down the middle
    dist = np.full((5, 9), np.inf)
    dist[:, :2] = 1.0                               # known distances on the left
    dist[:, 7:] = 5.0                               # ... and on the right
    out = spread_distance(dist, occupied, 2, 0.1)
    np.testing.assert_allclose(out[:, 2], 1.1)
    np.testing.assert_allclose(out[:, 3], 1.2)
    np.testing.assert_allclose(out[:, 6], 5.1)
    np.testing.assert_allclose(out[:, 5], 5.2)
    assert np.isinf(out[:, 4]).all()                # never into the wall
    assert np.array_equal(out[:, :2], dist[:, :2])  # known cells keep their value
