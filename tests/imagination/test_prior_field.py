"""The prior field puts its mass where eq. 5-7 say, on the right channel, in metres."""

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.priors.field import (PriorFieldConfig, candidate_sets, cluster_objects,
                                    frontier_mask, prior_field)
from goal_core.priors.matrices import PriorFormatError, PriorMatrices, load_prior


def _prior3():
    # chair, table, toilet: chair-table 1.0 m / conf 0.9, chair-toilet 6 m / 0.3
    d = np.array([[0, 1.0, 6.0], [1.0, 0, 5.0], [6.0, 5.0, 0]])
    c = np.array([[1, 0.9, 0.3], [0.9, 1, 0.2], [0.3, 0.2, 1]])
    return PriorMatrices(('chair', 'table', 'toilet'), d, c)


def _map():
    """(5, 100, 160): free in cols 0..79 (known), unknown beyond; a chair at rows 48..51, cols 30..33."""
    data = np.zeros((5, 100, 160), np.float32)
    data[0, :, :80] = 1.0
    data[2, 48:52, 30:34] = 1.0
    return data


def test_gaussian_centre_sigma_and_channel():
    field = prior_field(_map(), _prior3(), PriorFieldConfig(), np.random.default_rng(0))
    # only table is a candidate of chair (d <= 2.5); toilet is not (6 m, conf 0.3)
    assert field[[0, 1, 2, 4]].max() == 0.0
    table = field[3]
    r, c = np.unravel_index(np.argmax(table), table.shape)
    # centroid (49.5, 31.5); nearest frontier cell is col 79 on the same row -> +x;
    # 1.0 m at 0.05 m/cell = 20 cells: centre (49.5, 51.5)
    assert r in (49, 50) and c in (51, 52)
    sigma = 20 * 0.9 + 50 * 0.1
    assert table.max() == pytest.approx(np.exp(-0.5 / (2 * sigma ** 2)) / (2 * np.pi * sigma ** 2),
                                        rel=1e-3)
    from scipy.stats import norm
    inside = ((norm.cdf(50.0 / sigma) - norm.cdf(-50.0 / sigma))
              * (norm.cdf(108.0 / sigma) - norm.cdf(-52.0 / sigma)))
    assert table.sum() == pytest.approx(inside, rel=0.01)   # unit mass, cut by the map edges


def test_metres_are_converted_with_the_resolution():
    field = prior_field(_map(), _prior3(), rng=np.random.default_rng(0), resolution_m=0.1)
    c = np.unravel_index(np.argmax(field[3]), field[3].shape)[1]
    assert c in (41, 42)   # 1.0 m = 10 cells at 0.1 m


def test_mode_all_and_no_frontier():
    field = prior_field(_map(), _prior3(), mode='all')
    c = np.unravel_index(np.argmax(field[4]), field[4].shape)[1]
    assert c in (151, 152)          # toilet: 6 m = 120 cells right of the chair centroid 31.5
    assert field[3].max() > field[4].max() > 0   # table (conf 0.9) is sharper than toilet (0.3)
    closed = _map()
    closed[0] = 1.0                                       # everything known: no frontier
    assert prior_field(closed, _prior3()).max() == 0.0


def test_intersection_of_candidate_sets_is_preferred():
    # observed chair and sink; chair candidates {table, towel}, sink candidates {towel, toilet}
    d = np.full((5, 5), 9.0)
    np.fill_diagonal(d, 0)
    names = ('chair', 'table', 'sink', 'towel', 'toilet')
    for a, b in [(0, 1), (0, 3), (2, 3), (2, 4)]:
        d[a, b] = d[b, a] = 1.0
    c = np.full((5, 5), 0.5)
    np.fill_diagonal(c, 1)
    prior = PriorMatrices(names, d, c)
    data = np.zeros((7, 100, 160), np.float32)
    data[0, :, :80] = 1
    data[2, 20:23, 20:23] = 1      # chair
    data[4, 70:73, 20:23] = 1      # sink
    for seed in range(5):
        f = prior_field(data, prior, rng=np.random.default_rng(seed))
        assert f[5].max() > 0 and f[3].max() == 0 and f[6].max() == 0   # always towel


def test_clusters_and_frontier():
    obj = np.zeros((1, 30, 30), bool)
    obj[0, 5, 5] = obj[0, 5, 9] = True      # 4 cells apart: one instance
    obj[0, 20, 20] = True                   # far: another
    inst = cluster_objects(obj, 5)
    assert sorted(o.n_cells for o in inst) == [1, 2]
    assert any(o.centroid_rc == (5.0, 7.0) for o in inst)
    f = frontier_mask(_map())
    assert f[:, 79].all() and f.sum() == 100


def test_candidate_sets_and_shipped_matrices():
    prior = load_prior('chatgpt')
    assert prior.categories == MP3D21
    assert np.allclose(prior.distance_m, prior.distance_m.T)
    sets = candidate_sets(prior, PriorFieldConfig())
    assert 1 in sets[0]                       # chair -> table (0.6 m)
    assert 10 not in sets[0]                  # chair -> toilet (6.25 m, low confidence)
    hm = load_prior('chatgpt', 'hm3d6')
    assert hm.distance_m[0, 3] == prior.distance_m[0, 10]   # chair-toilet
    with pytest.raises(PriorFormatError, match='no MP3D'):
        load_prior('chatgpt', 'gibson15')
