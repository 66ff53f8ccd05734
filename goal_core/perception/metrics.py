"""Segmentation and map metrics (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Sequence

import numpy as np


def confusion_matrix(pred: np.ndarray, gt: np.ndarray, n_classes: int) -> np.ndarray:
    """(n_classes, n_classes) int64 counts, rows = ground truth; gt outside [0, n) is skipped."""
    pred = np.asarray(pred, np.int64).ravel()
    gt = np.asarray(gt, np.int64).ravel()
    ok = (gt >= 0) & (gt < n_classes)
    p = np.clip(pred[ok], 0, n_classes - 1)
    return np.bincount(gt[ok] * n_classes + p, minlength=n_classes ** 2).reshape(n_classes, n_classes)


@dataclass
class IoUReport:
    """Per-class IoU (NaN where a class is absent from both prediction and ground truth)."""

    iou: np.ndarray
    support: np.ndarray

    @property
    def miou(self) -> float:
        """Mean over classes present in the ground truth."""
        present = self.support > 0
        return float(np.nanmean(self.iou[present])) if present.any() else float('nan')

    def miou_over(self, classes: Sequence[int]) -> float:
        """Mean IoU over those of ``classes`` present in the ground truth."""
        idx = np.asarray(classes, dtype=np.int64)
        idx = idx[self.support[idx] > 0]
        return float(np.nanmean(self.iou[idx])) if len(idx) else float('nan')

    def as_dict(self, names: Sequence[str]) -> Dict[str, float]:
        return {n: (None if np.isnan(v) else round(float(v), 4))
                for n, v in zip(names, self.iou)}


def iou_from_confusion(cm: np.ndarray) -> IoUReport:
    tp = np.diag(cm).astype(np.float64)
    union = cm.sum(0) + cm.sum(1) - tp
    with np.errstate(invalid='ignore', divide='ignore'):
        iou = np.where(union > 0, tp / union, np.nan)
    return IoUReport(iou, cm.sum(1))


def mask_iou(pred: np.ndarray, gt: np.ndarray) -> float:
    """IoU of two boolean masks (NaN when both are empty)."""
    pred, gt = np.asarray(pred, bool), np.asarray(gt, bool)
    union = (pred | gt).sum()
    return float((pred & gt).sum() / union) if union else float('nan')
