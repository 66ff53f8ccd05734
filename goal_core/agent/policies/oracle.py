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
                n_samples: Optional[int] = None) -> OracleImagination:
        data = resample_to(self.truth, partial)
        imagined = SemanticMap(data, partial.geometry, partial.categories)
        prob = imagined.category(target).copy()
        if prob.max() <= 0:
            prob = self._beacon(partial, target, prob)
        cell = None
        if prob.max() > 0:
            cell = tuple(int(v) for v in np.unravel_index(int(np.argmax(prob)), prob.shape))
        return OracleImagination(imagined, prob, cell, prob.max() > 0)


    def _beacon(self, partial: SemanticMap, target: str, prob: np.ndarray) -> np.ndarray:
        """No target inside the agent's map yet: mark the map cell nearest (straight line)
        to the nearest true instance, so the oracle heads for it."""
        cells = self.truth.category(target) > 0.5
        if not cells.any():
            return prob
        rr, cc = np.nonzero(cells)
        tx, ty = self.truth.geometry.cell_to_world(rr, cc)
        g = partial.geometry
        x0, x1, y0, y1 = g.extent_m
        cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        k = int(np.argmin((tx - cx) ** 2 + (ty - cy) ** 2))
        half = g.resolution_m / 2.0
        px = float(np.clip(tx[k], x0 + half, x1 - half))
        py = float(np.clip(ty[k], y0 + half, y1 - half))
        r, c = (int(v) for v in g.world_to_cell(px, py))
        out = prob.copy()
        out[r, c] = 1.0
        return out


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
