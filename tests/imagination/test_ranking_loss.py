"""The within-house ranking loss (``train.loss_rank_weight``) on hand-made maps."""

import math

import pytest
import torch

from goal_core.imagination.config import TrainSection
from goal_core.imagination.train import house_mask, ranking_loss
from goal_core.maps import FIRST_CATEGORY_CHANNEL as K0

C, L = K0 + 3, 4


def _maps():
    target = torch.zeros(1, C, L, L)
    target[0, 0, :, :3] = 1.0                 # house: columns 0-2 free, column 3 outside
    target[0, K0, 0, 0] = 1.0                 # category 0: all mass on pixel (0, 0)
    target[0, K0 + 1, 1, 1] = 0.5             # category 1: two pixels, 1:3
    target[0, K0 + 1, 2, 2] = 1.5
    move = torch.ones(1, 1, L, L)
    move[0, 0, 3, :] = 0.0                    # row 3 fully observed (frozen)
    return target, move


def test_house_mask_is_free_or_obstacle():
    target, _ = _maps()
    target[0, 1, 3, 3] = 1.0                  # an obstacle pixel outside the free area
    h = house_mask(target)
    assert h.shape == (1, 1, L, L)
    assert h[0, 0, :, :3].all() and h[0, 0, 3, 3] == 1 and h[0, 0, :3, 3].sum() == 0


def test_kl_is_zero_when_the_ranking_matches_and_log_n_minus_entropy_when_flat():
    target, move = _maps()
    house = house_mask(target)
    n_cand = int(((move * house) > 0.5).sum())          # 3 rows x 3 columns
    assert n_cand == 9
    tau = 0.1
    # Flat logits: KL = log(n) - H(q); category 0 (one pixel): log 9; category 1: log 9 - H.
    flat = torch.zeros(1, C, L, L)
    h1 = -(0.25 * math.log(0.25) + 0.75 * math.log(0.75))
    want = (math.log(9) + (math.log(9) - h1)) / 2      # category 2 has no mass: left out
    assert ranking_loss(flat, target, move, house, tau).item() == pytest.approx(want, rel=1e-5)
    # p = q on the candidates: x1_hat = tau log q, -large elsewhere in the house.
    x = torch.full((1, C, L, L), -50.0)
    x[0, K0, 0, 0] = 0.0
    x[0, K0 + 1, 1, 1] = tau * math.log(0.25)
    x[0, K0 + 1, 2, 2] = tau * math.log(0.75)
    assert ranking_loss(x, target, move, house, tau).item() == pytest.approx(0.0, abs=1e-4)


def test_pixels_outside_the_candidates_do_not_count_and_gradients_are_finite():
    target, move = _maps()
    house = house_mask(target)
    x = torch.zeros(1, C, L, L, requires_grad=True)
    base = ranking_loss(x, target, move, house).item()
    y = x.detach().clone()
    y[0, K0:, :, 3] = 100.0                  # outside the house
    y[0, K0:, 3, :] = 100.0                  # frozen row
    assert ranking_loss(y, target, move, house).item() == pytest.approx(base, rel=1e-6)
    # a sample with no candidate pixel at all, beside a normal one
    t2 = torch.cat([target, target]); m2 = torch.cat([move, torch.zeros_like(move)])
    x2 = torch.zeros(2, C, L, L, requires_grad=True)
    loss = ranking_loss(x2, t2, m2, house_mask(t2))
    loss.backward()
    assert torch.isfinite(x2.grad).all() and x2.grad[1].abs().sum() == 0
    assert loss.item() == pytest.approx(base, rel=1e-6)
    # no pair left at all: 0, still differentiable
    z = ranking_loss(x2, t2, torch.zeros_like(m2), house_mask(t2))
    assert z.item() == 0.0 and z.requires_grad


def test_ranking_weight_is_validated():
    with pytest.raises(ValueError):
        TrainSection(loss_rank_weight=-1.0)
    with pytest.raises(ValueError):
        TrainSection(loss_rank_tau=0.0)

