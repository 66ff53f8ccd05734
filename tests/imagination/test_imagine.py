"""Imaginer/PriorOnlyImaginer: observed cells stay, waypoints from the target channel."""

import pytest
import numpy as np
import torch
from torch import nn

from goal_core.imagination.config import ImaginationConfig
from goal_core.imagination.dit import DiT, model_config
from goal_core.imagination.imagine import Imaginer, PriorOnlyImaginer
from goal_core.maps import MapGeometry, SemanticMap


class ConstantVelocity(nn.Module):
    """Velocity ``value`` on one channel, 0 elsewhere (a model with a known answer)."""

    def __init__(self, channel, value, size=32):
        super().__init__()
        self.cfg = model_config('DiT-tiny/8-32', input_size=size)
        self.channel, self.value = channel, value

    def forward(self, x, t, cond=None):
        v = torch.zeros_like(x)
        v[:, self.channel] = self.value
        return v


def _partial():
    data = np.zeros((23, 60, 80), np.float32)
    data[0, 10:40, 10:40] = 1.0          # observed free square
    data[1, 10, 10:40] = 1.0
    data[2 + 0, 20:24, 20:24] = 1.0      # a chair
    return SemanticMap(data, MapGeometry(60, 80))


def test_observed_cells_unchanged_and_waypoint():
    m = _partial()
    ch = m.categories.channel('table')
    # the plain argmax (the paper's rule; the default smooths first, tested elsewhere)
    im = Imaginer(ConstantVelocity(ch, 0.5), ImaginationConfig(n_steps=4, waypoint_smoothing_m=0))
    r = im.imagine(m, 'table')
    obs = m.data.max(axis=0) > 0
    assert np.array_equal(r.imagined.data[:, obs], m.data[:, obs])
    # crop = 1.4 x 30 = 42 cells about the centre (25, 25): rows/cols 4..45 change, except a
    # ring of at most one coarse bin (42/32 cells) next to the observed square, frozen at L
    win = r.imagined.data[ch][4:46, 4:46]
    assert np.allclose(win[:5], 0.5) and np.allclose(win[-5:], 0.5)
    assert np.allclose(win[:, :5], 0.5) and np.allclose(win[:, -5:], 0.5)
    assert set(np.unique(win[~obs[4:46, 4:46]])) <= {0.0, 0.5}
    assert r.imagined.data[ch][50:, :].max() == 0 and r.imagined.data[ch][:, 50:].max() == 0
    assert r.confident and r.waypoint_cell == (4, 4)            # first max in row-major order
    assert r.target_prob.shape == (60, 80) and r.target_prob.dtype == np.float32
    low = Imaginer(ConstantVelocity(ch, 0.1), ImaginationConfig(n_steps=4)).imagine(m, 'table')
    assert not low.confident and low.waypoint_cell is None       # below the 0.3 threshold


def test_batched_samples_and_empty_map():
    torch.manual_seed(0)
    im = Imaginer(DiT(model_config('DiT-tiny/8-32')), ImaginationConfig(n_steps=3, noise_std=0.01))
    r = im.imagine(_partial(), 'bed', n_samples=3)
    assert len(r.samples) == 3 and not np.array_equal(r.samples[0], r.samples[1])
    empty = SemanticMap.empty(MapGeometry(20, 20))
    e = im.imagine(empty, 'bed')
    assert not e.confident and e.waypoint_cell is None and e.target_prob.max() == 0


def test_prior_only_points_along_the_frontier_direction():
    m = _partial()
    r = PriorOnlyImaginer().imagine(m, 'table')       # chair-table 0.6 m = 12 cells
    assert r.confident
    row, col = r.waypoint_cell
    assert m.data.max(axis=0)[row, col] == 0          # proposes an unobserved cell
    obs = m.data.max(axis=0) > 0
    assert np.array_equal(r.imagined.data[:, obs], m.data[:, obs])


