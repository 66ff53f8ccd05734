"""What the agent receives each step, and the mapper interface that turns it into a map."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Protocol, Tuple

import numpy as np

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry, SemanticMap


@dataclass
class Observation:
    """One step's sensing.

    Attributes:
        pose: agent base pose in the map frame (metres, rad), e.g. from odometry.
        rgb: (H, W, 3) uint8 image (learned mode).
        depth_m: (H, W) float32 metres along the optical axis, 0 = no return.
        labels: (H, W) int16 ground-truth labels (-1 none, 0..K-1 categories, K wall,
            K+1 floor) for the ground-truth-label mode.
        T_map_optical: 4x4 camera pose (optical frame z forward, x right, y down).
        collided: the simulator's (or bumper's) collision flag for the last step, if known.
        visible: pre-projected evidence on the agent's grid (2-D visibility mode).
    """

    pose: Pose2D
    rgb: Optional[np.ndarray] = None
    depth_m: Optional[np.ndarray] = None
    labels: Optional[np.ndarray] = None
    T_map_optical: Optional[np.ndarray] = None
    collided: Optional[bool] = None
    visible: Optional[SemanticMap] = None


@dataclass
class MapUpdate:
    """A mapper's result: the current map and seconds spent per stage.

    ``changed``: (r0, r1, c0, c1) box holding every cell this update changed, if the
    mapper knows it (None = anything may have changed); lets the agent refresh its
    per-cell summaries locally. ``tentative``: sorted flat indices into the (K, H, W)
    category stack of ``semantic`` of the cells the detection rule holds tentative (learned
    mode, ``DetectionConfig.tentative_confidence``; None = the mapper has none)."""

    semantic: SemanticMap
    timings: Dict[str, float] = field(default_factory=dict)
    changed: Optional[Tuple[int, int, int, int]] = None
    tentative: Optional[np.ndarray] = None


class Mapper(Protocol):
    """Turns observations into the agent's semantic map."""

    def reset(self, geometry: MapGeometry) -> None:
        """Start an empty map on ``geometry``."""

    def update(self, obs: Observation) -> MapUpdate:
        """Fuse one observation; return the current map."""


class EvidenceMapper:
    """Fuses ``Observation.visible`` maps by element-wise max (2-D visibility mode, tests)."""

    def __init__(self, categories=None):
        self.categories = categories
        self.semantic: Optional[SemanticMap] = None

    def reset(self, geometry: MapGeometry) -> None:
        self.semantic = SemanticMap.empty(geometry, self.categories)

    def update(self, obs: Observation) -> MapUpdate:
        """Fuse ``obs.visible``: a map on this grid, or on any grid whose cells line up with
        it (e.g. ``goal_core.eval.visibility.visible_window``); cells outside are dropped."""
        if obs.visible is None:
            raise ValueError('EvidenceMapper needs Observation.visible')
        box = fuse_aligned(self.semantic, obs.visible)
        return MapUpdate(self.semantic, {}, changed=box)


def fuse_aligned(dst: SemanticMap, src: SemanticMap) -> Tuple[int, int, int, int]:
    """Element-wise max of ``src`` into ``dst`` where their cell grids overlap (in place);
    returns the (r0, r1, c0, c1) box of ``dst`` that was touched (empty if none).

    The grids must have the same resolution and origins a whole number of cells apart."""
    g, s = dst.geometry, src.geometry
    if g == s:
        np.maximum(dst.data, src.data, out=dst.data)
        return (0, g.height, 0, g.width)
    if abs(g.resolution_m - s.resolution_m) > 1e-9:
        raise ValueError(f'cannot fuse a {s.resolution_m} m grid into a {g.resolution_m} m grid')
    dc = (s.origin_xy_m[0] - g.origin_xy_m[0]) / g.resolution_m
    dr = (s.origin_xy_m[1] - g.origin_xy_m[1]) / g.resolution_m
    r_off, c_off = int(round(dr)), int(round(dc))
    if abs(dr - r_off) > 1e-3 or abs(dc - c_off) > 1e-3:
        raise ValueError('evidence grid is not aligned with the map cells '
                         f'(offset {dr:.3f}, {dc:.3f} cells)')
    r0, c0 = max(r_off, 0), max(c_off, 0)
    r1, c1 = min(r_off + s.height, g.height), min(c_off + s.width, g.width)
    if r0 >= r1 or c0 >= c1:
        return (0, 0, 0, 0)
    view = dst.data[:, r0:r1, c0:c1]
    np.maximum(view, src.data[:, r0 - r_off:r1 - r_off, c0 - c_off:c1 - c_off], out=view)
    return (r0, r1, c0, c1)
