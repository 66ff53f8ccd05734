"""Perception: RGB-D point-cloud mapping, sparse-UNet 3-D segmentation, top-down maps.

Numpy-only modules (importable without torch): ``pointcloud``, ``voxel_map``,
``projection``, ``semantic_mapper``, ``incremental``, ``perframe``, ``metrics``, ``labels``,
``config``. Learned mode segments incrementally (bounded cost per step); a detection rule
reads per-voxel label, confidence and sightings from ``SemanticMapper.voxel_labels()``
(``VoxelLabels``).
Torch/spconv modules: ``sparse_unet``, ``segmenter``, ``seg_train`` (``Segmenter`` and
``Segmentation`` are re-exported lazily, so ``import goal_core.perception`` stays light).
"""

from goal_core.perception.config import MappingConfig, ProjectionConfig, UNetConfig
from goal_core.perception.perframe import CorruptionConfig, PerFrameLabeler, corrupt_labels
from goal_core.perception.pointcloud import (IntegrationResult, PerceptionInputError,
                                             PointCloudMapper, depth_to_metres)
from goal_core.perception.projection import ProjectedMap, map_geometry_for, project_to_map
from goal_core.perception.incremental import IncrementalConfig, IncrementalSegmenter
from goal_core.perception.semantic_mapper import (SegmentReport, SemanticMapper,
                                                  SemanticMapperConfig, VoxelLabels)

__all__ = [
    'MappingConfig', 'ProjectionConfig', 'UNetConfig', 'CorruptionConfig', 'PerFrameLabeler',
    'corrupt_labels', 'IntegrationResult', 'PerceptionInputError', 'PointCloudMapper',
    'depth_to_metres', 'ProjectedMap', 'map_geometry_for', 'project_to_map', 'SemanticMapper',
    'SemanticMapperConfig', 'Segmenter', 'Segmentation', 'IncrementalConfig',
    'IncrementalSegmenter', 'SegmentReport', 'VoxelLabels',
]


def __getattr__(name):
    if name in ('Segmenter', 'Segmentation'):
        from goal_core.perception import segmenter
        return getattr(segmenter, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
