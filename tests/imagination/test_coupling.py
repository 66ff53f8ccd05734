"""Couplings keep the observed cells; X1 carries lambda x prior only where unobserved."""

import torch

from goal_core.imagination.coupling import interpolate, make_coupling, observed_mask, sample_times


def _batch():
    g = torch.Generator().manual_seed(0)
    full = (torch.rand(2, 5, 16, 16, generator=g) > 0.7).float()
    full[:, 0] = 1.0                      # every cell of the house is free or something
    partial = full.clone()
    partial[:, :, :, 8:] = 0.0            # right half unobserved
    prior = torch.rand(2, 5, 16, 16, generator=g) * 1e-3
    prior[:, :2] = 0
    return partial, full, prior


def test_dependent_coupling_keeps_observed_cells():
    partial, full, prior = _batch()
    pair = make_coupling(partial, full, prior, 'dependent', 1500.0, 0.01, dilate_cells=3,
                         generator=torch.Generator().manual_seed(1))
    gamma = pair.gamma[:, 0]
    assert torch.all(gamma[:, :, :9] == 1) and torch.all(gamma[:, :, 9:] == 0)  # 3x3 dilation
    obs = pair.gamma.bool()
    assert torch.equal(pair.x0[obs], partial[obs])
    noise = pair.x0[~obs]
    assert 0.007 < float(noise.std()) < 0.013 and abs(float(noise.mean())) < 0.003
    assert torch.equal(pair.x1[obs], full[obs])                  # no prior on observed cells
    assert torch.allclose(pair.x1[~obs], (full + 1500.0 * prior)[~obs])
    assert pair.cond is None


def test_no_llm_and_independent():
    partial, full, prior = _batch()
    pair = make_coupling(partial, full, prior, 'dependent', 0.0)
    assert torch.equal(pair.x1, full)
    ind = make_coupling(partial, full, prior, 'independent', 1500.0, source_std=1.0,
                        generator=torch.Generator().manual_seed(2))
    assert 0.9 < float(ind.x0.std()) < 1.1          # Gaussian source everywhere
    assert torch.equal(ind.cond, partial)
    assert torch.allclose(ind.x1, make_coupling(partial, full, prior).x1)


def test_path_and_times():
    x0, x1 = torch.zeros(3, 1, 2, 2), torch.ones(3, 1, 2, 2)
    t = torch.tensor([0.0, 0.25, 1.0])
    xt = interpolate(x0, x1, t)
    assert torch.allclose(xt[:, 0, 0, 0], t)
    u = sample_times(1000, 'uniform', torch.Generator().manual_seed(0))
    assert u.min() >= 0 and u.max() <= 1
    assert sample_times(1000, 'normal', torch.Generator().manual_seed(0)).min() < 0
    assert observed_mask(torch.zeros(1, 3, 4, 4)).sum() == 0
