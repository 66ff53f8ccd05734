"""``SemanticMapper``: RGB-D frames -> voxel cloud -> (segment every k frames) -> SemanticMap.

The facade GOAL's agent uses (paper 4.3): frames are integrated into a ``PointCloudMapper``;
every ``segment_every`` integrated frames the whole cloud is segmented at once (the
``Segmenter`` sees all history, GOAL re-segments every 5 goal steps); ``semantic_map()``
projects the labelled cloud onto a grid that grows with the explored area (or a window
re-centred on the agent).

Label sources: a segmenter (anything with ``segment(points, colors) -> Segmentation``), or
per-pixel labels passed to ``integrate`` (the per-frame baseline and oracle runs), fused per
voxel by majority vote (``'vote'``) or, SemExp-style, by keeping every label ever seen
(``'max'``). Numpy only; torch is needed only by the segmenter you pass in.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Optional, Tuple

import numpy as np

from goal_core.categories import get_category_set
from goal_core.geometry import CameraIntrinsics
from goal_core.maps import CELL_SIZE_M, MapGeometry
from goal_core.perception.config import MappingConfig, ProjectionConfig
from goal_core.perception.labels import NUM_CLASSES
from goal_core.perception.pointcloud import IntegrationResult, PointCloudMapper
from goal_core.perception.projection import (ProjectedMap, map_geometry_for, project_to_map,
                                             window_geometry)

logger = logging.getLogger(__name__)

MAP_MODES = ('grow', 'window')
FUSIONS = ('vote', 'max')


@dataclass(frozen=True)
class SemanticMapperConfig:
    """Attributes:
        segment_every: integrated frames between two segmentations of the whole cloud.
        map_mode: 'grow' (covers everything seen, never shrinks) or 'window' (fixed
            ``window_size_m`` square, re-centred when the agent nears its border).
        margin_m: unknown border kept around the cloud in 'grow' mode.
        frame_label_fusion: how per-pixel labels given to ``integrate`` are fused per voxel.
    """

    mapping: MappingConfig = field(default_factory=MappingConfig)
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    segment_every: int = 5
    map_mode: str = 'grow'
    margin_m: float = 1.0
    window_size_m: float = 24.0
    recentre_fraction: float = 0.2
    frame_label_fusion: str = 'vote'
    category_set: str = 'mp3d21'
    resolution_m: float = CELL_SIZE_M

    def __post_init__(self):
        if self.map_mode not in MAP_MODES:
            raise ValueError(f'map_mode must be one of {MAP_MODES}, got {self.map_mode!r}')
        if self.frame_label_fusion not in FUSIONS:
            raise ValueError(f'frame_label_fusion must be one of {FUSIONS}')
        if self.segment_every < 1:
            raise ValueError('segment_every must be >= 1')


class SemanticMapper:
    """Integrate frames, segment every k frames, project to a ``SemanticMap``."""

    def __init__(self, segmenter=None, cfg: SemanticMapperConfig = SemanticMapperConfig()):
        self.cfg = cfg
        self.segmenter = segmenter
        mapping = cfg.mapping if segmenter is not None else replace(
            cfg.mapping, n_label_classes=max(cfg.mapping.n_label_classes, NUM_CLASSES))
        self.mapper = PointCloudMapper(mapping)
        self.categories = get_category_set(cfg.category_set)
        self.geometry: Optional[MapGeometry] = None
        self._since_segment = 0
        self._agent_xy: Tuple[float, float] = (0.0, 0.0)
        self.last_segment_s = 0.0

    def reset(self) -> None:
        self.mapper.reset()
        self.geometry = None
        self._since_segment = 0

    def integrate(self, rgb, depth, intrinsics: CameraIntrinsics, T_map_optical,
                  depth_unit: str = 'm', labels: Optional[np.ndarray] = None) -> IntegrationResult:
        """Merge a frame (see ``PointCloudMapper.integrate``); segments every k frames."""
        res = self.mapper.integrate(rgb, depth, intrinsics, T_map_optical, depth_unit,
                                    labels=labels if self.segmenter is None else None)
        if res.skipped:
            return res
        self._agent_xy = (float(T_map_optical[0][3]), float(T_map_optical[1][3]))
        self._since_segment += 1
        if self.segmenter is not None and self._since_segment >= self.cfg.segment_every:
            self.segment()
        return res

    def segment(self) -> None:
        """Segment the whole current cloud now and store per-voxel labels."""
        if self.segmenter is None or len(self.mapper) == 0:
            return
        pts, cols = self.mapper.cloud()
        seg = self.segmenter.segment(pts, cols)
        n = len(pts)
        self.mapper.voxels.seg_label[:n] = seg.labels
        self.mapper.voxels.seg_conf[:n] = seg.confidence
        self.last_segment_s = float(getattr(seg, 'elapsed_s', 0.0))
        self._since_segment = 0

    def labelled_cloud(self):
        """(points (N,3), labels (N,), confidence (N,)) used for the projection."""
        vox = self.mapper.voxels
        pts, _ = self.mapper.cloud()
        if self.segmenter is not None:
            return pts, vox.seg_label[:vox.n].astype(np.int64), vox.seg_conf[:vox.n].copy()
        hist = vox.label_hist[:vox.n]
        if self.cfg.frame_label_fusion == 'vote':
            lab = vox.majority_labels().astype(np.int64)
            return pts, lab, np.ones(len(lab), np.float32)
        rows, lab = np.nonzero(hist)   # 'max': every label ever seen in a voxel counts
        bare = np.flatnonzero(hist.max(axis=1) == 0)   # never labelled: geometry only
        rows = np.concatenate([rows, bare])
        lab = np.concatenate([lab, np.full(len(bare), -1)]).astype(np.int64)
        return pts[rows], lab, np.ones(len(lab), np.float32)

    def _geometry(self, pts: np.ndarray) -> MapGeometry:
        cfg = self.cfg
        if cfg.map_mode == 'window':
            return window_geometry(self._agent_xy, cfg.window_size_m, self.geometry,
                                   cfg.recentre_fraction, cfg.resolution_m)
        return map_geometry_for(pts, self.geometry, cfg.margin_m, cfg.resolution_m)

    def semantic_map(self, geometry: Optional[MapGeometry] = None) -> ProjectedMap:
        """Project the labelled cloud onto ``geometry`` (or the mapper's own growing grid).

        Re-projects the whole cloud (O(voxels), a few tens of ms per 100k voxels), because a
        re-segmentation may change any voxel's label; call it when a map is needed, not per
        frame."""
        pts, lab, conf = self.labelled_cloud()
        if geometry is None:
            geometry = self.geometry = self._geometry(pts)
        return project_to_map(pts, lab, conf, geometry, self.cfg.projection, self.categories)
