"""Learned mode: RGB-D -> point cloud -> sparse-UNet segmentation -> semantic map.

Wraps perception's ``SemanticMapper`` behind the agent's ``Mapper`` interface and times
mapping (integration + projection) and segmentation separately. Every ``segment_every``
frames the cloud is segmented (incrementally: only windows around new voxels, see
``goal_core.perception.incremental``). Object cells of the map must pass the learned
detection rule (``goal_core.agent.detection.LEARNED_DETECTION``: confidence, height band,
voxels per cell, sightings), the rule segmentation_node applies too.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Optional

from goal_core.agent.detection import DetectionConfig, confirm_objects, detect_voxel_cells
from goal_core.agent.observation import MapUpdate, Observation
from goal_core.categories import CategorySet, get_category_set
from goal_core.geometry import CameraIntrinsics
from goal_core.maps import MapGeometry, SemanticMap


class LearnedMapper:
    """``Mapper`` over ``goal_core.perception.SemanticMapper`` with a learned ``Segmenter``."""

    def __init__(self, intrinsics: CameraIntrinsics, categories: CategorySet = None,
                 segmenter=None, checkpoint: Optional[str] = None, segment_every: int = 5,
                 detection: Optional[DetectionConfig] = None):
        from goal_core.perception.segmenter import Segmenter
        from goal_core.perception.semantic_mapper import SemanticMapper, SemanticMapperConfig
        self.intrinsics = intrinsics
        self.categories = categories or get_category_set()
        self.segmenter = segmenter or Segmenter.from_checkpoint(checkpoint)
        # We call segment() ourselves so that its time is measured on its own.
        cfg = replace(SemanticMapperConfig(), segment_every=10 ** 9,
                      category_set=self.categories.name)
        self.mapper = SemanticMapper(self.segmenter, cfg)
        self.segment_every = segment_every
        # None: the module's rule as it is now (read at construction, not at import).
        from goal_core.agent.detection import LEARNED_DETECTION
        self.detection = detection or LEARNED_DETECTION
        self.geometry: Optional[MapGeometry] = None
        self._frames = 0

    def reset(self, geometry: MapGeometry) -> None:
        self.mapper.reset()
        self.geometry = geometry
        self._frames = 0

    def update(self, obs: Observation) -> MapUpdate:
        if obs.rgb is None or obs.depth_m is None or obs.T_map_optical is None:
            raise ValueError('LearnedMapper needs rgb, depth_m and T_map_optical')
        timings = {}
        t0 = time.perf_counter()
        res = self.mapper.integrate(obs.rgb, obs.depth_m, self.intrinsics, obs.T_map_optical)
        timings['mapping'] = time.perf_counter() - t0
        if not res.skipped:
            self._frames += 1
        if self._frames == 1 or (self._frames and self._frames % self.segment_every == 0):
            t0 = time.perf_counter()
            self.mapper.segment()
            timings['segmentation'] = time.perf_counter() - t0
        t0 = time.perf_counter()
        sem = self.mapper.semantic_map(self.geometry).semantic
        if sem.categories != self.categories:
            sem = SemanticMap(sem.data, sem.geometry, self.categories)
        det = self.detections(sem.geometry)
        confirm_objects(sem, det)
        timings['mapping'] += time.perf_counter() - t0
        return MapUpdate(sem, timings, tentative=det.tentative)   # empty unless the rule has them

    def detections(self, geometry: MapGeometry):
        """``VoxelDetections``: what the learned detection rule finds on the current cloud."""
        from goal_core.perception.projection import category_index
        vl = self.mapper.voxel_labels()
        return detect_voxel_cells(vl.points, category_index(vl.labels, self.categories),
                                  vl.confidence, vl.frames_seen, geometry,
                                  len(self.categories), self.detection)
