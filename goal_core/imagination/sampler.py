"""Euler integration of a velocity field from t = 0 to t = 1 (paper eq. 3 / alg. 2).

``velocity_fn(x, t) -> v`` is any callable (a model wrapped in a closure). The field is
evaluated at the left end of each interval (t_k = k / n, k = 0..n-1), as the official
``torchdiffeq`` Euler call does; cells where ``mask`` is 0 never change.
"""

from __future__ import annotations

from typing import Callable, Optional

import torch


def make_time_grid(n_steps: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """(n_steps + 1,) uniform grid 0 = t_0 < ... < t_n = 1."""
    if n_steps < 1:
        raise ValueError(f'n_steps must be >= 1, got {n_steps}')
    return torch.linspace(0.0, 1.0, n_steps + 1, device=device, dtype=dtype)


def euler_step(x: torch.Tensor, v: torch.Tensor, dt: float,
               mask: Optional[torch.Tensor] = None) -> torch.Tensor:
    """x + dt * v (times ``mask`` where given: 1 = may change, 0 = frozen)."""
    if mask is not None:
        v = v * mask
    return x + dt * v


@torch.no_grad()
def sample(velocity_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor], x0: torch.Tensor,
           n_steps: int = 96, mask: Optional[torch.Tensor] = None) -> torch.Tensor:
    """Integrate dx/dt = velocity_fn(x, t) over [0, 1] with ``n_steps`` Euler steps."""
    grid = make_time_grid(n_steps, device=x0.device)
    x = x0
    for k in range(n_steps):
        t = grid[k]
        x = euler_step(x, velocity_fn(x, t.expand(x.shape[0])), float(grid[k + 1] - t), mask)
    return x
