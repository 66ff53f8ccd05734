"""The epsilon crop: a square about the observed bounding box, resized to the model's L.

Training and inference use the *same* crop (the official code uses a max-side, nearest
crop in training and a min-side, bilinear one at inference): the square's side is
``ceil(epsilon * max(bbox height, bbox width))`` cells, centred on the bbox centre;
cells outside the map read as zero (unknown). Shrinking takes the max over each
source bin (a small object or a known cell never vanishes, binary stays binary);
enlarging is nearest-neighbour. Both are numpy, shared by training and inference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


class EmptyMapError(ValueError):
    """A partial map with no observed cell: there is nothing to crop about."""


@dataclass(frozen=True)
class CropWindow:
    """Square window ``rows [top, top + side)``, ``cols [left, left + side)`` (may overhang)."""

    top: int
    left: int
    side: int


def crop_window(observed: np.ndarray, expand: float = 1.4, min_side: int = 8) -> CropWindow:
    """Window about the bounding box of ``observed`` ((H, W) bool)."""
    rows = np.flatnonzero(observed.any(axis=1))
    cols = np.flatnonzero(observed.any(axis=0))
    if rows.size == 0:
        raise EmptyMapError('the partial map has no observed cell')
    h, w = rows[-1] - rows[0] + 1, cols[-1] - cols[0] + 1
    side = max(min_side, int(math.ceil(expand * max(h, w))))
    cr, cc = (rows[0] + rows[-1] + 1) / 2.0, (cols[0] + cols[-1] + 1) / 2.0
    return CropWindow(int(round(cr - side / 2.0)), int(round(cc - side / 2.0)), side)


def _overlap(win: CropWindow, h: int, w: int):
    r0, c0 = max(win.top, 0), max(win.left, 0)
    r1, c1 = min(win.top + win.side, h), min(win.left + win.side, w)
    return r0, r1, c0, c1


def extract(arr: np.ndarray, win: CropWindow) -> np.ndarray:
    """(C, side, side) crop of a (C, H, W) array, zero outside the map."""
    c, h, w = arr.shape
    out = np.zeros((c, win.side, win.side), arr.dtype)
    r0, r1, c0, c1 = _overlap(win, h, w)
    if r1 > r0 and c1 > c0:
        out[:, r0 - win.top:r1 - win.top, c0 - win.left:c1 - win.left] = arr[:, r0:r1, c0:c1]
    return out


def bin_of(src: int, size: int) -> np.ndarray:
    """For each of ``src`` cells, its bin among ``size`` (``floor(j * size / src)``)."""
    return (np.arange(src) * size) // src


def resize(x: np.ndarray, size: int) -> np.ndarray:
    """(..., S, S) -> (..., size, size). Shrinking: the max over each bin of source cells
    ``{j : floor(j size / S) = i}`` (for bool maps: any); enlarging: nearest
    (``out[j] = x[floor(j S / size)]``). Shrinking then enlarging back maps every cell to
    its own bin, so paste-back is consistent."""
    s = x.shape[-1]
    if s == size and x.shape[-2] == size:
        return x
    if s > size and s % size == 0 and x.shape[-2] == s:     # whole bins: strided maxima
        f, op = s // size, (np.logical_or if x.dtype == bool else np.maximum)
        y = x.reshape(x.shape[:-1] + (size, f))
        acc = y[..., 0]
        for j in range(1, f):
            acc = op(acc, y[..., j])
        y = acc.reshape(x.shape[:-2] + (size, f, size))
        acc = y[..., 0, :]
        for j in range(1, f):
            acc = op(acc, y[..., j, :])
        return np.ascontiguousarray(acc)
    if s > size:
        bins = bin_of(s, size)
        if x.dtype == bool:                     # sparse scatter: O(non-zero cells)
            out = np.zeros(x.shape[:-2] + (size, size), bool)
            nz = np.nonzero(x)
            out[nz[:-2] + (bins[nz[-2]], bins[nz[-1]])] = True
            return out
        starts = np.searchsorted(bins, np.arange(size))
        y = np.maximum.reduceat(x, starts, axis=-1)
        return np.ascontiguousarray(np.maximum.reduceat(y, starts, axis=-2))
    if size % s == 0 and x.shape[-2] == s:                  # whole bins: repeat
        f = size // s
        return np.repeat(np.repeat(x, f, axis=-2), f, axis=-1)
    idx = bin_of(size, s)
    return np.ascontiguousarray(x[..., idx, :][..., :, idx])


def sample_centres(x: np.ndarray, size: int) -> np.ndarray:
    """(..., S, S) -> (..., size, size) by reading each bin's centre (for smooth fields)."""
    s = x.shape[-1]
    if s == size:
        return x
    idx = np.minimum(((np.arange(size) + 0.5) * s / size).astype(int), s - 1)
    return np.ascontiguousarray(x[..., idx, :][..., :, idx])


