"""The receiving side of an incremental cloud: voxels keyed by their 5 cm cell, replaced by a
full cloud, updated by the new/changed voxels of each frame (``goal/cloud/updates``).

Pure numpy, no ROS types. A voxel's mean position lies inside its cell, so the key of a
published point is the key of its voxel on the mapper's side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

_OFFSET = 1 << 20


def voxel_keys(points: np.ndarray, voxel_m: float) -> np.ndarray:
    """(N,) int64 keys of the cells of (N, 3) points (+-52 km range at 5 cm)."""
    q = np.floor(np.asarray(points, np.float64) / voxel_m).astype(np.int64) + _OFFSET
    return (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]


@dataclass
class CloudSnapshot:
    """The store's content (sorted by key).

    Attributes:
        points: (N, 3) float32 metres.
        colors: (N, 3) uint8.
        labels: (N,) int64 or None when no message carried labels.
    """

    points: np.ndarray
    colors: np.ndarray
    labels: Optional[np.ndarray]


class CloudStore:
    """Voxel cloud kept up to date from full clouds and per-frame updates."""

    def __init__(self, voxel_m: float = 0.05):
        self.voxel_m = float(voxel_m)
        self.clear()

    def clear(self) -> None:
        self.keys = np.zeros(0, np.int64)
        self.points = np.zeros((0, 3), np.float32)
        self.colors = np.zeros((0, 3), np.uint8)
        self.labels: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return len(self.keys)

    @staticmethod
    def _defaults(n, colors, labels):
        colors = np.full((n, 3), 128, np.uint8) if colors is None else np.asarray(colors,
                                                                                 np.uint8)
        return colors, None if labels is None else np.asarray(labels, np.int64)

    def replace(self, points, colors=None, labels=None) -> None:
        """The whole cloud (a full ``goal/cloud`` message)."""
        self.clear()
        self.update(points, colors, labels)

    def update(self, points, colors=None, labels=None) -> None:
        """New or changed voxels: each replaces the stored voxel of its cell."""
        pts = np.asarray(points, np.float32).reshape(-1, 3)
        colors, labels = self._defaults(len(pts), colors, labels)
        keys = voxel_keys(pts, self.voxel_m)
        keys, first = np.unique(keys[::-1], return_index=True)    # last copy of a key wins
        idx = len(pts) - 1 - first
        pts, colors = pts[idx], colors[idx]
        labels = None if labels is None else labels[idx]
        if labels is not None and self.labels is None:
            self.labels = np.full(len(self.keys), -1, np.int64)
        if labels is None and self.labels is not None:
            labels = np.full(len(pts), -1, np.int64)
        keep = ~np.isin(self.keys, keys, assume_unique=True)
        all_keys = np.concatenate([self.keys[keep], keys])
        order = np.argsort(all_keys, kind='stable')
        self.keys = all_keys[order]
        self.points = np.concatenate([self.points[keep], pts])[order]
        self.colors = np.concatenate([self.colors[keep], colors])[order]
        if self.labels is not None:
            self.labels = np.concatenate([self.labels[keep], labels])[order]

    def snapshot(self) -> CloudSnapshot:
        return CloudSnapshot(self.points, self.colors, self.labels)
