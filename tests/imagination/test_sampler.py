"""Euler integration: exact on straight-line (conditional OT) fields, masks freeze cells."""

import pytest
import torch

from goal_core.imagination.sampler import euler_step, make_time_grid, sample


def test_time_grid():
    g = make_time_grid(4)
    assert torch.allclose(g, torch.tensor([0.0, 0.25, 0.5, 0.75, 1.0]))
    with pytest.raises(ValueError):
        make_time_grid(0)


@pytest.mark.parametrize('n', [1, 3, 96])
def test_euler_is_exact_on_the_conditional_ot_field(n):
    # v(x, t) = (x1 - x) / (1 - t) moves every point on a straight line to x1 at
    # constant speed; Euler on the left end of each interval integrates it exactly.
    x0 = torch.randn(2, 3, 4, 4, dtype=torch.float64)
    x1 = torch.randn(2, 3, 4, 4, dtype=torch.float64)
    out = sample(lambda x, t: (x1 - x) / (1 - t.view(-1, 1, 1, 1).double()), x0, n)
    assert torch.allclose(out, x1, atol=1e-10)


def test_constant_field_and_mask():
    x0 = torch.zeros(1, 2, 3, 3)
    mask = torch.zeros_like(x0)
    mask[:, 1] = 1
    out = sample(lambda x, t: torch.full_like(x, 2.0), x0, 7, mask)
    assert torch.all(out[:, 0] == 0) and torch.allclose(out[:, 1], torch.full((1, 3, 3), 2.0))
    assert torch.equal(euler_step(x0, torch.ones_like(x0), 0.5, mask)[:, 0], x0[:, 0])


def test_velocity_sees_the_grid_times():
    seen = []
    sample(lambda x, t: (seen.append(float(t[0])), torch.zeros_like(x))[1], torch.zeros(1, 1, 1, 1), 4)
    assert seen == [0.0, 0.25, 0.5, 0.75]
