"""Build the velocity model a ``DiTConfig`` names (the plain DiT or the cross-attention one).

Lives apart from ``dit.py`` so that ``conditional.py`` (which subclasses the DiT) and
``dit.py`` do not import each other.
"""

from __future__ import annotations

from torch import nn

from goal_core.imagination.conditional import ConditionalDiT
from goal_core.imagination.dit import DiT, DiTConfig, count_parameters

__all__ = ['build_model', 'count_parameters']


def build_model(cfg: DiTConfig) -> nn.Module:
    """The DiT for ``cfg`` (the cross-attention variant when ``cfg.conditioning`` asks)."""
    if cfg.conditioning == 'cross_attention':
        return ConditionalDiT(cfg)
    return DiT(cfg)
