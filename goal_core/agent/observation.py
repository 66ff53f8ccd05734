"""What the agent receives each step, and the mapper interface that turns it into a map."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional, Protocol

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
    """A mapper's result: the current map and seconds spent per stage."""

    semantic: SemanticMap
    timings: Dict[str, float] = field(default_factory=dict)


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
        if obs.visible is None:
            raise ValueError('EvidenceMapper needs Observation.visible')
        np.maximum(self.semantic.data, obs.visible.data, out=self.semantic.data)
        return MapUpdate(self.semantic, {})
