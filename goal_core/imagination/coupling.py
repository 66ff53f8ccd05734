"""Source/target pairs (X0, X1) for flow matching (paper eq. 8-9) and the linear path.

Dependent coupling (GOAL)::

    gamma = observed cells of the partial map, dilated by a 3 x 3 kernel (all channels)
    X0 = gamma * X_partial + (1 - gamma) * N(0, noise_std^2)
    X1 = X_full + lambda * (1 - gamma) * p_LLM          (lambda = 1500; 0 = "w/o LLM")

(``gamma * X_partial`` equals the paper's ``gamma * X'`` on observed cells; in the
dilation ring both are the partial map's zeros.) Independent coupling (ablation):
``X0 = N(0, source_std^2)`` everywhere, same X1, the partial map as a condition.
Path ``X_t = (1 - t) X0 + t X1``; the regression target is ``X1 - X0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import torch
import torch.nn.functional as F


@dataclass
class CouplingBatch:
    """All (N, C, L, L) float32 tensors."""

    x0: torch.Tensor
    x1: torch.Tensor
    gamma: torch.Tensor            # 1 on (dilated) observed cells, broadcast over channels
    cond: Optional[torch.Tensor]   # the partial map for the independent coupling, else None


def observed_mask(partial: torch.Tensor, dilate_cells: int = 3) -> torch.Tensor:
    """(N, 1, L, L) float: cells with any non-zero channel, dilated by a square kernel."""
    obs = (partial.abs().amax(dim=1, keepdim=True) > 0).float()
    if dilate_cells > 1:
        obs = F.max_pool2d(obs, dilate_cells, stride=1, padding=dilate_cells // 2)
    return obs


def make_coupling(partial: torch.Tensor, full: torch.Tensor, prior: torch.Tensor,
                  kind: str = 'dependent', prior_lambda: float = 1500.0,
                  noise_std: float = 0.01, source_std: float = 1.0, dilate_cells: int = 3,
                  generator: Optional[torch.Generator] = None) -> CouplingBatch:
    """Build (X0, X1) for a batch of cropped, resized maps (all (N, C, L, L))."""
    gamma = observed_mask(partial, dilate_cells)
    unknown = 1.0 - gamma
    x1 = full + prior_lambda * unknown * prior
    noise = _noise(partial, generator)
    x0, cond = _source(kind, gamma * partial + unknown * noise_std * noise, partial, noise,
                       source_std)
    return CouplingBatch(x0, x1, gamma.expand_as(partial), cond)


def _noise(like: torch.Tensor, generator: Optional[torch.Generator]) -> torch.Tensor:
    return torch.randn(like.shape, generator=generator, dtype=like.dtype).to(like.device)


def _source(kind: str, dependent_x0: torch.Tensor, partial: torch.Tensor, noise: torch.Tensor,
            source_std: float):
    """(X0, conditioning input) of a coupling kind: the dependent source given, no
    conditioning; or independent noise, conditioned on the partial map."""
    if kind == 'dependent':
        return dependent_x0, None
    if kind == 'independent':
        return source_std * noise, partial
    raise ValueError(f"coupling kind must be 'dependent' or 'independent', got {kind!r}")


def sample_times(n: int, kind: str = 'uniform',
                 generator: Optional[torch.Generator] = None, t0_mass: float = 0.5) -> torch.Tensor:
    """(n,) training times: U[0, 1] (paper), N(0, 1) (official code), or ``'zero_mass'``:
    t = 0 with probability ``t0_mass``, else U[0, 1] (the regime few-step inference uses)."""
    if kind == 'uniform':
        return torch.rand(n, generator=generator)
    if kind == 'normal':
        return torch.randn(n, generator=generator)
    if kind == 'zero_mass':
        u = torch.rand(n, generator=generator)
        at0 = torch.rand(n, generator=generator) < t0_mass
        return torch.where(at0, torch.zeros_like(u), u)
    raise ValueError(f"time sampling must be 'uniform', 'normal' or 'zero_mass', got {kind!r}")


def interpolate(x0: torch.Tensor, x1: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """X_t = (1 - t) X0 + t X1 with t of shape (N,)."""
    tt = t.to(x0.dtype).to(x0.device).view(-1, *([1] * (x0.dim() - 1)))
    return (1 - tt) * x0 + tt * x1


def make_grid_coupling(partial: torch.Tensor, target: torch.Tensor, prior: torch.Tensor,
                       seen_any: torch.Tensor, frozen: torch.Tensor, kind: str = 'dependent',
                       prior_lambda: float = 1500.0, noise_std: float = 0.01,
                       source_std: float = 1.0, generator: Optional[torch.Generator] = None
                       ) -> CouplingBatch:
    """(X0, X1) on the metric model grid (``crop_mode = 'metric'``).

    ``partial``/``target``/``prior``: (N, C, L, L); ``seen_any``/``frozen``: (N, 1, L, L).
    Dependent: ``X0 = partial + (1 - seen_any) N(0, noise_std^2)`` (the source is what
    inference starts from); ``X1 = target + lambda (1 - seen_any) p_LLM`` on the pixels
    that may move, ``X1 = partial`` on frozen (fully observed) pixels, so they never move.
    ``gamma`` of the returned batch is the frozen mask (the loss and Euler skip it)."""
    unknown = 1.0 - seen_any
    move = 1.0 - frozen
    x1 = frozen * partial + move * (target + prior_lambda * unknown * prior)
    noise = _noise(partial, generator)
    x0, cond = _source(kind, partial + unknown * noise_std * noise, partial, noise, source_std)
    return CouplingBatch(x0, x1, frozen.expand_as(partial), cond)
