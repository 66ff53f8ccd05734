"""Training data: map pairs -> (partial, full, prior) crops at the model's resolution.

Sources (``open_training_data``): a world dataset directory (``goal dataset build``,
read through ``goal_core.world.dataset.open_dataset``), ``poni:<dir>`` (PONI's
precomputed maps through ``goal_core.world.poni``), or ``synthetic:<n>`` (tests).
The prior field is computed on the whole partial map (metres -> cells with the map's
resolution), then the partial map, the full map and the prior are cut with the same
epsilon window and resized to L. Batch order is a deterministic function of
(seed, epoch), so a run resumes exactly from (epoch, cursor).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import List

import numpy as np
import torch

from goal_core.imagination.crop import crop_window, extract, resize, sample_centres
from goal_core.priors.field import PriorFieldConfig, prior_field
from goal_core.priors.matrices import PriorMatrices

logger = logging.getLogger(__name__)


def open_training_data(spec: str):
    """A map-pair dataset from a path or ``poni:<dir>`` / ``synthetic:<n>[:<size>]``."""
    if spec.startswith('synthetic:'):
        from goal_core.imagination.synthetic import SyntheticDataset
        parts = spec.split(':')
        return SyntheticDataset(int(parts[1]), int(parts[2]) if len(parts) > 2 else 48)
    if spec.startswith('poni:'):
        try:
            from goal_core.world.poni import open_poni_dataset
        except ImportError as exc:
            raise RuntimeError(f'PONI maps need goal_core.world.poni ({exc})') from exc
        return open_poni_dataset(spec[len('poni:'):])
    from goal_core.world.dataset import open_dataset
    return open_dataset(spec)


@dataclass
class PreparedSample:
    partial: np.ndarray   # (C, L, L) bool     (batched: torch float32 (N, C, L, L))
    full: np.ndarray      # (C, L, L) bool
    prior: np.ndarray     # (C, L, L) float32 (zero unless a prior is given)


def prepare_sample(partial: np.ndarray, full: np.ndarray, size: int, expand: float,
                   prior: PriorMatrices = None, field_cfg: PriorFieldConfig = None,
                   rng: np.random.Generator = None, resolution_m: float = 0.05
                   ) -> PreparedSample:
    """Crop one (C, H, W) pair about the observed area and resize to ``size``."""
    partial = np.asarray(partial, dtype=bool)
    win = crop_window(partial.any(axis=0), expand)
    p = resize(extract(partial, win), size)
    f = resize(extract(np.asarray(full, dtype=bool), win), size)
    if prior is not None:
        field = sample_centres(extract(prior_field(partial, prior, field_cfg, rng, resolution_m),
                                       win), size)
    else:
        field = np.zeros(p.shape, np.float32)
    return PreparedSample(p, f, field)


class BatchStream:
    """Deterministic batches over a dataset; position = (epoch, cursor) in this rank's order."""

    def __init__(self, dataset, batch_size: int, seed: int, rank: int = 0, world: int = 1):
        if len(dataset) == 0:
            raise ValueError('the training dataset is empty')
        self.dataset, self.batch_size, self.seed = dataset, batch_size, seed
        self.rank, self.world = rank, world
        self.epoch, self.cursor = 0, 0

    def order(self, epoch: int) -> np.ndarray:
        perm = np.random.default_rng([self.seed, epoch]).permutation(len(self.dataset))
        return perm[self.rank::self.world]

    def next_indices(self) -> List[int]:
        out = []
        order = self.order(self.epoch)
        while len(out) < self.batch_size:
            if self.cursor >= len(order):
                self.epoch, self.cursor = self.epoch + 1, 0
                order = self.order(self.epoch)
            out.append(int(order[self.cursor]))
            self.cursor += 1
        return out

    def state_dict(self) -> dict:
        return {'epoch': self.epoch, 'cursor': self.cursor}

    def load_state_dict(self, st: dict) -> None:
        self.epoch, self.cursor = int(st['epoch']), int(st['cursor'])


def make_batch(dataset, indices: List[int], size: int, expand: float, prior, field_cfg,
               seed: int, step: int) -> PreparedSample:
    """Prepare and stack the samples ``indices``; per-sample randomness from (seed, step, i)."""
    items = []
    for slot, i in enumerate(indices):
        pair = dataset[i]
        if not np.asarray(pair.partial).any():
            logger.debug('sample %d has no observed cell; using its full map as observed', i)
            pair_partial = np.asarray(pair.full)
        else:
            pair_partial = pair.partial
        rng = np.random.default_rng([seed, step, slot, i])
        res = getattr(pair.geometry, 'resolution_m', 0.05)
        items.append(prepare_sample(pair_partial, pair.full, size, expand, prior, field_cfg,
                                    rng, res))
    return PreparedSample(torch.from_numpy(np.stack([s.partial for s in items]).astype(np.float32)),
                          torch.from_numpy(np.stack([s.full for s in items]).astype(np.float32)),
                          torch.from_numpy(np.stack([s.prior for s in items])))
