"""Point-cloud segmentation with a trained ``SparseUNet``, and its checkpoint format.

A checkpoint is a ``torch.save``d dict of plain values (loadable with
``weights_only=True``): ``format``, ``unet`` (the ``UNetConfig`` as a dict),
``label_names``, ``state_dict`` and free-form ``meta`` (training step, data, metrics).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, Optional, Union

import numpy as np
import torch

from goal_core.assets import find_asset
from goal_core.atomic import atomic_save_with
from goal_core.config import from_dict, to_dict
from goal_core.perception.config import UNetConfig
from goal_core.perception.labels import LABEL_NAMES, NUM_CLASSES
from goal_core.perception.sparse_unet import SparseUNet, voxelize

logger = logging.getLogger(__name__)

CHECKPOINT_FORMAT = 'goal-segmentation/1'
DEFAULT_MODEL_NAME = 'spunet16'
DEFAULT_CHECKPOINT = f'models/segmentation_{DEFAULT_MODEL_NAME}.pt'


class CheckpointError(ValueError):
    """A file that is not a usable segmentation checkpoint."""


@dataclass
class Segmentation:
    """Per-point result: ``labels`` (N,) int16 ids (``labels.LABEL_NAMES``), ``confidence``
    (N,) float32 softmax maximum, ``elapsed_s`` wall time of ``segment``."""

    labels: np.ndarray
    confidence: np.ndarray
    elapsed_s: float = 0.0


def save_checkpoint(path: Union[str, Path], model: SparseUNet, meta: Dict[str, Any] = None,
                    extra: Dict[str, Any] = None, half: bool = False) -> None:
    """Atomically write a checkpoint (``extra`` adds top-level entries, e.g. optimiser state).

    ``half`` stores floating-point tensors as float16 (shipped weights: half the size; they
    are cast back to float32 on load).
    """
    weights = model.state_dict()
    if half:
        weights = {k: v.half() if v.is_floating_point() else v for k, v in weights.items()}
    state = {'format': CHECKPOINT_FORMAT, 'unet': to_dict(model.cfg),
             'label_names': list(LABEL_NAMES), 'state_dict': weights,
             'meta': dict(meta or {})}
    state.update(extra or {})
    atomic_save_with(path, lambda tmp: torch.save(state, tmp))
    os.chmod(path, 0o644)   # a shipped file must be readable by every user of an install


def load_checkpoint(path: Union[str, Path]) -> Dict[str, Any]:
    """Read and validate a checkpoint dict (``CheckpointError`` on anything unexpected)."""
    try:
        state = torch.load(path, map_location='cpu', weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as exc:  # torch raises several types for corrupt files
        raise CheckpointError(f'{path}: not a readable torch checkpoint ({exc})') from exc
    if not isinstance(state, dict) or state.get('format') != CHECKPOINT_FORMAT:
        raise CheckpointError(f'{path}: not a {CHECKPOINT_FORMAT} checkpoint')
    if tuple(state.get('label_names', ())) != LABEL_NAMES:
        raise CheckpointError(f'{path}: label set differs from goal_core.perception.labels')
    return state


def model_from_state(state: Dict[str, Any]) -> SparseUNet:
    cfg = from_dict(UNetConfig, state['unet'])
    if cfg.num_classes != NUM_CLASSES:
        raise CheckpointError(f'checkpoint has {cfg.num_classes} classes, expected {NUM_CLASSES}')
    model = SparseUNet(cfg)
    model.load_state_dict(state['state_dict'])
    return model


class Segmenter:
    """Labels points with a ``SparseUNet``: ``Segmenter.from_checkpoint(None).segment(p, c)``."""

    def __init__(self, model: SparseUNet, meta: Optional[Dict[str, Any]] = None):
        self.model = model.eval()
        self.cfg = model.cfg
        self.meta = dict(meta or {})

    @classmethod
    def from_checkpoint(cls, path: Optional[Union[str, Path]] = None) -> 'Segmenter':
        """Load ``path``, or the shipped default ``models/segmentation_spunet16.pt`` when None."""
        path = find_asset(DEFAULT_CHECKPOINT) if path is None else Path(path)
        state = load_checkpoint(path)
        logger.info('loaded segmentation model %s (%s)', path, state.get('meta', {}).get('step'))
        return cls(model_from_state(state), state.get('meta'))

    @torch.no_grad()
    def logits(self, points: np.ndarray, colors: np.ndarray) -> torch.Tensor:
        """(N, NUM_CLASSES) float32 per-point logits (points sharing a voxel share a row)."""
        batch = voxelize([(points, colors)], self.cfg.voxel_size_m, features=self.cfg.features)
        return self.model(batch.tensor)[batch.point_to_voxel]

    def probabilities(self, points: np.ndarray, colors: np.ndarray) -> np.ndarray:
        """(N, NUM_CLASSES) float32 softmax per point; non-finite points get all zeros."""
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        colors = np.asarray(colors).reshape(-1, 3)
        if len(points) != len(colors):
            raise ValueError(f'{len(points)} points but {len(colors)} colours')
        out = np.zeros((len(points), NUM_CLASSES), np.float32)
        finite = np.isfinite(points).all(axis=1)
        if finite.any():
            out[finite] = torch.softmax(self.logits(points[finite], colors[finite]), 1).numpy()
        return out

    def segment(self, points: np.ndarray, colors: np.ndarray) -> Segmentation:
        """Label (N,3) map-frame points (metres) with (N,3) uint8 colours."""
        t0 = time.perf_counter()
        points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
        colors = np.asarray(colors).reshape(-1, 3)
        if len(points) != len(colors):
            raise ValueError(f'{len(points)} points but {len(colors)} colours')
        finite = np.isfinite(points).all(axis=1)
        labels = np.full(len(points), -1, dtype=np.int16)
        conf = np.zeros(len(points), dtype=np.float32)
        if finite.any():
            prob = torch.softmax(self.logits(points[finite], colors[finite]), dim=1)
            c, lab = prob.max(dim=1)
            labels[finite] = lab.numpy().astype(np.int16)
            conf[finite] = c.numpy()
        return Segmentation(labels, conf, time.perf_counter() - t0)
