"""The per-frame baseline (paper table 3, row 1): 2-D labels projected straight into the map.

SemExp/PONI label every frame with a 2-D detector and splat those labels into the map.
Our renderer gives perfect per-pixel labels, so to keep the comparison with the 3-D
segmenter fair we corrupt them the way a 2-D detector errs (``CorruptionConfig``):

* flips: a whole object segment gets another object category (a misclassification);
* dropouts: a whole object segment loses its label (a missed detection);
* boundary erosion: pixels within ``erosion_px`` of a segment boundary lose their label
  (mask bleeding at object edges is what makes 2-D maps smear);
* pixel noise: independent per-pixel flips to a random object category.

Only object pixels (ids 0..20) are corrupted. Like SemExp, the baseline predicts no
wall/floor classes: those pixels become unlabelled and free/obstacle come from the height
bands. ``PerFrameLabeler`` then fuses the labels SemExp-style (``'max'``: a category seen
once in a voxel stays) or by majority vote, via ``SemanticMapper``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np
from scipy import ndimage

from goal_core.perception.labels import IGNORE_LABEL, NUM_CATEGORIES
from goal_core.perception.semantic_mapper import SemanticMapper, SemanticMapperConfig


@dataclass(frozen=True)
class CorruptionConfig:
    """Rates are probabilities per object segment (flip, dropout) or per pixel (noise)."""

    flip_rate: float = 0.15
    dropout_rate: float = 0.15
    erosion_px: int = 2
    pixel_noise_rate: float = 0.0
    keep_structure_labels: bool = False
    seed: int = 0

    def __post_init__(self):
        for name in ('flip_rate', 'dropout_rate', 'pixel_noise_rate'):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {v}')
        if self.erosion_px < 0:
            raise ValueError('erosion_px must be >= 0')


def _boundaries(segments: np.ndarray, width_px: int) -> np.ndarray:
    """(H,W) bool: pixels within ``width_px`` of a change of segment id."""
    edge = np.zeros(segments.shape, bool)
    dv = segments[1:] != segments[:-1]
    dh = segments[:, 1:] != segments[:, :-1]
    edge[1:] |= dv
    edge[:-1] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    if width_px > 1:
        edge = ndimage.binary_dilation(edge, iterations=width_px - 1)
    return edge


def corrupt_labels(labels: np.ndarray, instances: Optional[np.ndarray], cfg: CorruptionConfig,
                   rng: np.random.Generator) -> np.ndarray:
    """A corrupted copy of a (H,W) label image (``labels.LABEL_NAMES`` ids, -1 none).

    ``instances`` (H,W) object ids define the segments; without them each label id is one
    segment.
    """
    labels = np.asarray(labels)
    out = labels.astype(np.int16, copy=True)
    is_obj = (labels >= 0) & (labels < NUM_CATEGORIES)
    if not cfg.keep_structure_labels:
        out[~is_obj] = IGNORE_LABEL
    seg = np.where(is_obj, (np.asarray(instances) if instances is not None else labels), -1)
    seg = seg.astype(np.int64)
    ids = np.unique(seg[is_obj])
    if len(ids):
        u = rng.random(len(ids))
        flip = ids[u < cfg.flip_rate]
        drop = ids[(u >= cfg.flip_rate) & (u < cfg.flip_rate + cfg.dropout_rate)]
        for sid in flip:
            m = seg == sid
            old = int(out[m][0])
            out[m] = (old + rng.integers(1, NUM_CATEGORIES)) % NUM_CATEGORIES
        if len(drop):
            out[np.isin(seg, drop)] = IGNORE_LABEL
    if cfg.pixel_noise_rate > 0:
        noisy = is_obj & (rng.random(labels.shape) < cfg.pixel_noise_rate)
        out[noisy] = rng.integers(0, NUM_CATEGORIES, int(noisy.sum()))
    if cfg.erosion_px > 0:
        out[_boundaries(seg, cfg.erosion_px) & is_obj] = IGNORE_LABEL
    return out


class PerFrameLabeler:
    """Per-frame 2-D labels (corrupted ground truth) -> voxels -> map; SemExp-style baseline.

    ``integrate(frame.rgb, frame.depth_m, K, T, labels=frame.labels, instances=...)``; the map
    comes from ``semantic_map()`` exactly as for the 3-D segmenter.
    """

    def __init__(self, corruption: CorruptionConfig = CorruptionConfig(),
                 cfg: SemanticMapperConfig = None, fusion: str = 'max'):
        base = cfg or SemanticMapperConfig()
        self.corruption = corruption
        self.mapper = SemanticMapper(None, replace(base, frame_label_fusion=fusion))
        self.rng = np.random.default_rng(corruption.seed)

    def integrate(self, rgb, depth, intrinsics, T_map_optical, labels: np.ndarray,
                  instances: Optional[np.ndarray] = None, depth_unit: str = 'm'):
        noisy = corrupt_labels(labels, instances, self.corruption, self.rng)
        return self.mapper.integrate(rgb, depth, intrinsics, T_map_optical, depth_unit, noisy)

    def voxel_labels(self) -> np.ndarray:
        """(N,) majority corrupted label per voxel, in ``mapper.mapper.cloud()`` order."""
        return self.mapper.mapper.voxels.majority_labels()

    def semantic_map(self, geometry=None):
        return self.mapper.semantic_map(geometry)
