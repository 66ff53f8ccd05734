"""The Gaussian LLM prior field of the GOAL paper (eq. 4-7), done with correct units.

For every observed object instance ``o_i`` (connected cells of one category channel,
linked when within ``cluster_radius_cells``):

1. candidates ``N(o_i) = {j != class(i) : d_ij <= tau_d or c_ij >= tau_c}`` (eq. 4);
   when several observed instances share candidates, a candidate in the intersection
   of the most candidate sets is preferred ("functional clusters"); an empty set, or one
   of ``max_candidates`` or more (the official rule: >= 8), is replaced by the
   ``fallback_k`` (5) nearest categories by distance;
2. ``v`` = unit vector from the centroid ``mu_i`` to its nearest frontier cell (a free
   cell with an unknown 4-neighbour);
3. ``mu_j = mu_i + (d_ij / resolution_m) * v`` -- metres converted to cells (eq. 5);
4. ``sigma_ij = sigma_min * c_ij + sigma_max * (1 - c_ij)`` in cells (eq. 6);
5. a normalised isotropic Gaussian ``exp(-r^2 / 2 sigma^2) / (2 pi sigma^2)`` is added to
   the map channel of category ``j`` (``FIRST_CATEGORY_CHANNEL + j``) (eq. 7).

Two deliberate differences from the official code (Badi-Li/GOAL ``get_priors``): it adds
``d_ij`` metres to cell coordinates unconverted (so the Gaussian sits ``d_ij`` *cells*,
a few cm, from the object), and it writes the Gaussian of object ``j`` two channels off
(into the channel of object ``j - 2``). Here the offset is in metres and the channel is
the category's own. ``mode='all'`` (used by the prior-only baseline) adds a Gaussian
for every other category instead of one sampled candidate.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import List, Optional

import numpy as np
from scipy import ndimage

from goal_core.maps import CELL_SIZE_M, FIRST_CATEGORY_CHANNEL, FREE_CHANNEL
from goal_core.priors.matrices import PriorMatrices

logger = logging.getLogger(__name__)


@dataclass
class PriorFieldConfig:
    """Prior-field hyper-parameters (paper appendix C.3)."""

    tau_d_m: float = 2.5
    tau_c: float = 0.85
    sigma_min_cells: float = 20.0
    sigma_max_cells: float = 50.0
    cluster_radius_cells: int = 5
    fallback_k: int = 5
    max_candidates: int = 8        # a set this large -> the fallback_k nearest (0 = no cap)
    prefer_intersection: bool = True
    threshold: float = 0.5


@dataclass(frozen=True)
class ObservedObject:
    """One clustered observed instance: category index ``k`` and centroid (row, col) cells."""

    category: int
    centroid_rc: tuple
    n_cells: int


def cluster_objects(objects: np.ndarray, radius_cells: int = 5,
                    threshold: float = 0.5) -> List[ObservedObject]:
    """Cluster each (K, H, W) category channel into instances (cells within ``radius``)."""
    out = []
    size = 2 * (radius_cells // 2) + 1 if radius_cells > 0 else 1
    link = np.ones((size, size), bool)
    for k in range(objects.shape[0]):
        mask = objects[k] > threshold
        if not mask.any():
            continue
        rr, cc = np.nonzero(mask)
        r0, c0 = max(rr.min() - size, 0), max(cc.min() - size, 0)   # work on the bbox only
        sub = mask[r0:rr.max() + size + 1, c0:cc.max() + size + 1]
        grown = ndimage.binary_dilation(sub, structure=link) if size > 1 else sub
        labels, n = ndimage.label(grown, structure=np.ones((3, 3), bool))
        lab = labels[sub]
        rows, cols = np.nonzero(sub)
        for comp in range(1, n + 1):
            sel = lab == comp
            if sel.any():
                out.append(ObservedObject(k, (float(rows[sel].mean() + r0),
                                              float(cols[sel].mean() + c0)), int(sel.sum())))
    return out


def frontier_mask(data: np.ndarray, threshold: float = 0.5) -> np.ndarray:
    """(H, W) bool: free cells (channel 0 > threshold) with an unknown 4-neighbour in the map."""
    free = data[FREE_CHANNEL] > threshold
    unknown = data.max(axis=0) <= threshold
    pad = np.pad(unknown, 1, constant_values=False)   # off the map is not a frontier
    near_unknown = pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    return free & near_unknown


def candidate_sets(prior: PriorMatrices, cfg: PriorFieldConfig) -> List[np.ndarray]:
    """For each category i, the candidate categories j (eq. 4), with the k-nearest fallback."""
    k = len(prior.categories)
    sets = []
    for i in range(k):
        ok = (prior.distance_m[i] <= cfg.tau_d_m) | (prior.confidence[i] >= cfg.tau_c)
        ok[i] = False
        cand = np.flatnonzero(ok)
        too_many = cfg.max_candidates > 0 and cand.size >= cfg.max_candidates
        if (cand.size == 0 or too_many) and cfg.fallback_k > 0:
            order = [j for j in np.argsort(prior.distance_m[i], kind='stable') if j != i]
            cand = np.asarray(order[:cfg.fallback_k])
        sets.append(cand)
    return sets


def _choose_related(objs: List[ObservedObject], sets: List[np.ndarray], k: int,
                    rng: np.random.Generator, prefer: bool) -> List[Optional[int]]:
    """One related category per instance, preferring those shared by many candidate sets."""
    votes = np.zeros(k, int)
    for cat in {o.category for o in objs}:
        votes[sets[cat]] += 1
    chosen = []
    for o in objs:
        cand = sets[o.category]
        if cand.size == 0:
            chosen.append(None)
            continue
        if prefer and votes[cand].max() >= 2:
            cand = cand[votes[cand] == votes[cand].max()]
        chosen.append(int(rng.choice(cand)))
    return chosen


def gaussian_2d(shape, centre_rc, sigma_cells: float) -> np.ndarray:
    """Normalised isotropic Gaussian (mass 1 over the infinite plane) on an (H, W) grid."""
    s2 = sigma_cells * sigma_cells
    gr = np.exp(-(np.arange(shape[0]) - centre_rc[0]) ** 2 / (2.0 * s2))
    gc = np.exp(-(np.arange(shape[1]) - centre_rc[1]) ** 2 / (2.0 * s2))
    return np.outer(gr / (2.0 * np.pi * s2), gc)   # separable: exp on H + W values only


def prior_field(data: np.ndarray, prior: PriorMatrices, cfg: PriorFieldConfig = None,
                rng: Optional[np.random.Generator] = None, resolution_m: float = CELL_SIZE_M,
                mode: str = 'sample', target: Optional[int] = None) -> np.ndarray:
    """The LLM prior field ``p_LLM`` of a partial map.

    Args:
        data: (C, H, W) partial semantic map (channel 0 free, 1 obstacle, 2.. categories in
            ``prior.categories`` order); bool or float.
        prior: distance / confidence matrices for the map's categories.
        cfg: hyper-parameters.
        rng: randomness for the candidate choice (``mode='sample'``).
        resolution_m: cell side, to convert ``d_ij`` metres to cells.
        mode: ``'sample'`` (training, one candidate per instance, eq. 7) or ``'all'`` (every
            other category j gets a Gaussian with its own ``d_ij``, ``c_ij``; deterministic).
        target: with ``mode='all'``, compute only this category index (others stay 0).

    Returns:
        (C, H, W) float32 field; channels 0 and 1 are zero; object j lands on channel 2 + j.
        All zero when there is no observed object or no frontier.
    """
    cfg = cfg or PriorFieldConfig()
    data = np.asarray(data, dtype=np.float32)
    k = len(prior.categories)
    if data.shape[0] != FIRST_CATEGORY_CHANNEL + k:
        raise ValueError(f'map has {data.shape[0]} channels, prior has {k} categories '
                         f'(expected {FIRST_CATEGORY_CHANNEL + k} channels)')
    shape = data.shape[1:]
    field = np.zeros(data.shape, np.float32)
    objs = cluster_objects(data[FIRST_CATEGORY_CHANNEL:], cfg.cluster_radius_cells, cfg.threshold)
    front = frontier_mask(data, cfg.threshold)
    if not objs or not front.any():
        return field
    _, (fr, fc) = ndimage.distance_transform_edt(~front, return_indices=True)
    if mode == 'sample':
        rng = rng if rng is not None else np.random.default_rng()
        sets = candidate_sets(prior, cfg)
        pairs = [(o, j) for o, j in zip(objs, _choose_related(objs, sets, k, rng,
                                                                cfg.prefer_intersection))
                 if j is not None]
    elif mode == 'all':
        js = range(k) if target is None else [target]
        pairs = [(o, j) for o in objs for j in js if j != o.category]
    else:
        raise ValueError(f"mode must be 'sample' or 'all', got {mode!r}")
    for o, j in pairs:
        r, c = o.centroid_rc
        ri = min(max(int(round(r)), 0), shape[0] - 1)
        ci = min(max(int(round(c)), 0), shape[1] - 1)
        v = np.array([fr[ri, ci] - r, fc[ri, ci] - c])
        norm = float(np.hypot(*v))
        if norm < 1e-6:
            continue
        d_cells = prior.distance_m[o.category, j] / resolution_m
        mu = (r + d_cells * v[0] / norm, c + d_cells * v[1] / norm)
        conf = prior.confidence[o.category, j]
        sigma = cfg.sigma_min_cells * conf + cfg.sigma_max_cells * (1.0 - conf)
        field[FIRST_CATEGORY_CHANNEL + j] += gaussian_2d(shape, mu, sigma)
    return field
