"""The oracle: an "imaginer" that returns the true full map (the upper bound)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from goal_core.maps import SemanticMap


@dataclass
class OracleImagination:
    """Same fields as ``goal_core.imagination.imagine.ImaginationResult``."""

    imagined: SemanticMap
    target_prob: np.ndarray
    waypoint_cell: Optional[Tuple[int, int]]
    confident: bool
    elapsed_s: float = 0.0


class OracleImaginer:
    """``.imagine`` returns the ground-truth map resampled onto the agent's grid."""

    def __init__(self, truth: SemanticMap):
        self.truth = truth

    def imagine(self, partial: SemanticMap, target: str, n_steps: int = None,
                n_samples: int = 1) -> OracleImagination:
        data = resample_to(self.truth, partial)
        imagined = SemanticMap(data, partial.geometry, partial.categories)
        prob = imagined.category(target).copy()
        cell = None
        if prob.max() > 0:
            cell = tuple(int(v) for v in np.unravel_index(int(np.argmax(prob)), prob.shape))
        return OracleImagination(imagined, prob, cell, prob.max() > 0)


def resample_to(source: SemanticMap, like: SemanticMap) -> np.ndarray:
    """``source`` data on ``like``'s grid (nearest cell; zeros outside ``source``)."""
    if source.geometry == like.geometry:
        return source.data.copy()
    g = like.geometry
    rows, cols = np.mgrid[0:g.height, 0:g.width]
    x, y = g.cell_to_world(rows, cols)
    sr, sc = source.geometry.world_to_cell(x, y)
    ok = source.geometry.contains(sr, sc)
    out = np.zeros((source.data.shape[0],) + g.shape, np.float32)
    out[:, ok] = source.data[:, sr[ok], sc[ok]]
    return out
