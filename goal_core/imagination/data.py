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
    """A map-pair dataset from a path or ``poni:<dir>`` / ``synthetic:<n>[:<size>]``, or
    ``houses:<dir>`` (a house cache; a fresh mask is drawn for every sample)."""
    if spec.startswith('synthetic:'):
        from goal_core.imagination.synthetic import SyntheticDataset
        parts = spec.split(':')
        return SyntheticDataset(int(parts[1]), int(parts[2]) if len(parts) > 2 else 48)
    if spec.startswith('houses:'):
        from goal_core.imagination.houses import HouseCache, OnlineMaskDataset
        return OnlineMaskDataset(HouseCache(spec[len('houses:'):]))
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


# ---- the metric-crop pipeline (``coupling.crop_mode = 'metric'``) ---------------------------

@dataclass
class GridSample:
    """One sample on the model grid. Batched: torch float32, (N, C, L, L) / (N, 1, L, L).

    ``partial``: the partial map (max over each pixel's cells); ``target``: what X1 holds
    before the prior (free / obstacle binary, category channels binary or distance
    potentials of the true objects); ``prior``: the LLM prior field on the grid (scaled
    to the fine map's density); ``seen_any`` / ``frozen``: (L, L) some / all cells observed."""

    partial: np.ndarray
    target: np.ndarray
    prior: np.ndarray
    seen_any: np.ndarray
    frozen: np.ndarray


def grid_side_cells(crop_m: float, resolution_m: float, size: int) -> int:
    """Window side in map cells: the multiple of ``size`` nearest ``crop_m / resolution_m``."""
    f = max(1, int(round(crop_m / resolution_m / size)))
    return f * size


def potential_channels(full_px: np.ndarray, pixel_m: float, sigma_m: float,
                       margin: int) -> np.ndarray:
    """(K, L, L) ``exp(-d^2 / 2 sigma^2)``, d = metres from each pixel to the nearest true
    object pixel of the category (the grid holds ``margin`` extra pixels on every side so
    objects just outside the window still count; they are cut off). 0 where none."""
    from scipy import ndimage
    k = full_px.shape[0]
    size = full_px.shape[-1] - 2 * margin
    out = np.zeros((k, size, size), np.float32)
    inv = 1.0 / (2.0 * sigma_m * sigma_m)
    for c in range(k):
        m = full_px[c]
        if not m.any():
            continue
        d = ndimage.distance_transform_edt(~m) * pixel_m
        sub = d[margin:margin + size, margin:margin + size]
        out[c] = np.exp(-(sub * sub) * inv)
    return out


def grid_prior(partial_px: np.ndarray, prior: PriorMatrices, field_cfg: PriorFieldConfig,
               rng, resolution_m: float, pixel_m: float) -> np.ndarray:
    """The prior field computed on the model grid, with the fine map's units: sigmas and the
    cluster radius converted from map cells to pixels, the density scaled back to per map
    cell (so ``lambda`` means what it means on the fine map)."""
    from dataclasses import replace
    cfg = field_cfg or PriorFieldConfig()
    r = resolution_m / pixel_m
    cfg = replace(cfg, sigma_min_cells=cfg.sigma_min_cells * r,
                  sigma_max_cells=cfg.sigma_max_cells * r,
                  cluster_radius_cells=max(1, int(round(cfg.cluster_radius_cells * r))))
    return prior_field(partial_px, prior, cfg, rng, pixel_m) * np.float32(r * r)


def prepare_grid_sample(partial: np.ndarray, full: np.ndarray, size: int, crop_m: float,
                        prior: PriorMatrices = None, field_cfg: PriorFieldConfig = None,
                        rng: np.random.Generator = None, resolution_m: float = 0.05,
                        target_kind: str = 'potential', sigma_m: float = 1.0) -> GridSample:
    """Cut the fixed metric window of one (C, H, W) pair and build its grid sample."""
    from goal_core.imagination.crop import CropWindow, to_model_grid
    from goal_core.maps import FIRST_CATEGORY_CHANNEL
    partial = np.asarray(partial, dtype=bool)
    side = grid_side_cells(crop_m, resolution_m, size)
    f = side // size
    pixel_m = f * resolution_m
    g = to_model_grid(partial, partial.any(axis=0), side, size)
    win = g.window
    full = np.asarray(full, dtype=bool)
    if target_kind == 'potential':
        margin = int(np.ceil(3.0 * sigma_m / pixel_m))
        big = CropWindow(win.top - margin * f, win.left - margin * f, side + 2 * margin * f)
        full_big = resize(extract(full, big), size + 2 * margin)
        target = full_big[:, margin:margin + size, margin:margin + size].astype(np.float32)
        target[FIRST_CATEGORY_CHANNEL:] = potential_channels(
            full_big[FIRST_CATEGORY_CHANNEL:], pixel_m, sigma_m, margin)
    elif target_kind == 'binary':
        target = resize(extract(full, win), size).astype(np.float32)
    else:
        raise ValueError(f"target must be 'potential' or 'binary', got {target_kind!r}")
    if prior is not None:
        field = grid_prior(g.partial, prior, field_cfg, rng, resolution_m, pixel_m)
    else:
        field = np.zeros(g.partial.shape, np.float32)
    return GridSample(g.partial, target, field, g.seen_any, g.frozen)


def make_grid_batch(dataset, indices: List[int], size: int, crop_m: float, prior, field_cfg,
                    seed: int, step: int, target_kind: str = 'potential',
                    sigma_m: float = 1.0) -> GridSample:
    """Stack grid samples; an online dataset (``draw(i, rng)``) draws a fresh mask per item."""
    items = []
    for slot, i in enumerate(indices):
        rng = np.random.default_rng([seed, step, slot, i])
        pair = dataset.draw(i, rng) if getattr(dataset, 'online', False) else dataset[i]
        part = pair.partial if np.asarray(pair.partial).any() else pair.full
        res = getattr(pair.geometry, 'resolution_m', 0.05)
        items.append(prepare_grid_sample(part, pair.full, size, crop_m, prior, field_cfg, rng,
                                         res, target_kind, sigma_m))

    def stack(name, chan=False):
        a = np.stack([getattr(s, name) for s in items]).astype(np.float32)
        return torch.from_numpy(a[:, None] if chan else a)
    return GridSample(stack('partial'), stack('target'), stack('prior'),
                      stack('seen_any', True), stack('frozen', True))