def paste(base: np.ndarray, patch: np.ndarray, win: CropWindow, where: np.ndarray) -> np.ndarray:
    """Copy ``patch`` ((C, side, side)) into ``base`` ((C, H, W)) inside the window, only at
    cells where ``where`` ((H, W) bool) is True. Returns a new array."""
    out = base.copy()
    _, h, w = base.shape
    r0, r1, c0, c1 = _overlap(win, h, w)
    if r1 <= r0 or c1 <= c0:
        return out
    sub = patch[:, r0 - win.top:r1 - win.top, c0 - win.left:c1 - win.left]
    m = where[r0:r1, c0:c1]
    np.copyto(out[:, r0:r1, c0:c1], sub, where=m[None])
    return out


# ---- fixed metric crop (new configs: ``coupling.crop_mode = 'metric'``) ---------------------

def metric_window(observed: np.ndarray, side_cells: int) -> CropWindow:
    """A square of ``side_cells`` map cells centred on the bounding box of ``observed``.

    The metric scale is then the same for every map (``side_cells x resolution`` metres,
    resized to the model's L), at training and at inference."""
    rows = np.flatnonzero(observed.any(axis=1))
    cols = np.flatnonzero(observed.any(axis=0))
    if rows.size == 0:
        raise EmptyMapError('the partial map has no observed cell')
    cr, cc = (rows[0] + rows[-1] + 1) / 2.0, (cols[0] + cols[-1] + 1) / 2.0
    return CropWindow(int(round(cr - side_cells / 2.0)), int(round(cc - side_cells / 2.0)),
                      int(side_cells))


def known_fraction(observed: np.ndarray, size: int) -> np.ndarray:
    """(size, size) float32: the share of observed map cells in each model pixel's bin."""
    s = observed.shape[-1]
    bins = bin_of(s, size)
    starts = np.searchsorted(bins, np.arange(size))
    counts = np.diff(np.append(starts, s))
    x = np.add.reduceat(observed.astype(np.float32), starts, axis=-1)
    x = np.add.reduceat(x, starts, axis=-2)
    return (x / np.outer(counts, counts)).astype(np.float32)


@dataclass
class ModelGrid:
    """A partial map on the model's grid (metric crop).

    ``partial``: (C, L, L) float32, max over each pixel's bin (a pixel with any observed
    cell shows what was seen there). ``seen_any``: (L, L) bool, some cell observed.
    ``frozen``: (L, L) bool, every cell observed: these pixels never change. The rest
    (unknown pixels and the boundary ring of partly seen ones) is imagined."""

    window: CropWindow
    partial: np.ndarray
    seen_any: np.ndarray
    frozen: np.ndarray


def to_model_grid(data: np.ndarray, observed: np.ndarray, side_cells: int,
                  size: int) -> ModelGrid:
    """Cut the metric window of a (C, H, W) map about ``observed`` ((H, W) bool), resize to L."""
    win = metric_window(observed, side_cells)
    obs = extract(observed[None], win)[0]
    frac = known_fraction(obs, size)
    part = resize(extract(np.asarray(data), win), size).astype(np.float32)
    return ModelGrid(win, part, frac > 0, frac >= 1.0 - 1e-6)
