"""``SemanticMapper``: RGB-D frames -> voxel cloud -> (segment every k frames) -> SemanticMap.

The facade GOAL's agent uses (paper 4.3): frames are integrated into a ``PointCloudMapper``;
every ``segment_every`` integrated frames the cloud is segmented; ``semantic_map()``
projects the labelled cloud onto a grid that grows with the explored area (or a window
re-centred on the agent).

Segmentation modes (``SemanticMapperConfig.segmentation``):

* ``'incremental'`` (default): bounded-cost passes over windows around the voxels that
  appeared since the last pass (``goal_core.perception.incremental``); each voxel keeps
  fused class probabilities, so its label and confidence improve as more context arrives;
* ``'full'``: the whole cloud at once, as GOAL does (cost grows with the explored area).

``voxel_labels()`` returns everything a detection rule needs per voxel (``VoxelLabels``:
label, confidence, how often it was labelled, in how many frames it was seen).

Label sources: a segmenter (anything with ``segment(points, colors) -> Segmentation``), or
per-pixel labels passed to ``integrate`` (the per-frame baseline and oracle runs), fused per
voxel by majority vote (``'vote'``) or, SemExp-style, by keeping every label ever seen
(``'max'``). Numpy only; torch is needed only by the segmenter you pass in.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import Optional, Tuple

import numpy as np

from goal_core.categories import get_category_set
from goal_core.geometry import CameraIntrinsics
from goal_core.maps import CELL_SIZE_M, MapGeometry
from goal_core.perception.config import MappingConfig, ProjectionConfig
from goal_core.perception.fused import decode_fused, encode_fused
from goal_core.perception.incremental import IncrementalConfig, segment_pass, segmenter_probabilities
from goal_core.perception.labels import NUM_CLASSES
from goal_core.perception.pointcloud import IntegrationResult, PointCloudMapper
from goal_core.perception.projection import (ProjectedMap, map_geometry_for, project_to_map,
                                             window_geometry)

logger = logging.getLogger(__name__)

MAP_MODES = ('grow', 'window')
FUSIONS = ('vote', 'max')
SEGMENTATION_MODES = ('incremental', 'full')


@dataclass(frozen=True)
class VoxelLabels:
    """Per-voxel labelling state of a ``SemanticMapper`` (all arrays (N,), row order of
    ``mapper.cloud()``; a snapshot, safe to keep).

    Attributes:
        points: (N,3) float32 mean voxel positions, map frame, metres (z = height above floor).
        labels: int16 class ids (``labels.LABEL_NAMES``), -1 = not labelled yet.
        confidence: float32 in [0, 1]: fused probability of ``labels`` (segmenter), or the
            share of the voxel's per-pixel labels that agree with ``labels`` (label input).
        n_labelled: uint16 how many times the voxel was labelled: segmentation passes that
            scored it (segmenter) or frames that gave it a per-pixel label (label input).
        frames_seen: uint16 integrated frames in which the voxel received points
            (sightings; saturates at 65535).
        first_seen, last_seen: int64 frame indices (``PointCloudMapper.frame_index``) of the
            first and latest observation.
        probabilities: (N, NUM_CLASSES) float32 fused class probabilities (segmenter only,
            with ``with_probabilities=True``), else None.
    """

    points: np.ndarray
    labels: np.ndarray
    confidence: np.ndarray
    n_labelled: np.ndarray
    frames_seen: np.ndarray
    first_seen: np.ndarray
    last_seen: np.ndarray
    probabilities: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class SegmentReport:
    """What one ``SemanticMapper.segment`` call did: ``n_passes`` network runs on
    ``n_segmented`` voxels in total (context included), ``n_updated`` voxels fused,
    ``n_unlabelled`` voxels still never labelled afterwards, ``elapsed_s`` wall time."""

    n_passes: int = 0
    n_segmented: int = 0
    n_updated: int = 0
    n_unlabelled: int = 0
    elapsed_s: float = 0.0


@dataclass(frozen=True)
class SemanticMapperConfig:
    """Attributes:
        segment_every: integrated frames between two segmentations of the whole cloud.
        map_mode: 'grow' (covers everything seen, never shrinks) or 'window' (fixed
            ``window_size_m`` square, re-centred when the agent nears its border).
        margin_m: unknown border kept around the cloud in 'grow' mode.
        frame_label_fusion: how per-pixel labels given to ``integrate`` are fused per voxel.
        segmentation: 'incremental' (bounded windows, default) or 'full' (whole cloud).
        incremental: window sizes and budget of one incremental pass.
        max_passes: incremental passes per ``segment()`` call at most (each within the
            budget); voxels left over wait for the next call.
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
    segmentation: str = 'incremental'
    incremental: IncrementalConfig = field(default_factory=IncrementalConfig)
    max_passes: int = 1

    def __post_init__(self):
        if self.map_mode not in MAP_MODES:
            raise ValueError(f'map_mode must be one of {MAP_MODES}, got {self.map_mode!r}')
        if self.frame_label_fusion not in FUSIONS:
            raise ValueError(f'frame_label_fusion must be one of {FUSIONS}')
        if self.segment_every < 1:
            raise ValueError('segment_every must be >= 1')
        if self.segmentation not in SEGMENTATION_MODES:
            raise ValueError(f'segmentation must be one of {SEGMENTATION_MODES}, '
                             f'got {self.segmentation!r}')
        if self.max_passes < 1:
            raise ValueError('max_passes must be >= 1')


