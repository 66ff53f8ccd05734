"""Defaults of the perception stack, in plain dataclasses (YAML and ROS params mirror them).

Distances in metres, heights measured from the floor (map z = 0), angles in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple
from goal_core.embodiment import CameraConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class MappingConfig:
    """RGB-D frames -> voxel hash (``PointCloudMapper``).

    Attributes:
        voxel_size_m: voxel edge (5 cm, like GOAL/SemExp).
        min_depth_m, max_depth_m: depth readings outside this range are dropped (Habitat 0.5-5 m).
        pixel_stride: keep every ``pixel_stride``-th pixel in u and v (1 = full resolution).
            Default 2: at 640x480 / 79 deg a stride-2 pixel still covers < 3 cm at 5 m, under
            the 5 cm voxel, for a quarter of the cost; it also matches the 320x240 renders
            the shipped segmenter was trained on.
        min_height_m, max_height_m: map-frame z crop of the points (SemExp keeps -0.4..3.6 m).
        max_voxels: memory cap; when a frame would exceed it, the least recently observed
            voxels are evicted in one block of ``evict_fraction * max_voxels``.
        evict_fraction: block size of one eviction, as a fraction of ``max_voxels``.
        mean_window: the running mean colour/position weighs the stored mean by at most this
            many observations, so it keeps adapting (exact mean below it).
        max_pose_jump_m, max_pose_jump_deg: a frame whose pose moved further than this from the
            last integrated frame is skipped (<= 0 disables a check).
        pose_jump_accept_after: after this many consecutive skipped frames that agree with each
            other, the new pose is accepted (the robot was really moved / relocalised).
        n_label_classes: > 0 keeps a per-voxel histogram over that many labels (training data,
            per-frame baseline); 0 keeps none.
    """

    voxel_size_m: float = 0.05
    min_depth_m: float = 0.5
    max_depth_m: float = _CAMERA.max_depth_m
    pixel_stride: int = 2
    min_height_m: float = -0.5
    max_height_m: float = 3.5
    max_voxels: int = 1_500_000
    evict_fraction: float = 0.1
    mean_window: int = 64
    max_pose_jump_m: float = 1.0
    max_pose_jump_deg: float = 120.0
    pose_jump_accept_after: int = 3
    n_label_classes: int = 0

    def __post_init__(self):
        if not self.voxel_size_m > 0:
            raise ValueError(f'voxel_size_m must be positive, got {self.voxel_size_m}')
        if not 0 <= self.min_depth_m < self.max_depth_m:
            raise ValueError(f'need 0 <= min_depth_m < max_depth_m, got '
                             f'{self.min_depth_m}, {self.max_depth_m}')
        if self.pixel_stride < 1:
            raise ValueError(f'pixel_stride must be >= 1, got {self.pixel_stride}')
        if not self.min_height_m < self.max_height_m:
            raise ValueError('min_height_m must be below max_height_m')
        if self.max_voxels < 1:
            raise ValueError(f'max_voxels must be >= 1, got {self.max_voxels}')
        if not 0 < self.evict_fraction <= 1:
            raise ValueError(f'evict_fraction must be in (0, 1], got {self.evict_fraction}')
        if self.mean_window < 1 or self.pose_jump_accept_after < 1 or self.n_label_classes < 0:
            raise ValueError('mean_window and pose_jump_accept_after must be >= 1, '
                             'n_label_classes >= 0')


@dataclass(frozen=True)
class ProjectionConfig:
    """Labelled points -> top-down ``SemanticMap`` (SemExp/PONI height bands).

    Attributes:
        floor_min_height_m, floor_max_height_m: unlabelled points in this band count as floor.
        obstacle_min_height_m, obstacle_max_height_m: points in this band mark obstacles
            (SemExp/PONI: 25-85 cm; the band stops below the 0.88 m camera).
        category_min_height_m, category_max_height_m: points of an object category in this band
            mark the category's channel (GOAL stops at 0.85 m; we keep wall-mounted objects such
            as pictures and tv monitors, which the ground-truth maps contain).
        confidence_threshold: category points below this confidence are ignored ("other").
            0.3, chosen on 12 VAL houses for the map of the incremental (learned-mode)
            labels, the best of 0.3-0.9 (object IoU 0.295 against 0.285 at GOAL's 0.7;
            ``benchmarks/results/perception_map_sweep.md``). The agents and
            segmentation_node keep only the cells the detection rule confirms (confidence
            >= 0.8), so their maps do not depend on it.
        min_points_per_cell: a category needs at least this many points in a cell.
        count_saturation: category value = clip(count / count_saturation, 0, 1).
        floor_requires_label: False (default, SemExp): any point in the floor band marks
            floor, whatever its label, so segmentation errors cannot remove free space;
            True: only unlabelled, floor or other points in the band do.
        floor_label_counts_as_free: points labelled floor mark free space at any height
            within the floor band widened by ``floor_label_slack_m``.
    """

    floor_min_height_m: float = -0.15
    floor_max_height_m: float = 0.10
    obstacle_min_height_m: float = 0.25
    obstacle_max_height_m: float = 0.85
    category_min_height_m: float = 0.0
    category_max_height_m: float = 2.2
    confidence_threshold: float = 0.3
    min_points_per_cell: int = 1
    count_saturation: float = 1.0
    floor_requires_label: bool = False
    floor_label_counts_as_free: bool = True
    floor_label_slack_m: float = 0.15

    def __post_init__(self):
        if not self.floor_min_height_m < self.floor_max_height_m:
            raise ValueError('floor band is empty')
        if not self.obstacle_min_height_m < self.obstacle_max_height_m:
            raise ValueError('obstacle band is empty')
        if not self.category_min_height_m < self.category_max_height_m:
            raise ValueError('category band is empty')
        if not 0 <= self.confidence_threshold <= 1:
            raise ValueError('confidence_threshold must be in [0, 1]')
        if self.min_points_per_cell < 1 or not self.count_saturation > 0:
            raise ValueError('min_points_per_cell must be >= 1 and count_saturation > 0')


FEATURE_WIDTHS = {'xyz': 3, 'rgb': 3, 'normal': 3, 'height': 1}


@dataclass(frozen=True)
class UNetConfig:
    """Sparse UNet size (GOAL's SpUNetBase is base 32, 4 levels, (2,3,4,6) blocks).

    Attributes:
        in_channels: number of per-voxel input features; must equal the sum of the
            ``features`` widths (``FEATURE_WIDTHS``).
        features: per-voxel inputs, in order: ``'xyz'`` (3: x, y centred on the cloud's xy
            mean, z = height above the floor, metres), ``'rgb'`` (3, in [-1, 1]),
            ``'normal'`` (3: unit surface normal from the 3x3x3 voxel neighbourhood, sign
            chosen so that n_z >= 0), ``'height'`` (1: z only, for a colour/xy-free input).
        num_classes: outputs (``labels.NUM_CLASSES``).
        base_channels: stem width; level ``i`` has ``base * channel_mults[i]`` channels.
        channel_mults: one entry per encoder level (the first is the full-resolution level).
        blocks_per_level: residual blocks per encoder level (decoder uses one per level).
        stem_kernel: SubMConv3d kernel of the stem (GOAL: 5).
        voxel_size_m: voxel edge the network sees.
    """

    in_channels: int = 6
    features: Tuple[str, ...] = ('xyz', 'rgb')
    num_classes: int = 24
    base_channels: int = 16
    channel_mults: Tuple[int, ...] = (1, 2, 4, 6)
    blocks_per_level: Tuple[int, ...] = (1, 1, 2, 2)
    stem_kernel: int = 3
    voxel_size_m: float = 0.05

    def __post_init__(self):
        if len(self.channel_mults) != len(self.blocks_per_level) or not 2 <= len(
                self.channel_mults) <= 5:
            raise ValueError('channel_mults and blocks_per_level need the same length, 2 to 5')
        if self.base_channels < 1 or self.in_channels < 1 or self.num_classes < 2:
            raise ValueError('base_channels, in_channels >= 1 and num_classes >= 2 required')
        unknown = [f for f in self.features if f not in FEATURE_WIDTHS]
        if unknown or not self.features or len(set(self.features)) != len(self.features):
            raise ValueError(f'features must be distinct names from {tuple(FEATURE_WIDTHS)}, '
                             f'got {self.features}')
        width = sum(FEATURE_WIDTHS[f] for f in self.features)
        if width != self.in_channels:
            raise ValueError(f'features {self.features} give {width} channels but '
                             f'in_channels = {self.in_channels}')

    @classmethod
    def for_features(cls, features: Tuple[str, ...], **kw) -> 'UNetConfig':
        """A config whose ``in_channels`` matches ``features``."""
        features = tuple(features)
        return cls(in_channels=sum(FEATURE_WIDTHS.get(f, 0) for f in features),
                   features=features, **kw)


@dataclass(frozen=True)
class SegDataConfig:
    """Labelled clouds from rendered trajectories in procedural houses.

    Attributes:
        split: seed split of the houses ('train', 'val' or 'test').
        n_houses: houses (consecutive seeds of ``split`` from ``seed_offset``).
        trajectories_per_house, steps_per_trajectory: one cloud per trajectory.
        image_width, image_height: rendered image size (same 79 deg HFOV; smaller than the
            robot's 640x480 to make rendering affordable on CPU; the 5 cm voxels stay dense).
        max_points_per_cloud: random subsample of a cloud's voxels on save (0 = all).
        object_style: how the houses' objects are drawn (``HouseConfig.object_style``:
            'box', or 'parts' for the six categories of ``goal_core.world.shapes``).
    """

    split: str = 'train'
    n_houses: int = 30
    seed_offset: int = 0
    trajectories_per_house: int = 1
    steps_per_trajectory: int = 60
    image_width: int = 320
    image_height: int = 240
    max_points_per_cloud: int = 0
    object_style: str = 'box'


@dataclass(frozen=True)
class SegTrainConfig:
    """``goal train segmentation`` (paper C.3: CE + Lovasz, SGD 0.05/0.9/1e-4, 5% warm-up, cosine).

    Attributes:
        steps: optimiser steps; batch_size: clouds per step.
        crop_points: random spatial crop of each training cloud to at most this many voxels.
        object_crop_fraction: probability that a crop is centred on an object voxel.
        crop_class_power: how that voxel is drawn: its category first, with probability
            ~ (the category's voxels in the cloud)^(1 - power), then a voxel of it. 0 =
            uniform over the cloud's object voxels (common categories dominate), 1 = uniform
            over the categories present (a sink of 40 voxels is drawn as often as a bed).
        class_weight_power: cross-entropy class weights ~ frequency^-power over the training
            voxels (0 = unweighted; the paper's CE is "weighted"), clipped to [0.1, 10].
        eval_every, checkpoint_every: in steps. threads: torch CPU threads.
    """

    steps: int = 2000
    batch_size: int = 2
    lr: float = 0.05
    momentum: float = 0.9
    weight_decay: float = 1e-4
    warmup_fraction: float = 0.05
    lovasz_weight: float = 1.0
    class_weight_power: float = 0.5
    crop_points: int = 60_000
    object_crop_fraction: float = 0.0
    crop_class_power: float = 0.0
    eval_every: int = 250
    checkpoint_every: int = 50
    threads: int = 1
    seed: int = 0
    model: UNetConfig = field(default_factory=UNetConfig)

    def __post_init__(self):
        if not 0.0 <= self.crop_class_power <= 1.0:
            raise ValueError(f'crop_class_power must be in [0, 1], got {self.crop_class_power}')
