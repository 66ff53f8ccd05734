"""Optimiser pieces: AdamW, warm-up / cosine / plateau schedule, EMA of the weights."""

from __future__ import annotations

import copy
import math

import torch
from torch import nn


def lr_factor(step: int, total: int, warmup_frac: float, plateau_frac: float,
              final_ratio: float) -> float:
    """Multiplier of the base lr: linear warm-up from ``final_ratio`` to 1, cosine down to
    ``final_ratio``, then constant (the official schedule, 7.5 % / 85 % / 7.5 %)."""
    warm = int(round(warmup_frac * total))
    plateau = int(round(plateau_frac * total))
    cos_len = max(1, total - warm - plateau)
    if step < warm:
        return final_ratio + (1.0 - final_ratio) * step / max(1, warm)
    s = step - warm
    if s >= cos_len:
        return final_ratio
    return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * s / cos_len))


def make_optimizer(model: nn.Module, lr: float, weight_decay: float, fast=(),
                   fast_mult: float = 1.0):
    """AdamW over the trainable parameters; those in ``fast`` (names, e.g. blocks a grown
    model added) in a second group at ``fast_mult`` x ``lr`` (the schedule scales both)."""
    fast = set(fast) if fast_mult != 1.0 else set()     # at 1 x: one group, as before
    named = [(n, p) for n, p in model.named_parameters() if p.requires_grad]
    slow = [p for n, p in named if n not in fast]
    quick = [p for n, p in named if n in fast]
    groups = [{'params': slow}] + ([{'params': quick, 'lr': lr * fast_mult}] if quick else [])
    return torch.optim.AdamW(groups, lr=lr, weight_decay=weight_decay)


def make_scheduler(opt, total: int, warmup_frac: float, plateau_frac: float, final_ratio: float):
    return torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: lr_factor(s, total, warmup_frac, plateau_frac, final_ratio))


class EMA:
    """Exponential moving average of every parameter (pos_embed included, as officially)."""

    def __init__(self, model: nn.Module, decay: float = 0.999, warmup: bool = False):
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.decay, self.warmup, self.updates = decay, warmup, 0

    def current_decay(self) -> float:
        if not self.warmup:
            return self.decay
        return min(self.decay, (1.0 + self.updates) / (10.0 + self.updates))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        d = self.current_decay()
        src = dict(model.named_parameters())
        for name, p in self.model.named_parameters():
            p.mul_(d).add_(src[name].detach(), alpha=1.0 - d)
        self.updates += 1

    def state_dict(self) -> dict:
        return {'model': self.model.state_dict(), 'updates': self.updates}

    def load_state_dict(self, st: dict) -> None:
        self.model.load_state_dict(st['model'])
        self.updates = int(st['updates'])