def test_smoothed_waypoint_reads_the_blob_not_the_noisiest_cell():
    """``waypoint_smoothing_m``: the argmax of the Gaussian-smoothed target channel over the
    unknown cells; the threshold is checked on the raw value there."""
    from goal_core.imagination.imagine import _waypoint
    prob = np.zeros((60, 60), np.float32)
    rr, cc = np.mgrid[0:60, 0:60]
    prob += 0.3 * np.exp(-((rr - 40) ** 2 + (cc - 20) ** 2) / (2 * 5.0 ** 2))   # a broad blob
    prob[10, 50] = 0.6                                                           # one hot cell
    assert _waypoint(prob, 0.05)[0] == (10, 50)                  # plain argmax: the spike
    cell, ok = _waypoint(prob, 0.05, smoothing_cells=3.0)
    assert cell == (40, 20) and ok                               # smoothed: the blob's centre
    unknown = np.ones_like(prob, bool)
    unknown[35:46, 15:26] = False                                # the blob's centre was seen
    cell, _ = _waypoint(prob, 0.0, 3.0, unknown)
    assert unknown[cell] and abs(cell[0] - 40) + abs(cell[1] - 20) < 15
    assert _waypoint(prob, 0.5, 3.0) == (None, False)            # raw 0.3 < 0.5 at the blob


def test_sparse_smoothing_is_the_whole_map_gaussian_bit_for_bit():
    from scipy import ndimage
    from goal_core.imagination.smoothing import smooth_sparse
    rng = np.random.default_rng(3)
    for h, w, box, sigma in [(60, 90, (5, 30, 50, 88), 3.3), (200, 120, (0, 40, 0, 120), 12.5),
                             (150, 150, (70, 80, 70, 80), 25.0), (40, 40, (39, 40, 0, 1), 0.7)]:
        prob = np.zeros((h, w), np.float32)
        r0, r1, c0, c1 = box
        patch = rng.random((r1 - r0, c1 - c0)).astype(np.float32)
        prob[r0:r1, c0:c1] = patch * (rng.random(patch.shape) < 0.4)
        np.testing.assert_array_equal(smooth_sparse(prob, sigma),
                                      ndimage.gaussian_filter(prob, sigma))
    assert not smooth_sparse(np.zeros((8, 8), np.float32), 2.0).any()


class RampVelocity(nn.Module):
    """Velocity = column + 10 x row on every channel: a field that knows left from right and
    up from down."""

    def __init__(self, size=32):
        super().__init__()
        self.cfg = model_config('DiT-tiny/8-32', input_size=size)

    def forward(self, x, t, cond=None):
        rows, cols = torch.meshgrid(torch.arange(x.shape[-2], dtype=x.dtype),
                                    torch.arange(x.shape[-1], dtype=x.dtype), indexing='ij')
        return (cols + 10 * rows).expand_as(x).clone()


def test_dihedral_views_are_eight_distinct_invertible_maps():
    from goal_core.imagination.imagine import dihedral_views, from_view, to_view
    x = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).reshape(2, 3, 4, 4)
    seen = []
    for v in dihedral_views(8):
        y = to_view(x, v)
        assert torch.equal(from_view(y, v), x)
        assert not any(torch.equal(y, s) for s in seen)
        seen.append(y)
    assert dihedral_views(1) == ((0, False),) and dihedral_views(2)[1] == (0, True)
    with pytest.raises(ValueError, match=r'one of \(1, 2, 4, 8\)'):
        dihedral_views(3)
    with pytest.raises(ValueError, match=r'one of \(1, 2, 4, 8\)'):
        ImaginationConfig(test_time_transforms=6)


def test_test_time_transforms_average_the_turned_back_fields():
    """One Euler step from an all-unknown crop returns the velocity: the field itself with one
    view; with two (itself and its mirror) the columns average to 15.5 and the rows stay; with
    all eight symmetries of the square both average out, 11 x 15.5 = 170.5 everywhere."""
    crops = torch.zeros(2, 23, 32, 32)
    rows = torch.arange(32, dtype=torch.float32)[:, None].expand(32, 32)
    cols = rows.T
    out = {}
    for n in (1, 2, 8):
        im = Imaginer(RampVelocity(), ImaginationConfig(n_steps=1, test_time_transforms=n))
        out[n] = im.imagine_crops(crops, n_steps=1)
        assert out[n].shape == crops.shape
    assert torch.allclose(out[1][1, 5], cols + 10 * rows)
    assert torch.allclose(out[2][0, 5], 15.5 + 10 * rows)
    assert torch.allclose(out[8], torch.full_like(out[8], 170.5))