class SemanticMapper:
    """Integrate frames, segment every k frames, project to a ``SemanticMap``."""

    def __init__(self, segmenter=None, cfg: SemanticMapperConfig = SemanticMapperConfig()):
        self.cfg = cfg
        self.segmenter = segmenter
        mapping = cfg.mapping if segmenter is not None else replace(
            cfg.mapping, n_label_classes=max(cfg.mapping.n_label_classes, NUM_CLASSES))
        self.mapper = PointCloudMapper(mapping, NUM_CLASSES if segmenter is not None else 0)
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

    def segment(self, full: Optional[bool] = None, flush: bool = False) -> SegmentReport:
        """Label the cloud now: incremental passes (bounded cost) or, with ``full`` (default:
        ``cfg.segmentation == 'full'``), the whole cloud at once (replacing earlier labels).
        ``flush``: incremental passes also take columns not yet due (call it repeatedly
        until ``n_passes == 0`` to label every voxel, e.g. at the end of an episode)."""
        if self.segmenter is None or len(self.mapper) == 0:
            return SegmentReport()
        t0 = time.perf_counter()
        vox = self.mapper.voxels
        n = vox.n
        pts, cols = self.mapper.cloud()
        if full if full is not None else self.cfg.segmentation == 'full':
            vox.seg_prob[:n] = encode_fused(segmenter_probabilities(self.segmenter, pts, cols),
                                            vox.seg_prob.dtype)
            vox.seg_count[:n] = np.minimum(vox.seg_count[:n].astype(np.int64) + 1, 2 ** 16 - 1)
            rows = np.arange(n)
            passes, seen = 1, n
        else:
            passes, seen, rows = 0, 0, []
            for _ in range(self.cfg.max_passes):
                stats = segment_pass(self.segmenter, pts, cols, vox.seg_prob[:n],
                                     vox.seg_count[:n], vox.first_seen[:n], self.cfg.incremental,
                                     flush)
                if stats is None:
                    break
                passes += 1
                seen += stats.n_context
                rows.append(stats.updated)
                if stats.n_dirty_left == 0:
                    break
            rows = np.unique(np.concatenate(rows)) if rows else np.zeros(0, np.int64)
        if len(rows):
            prob = decode_fused(vox.seg_prob[rows])
            vox.seg_label[rows] = prob.argmax(axis=1).astype(np.int16)
            vox.seg_conf[rows] = prob.max(axis=1)
        self.last_segment_s = time.perf_counter() - t0
        self._since_segment = 0
        return SegmentReport(passes, seen, len(rows), int(np.count_nonzero(vox.seg_count[:n] == 0)),
                             self.last_segment_s)

    def voxel_labels(self, with_probabilities: bool = False) -> VoxelLabels:
        """Per-voxel labels, confidence, labelling and sighting counts (``VoxelLabels``)."""
        vox = self.mapper.voxels
        n = vox.n
        pts, _ = self.mapper.cloud()
        if self.segmenter is not None:
            lab, conf = vox.seg_label[:n].copy(), vox.seg_conf[:n].copy()
            prob = decode_fused(vox.seg_prob[:n]) if with_probabilities else None
        else:
            hist = vox.label_hist[:n]
            lab = vox.majority_labels()
            total = hist.sum(axis=1)
            with np.errstate(invalid='ignore', divide='ignore'):
                conf = np.where(total > 0, hist.max(axis=1) / total, 0.0).astype(np.float32)
            prob = None
        return VoxelLabels(pts, lab, conf, vox.seg_count[:n].copy(), vox.frames_seen[:n].copy(),
                           vox.first_seen[:n].copy(), vox.last_seen[:n].copy(), prob)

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
