"""Ground-truth-label mode: depth + the renderer's label image -> the agent's semantic map.

Fast and free of segmentation errors, so it isolates navigation and imagination quality.
Labels follow ``goal_core.world.render``: -1 none, 0..K-1 categories, K wall, K+1 floor.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional

import numpy as np

from goal_core.agent.detection import DetectionConfig, ObjectDetector
from goal_core.agent.observation import MapUpdate, Observation
from goal_core.categories import CategorySet, get_category_set
from goal_core.geometry import CameraIntrinsics
from goal_core.maps import (FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL, MapGeometry,
                            SemanticMap)
from goal_core.embodiment import CameraConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class LabelMapperConfig:
    """Attributes:
        pixel_stride: use every n-th pixel in both directions (render at 160x120 with 1,
            or at 640x480 with 4: SemExp's processing resolution).
        floor_max_z_m: floor-labelled points below this are free space.
        obstacle_min_z_m / obstacle_max_z_m: points in this height band are obstacles.
        max_depth_m: ignore returns beyond this.
    """

    pixel_stride: int = 1
    floor_max_z_m: float = 0.15
    obstacle_min_z_m: float = 0.1
    obstacle_max_z_m: float = 1.5
    max_depth_m: float = _CAMERA.max_depth_m


class LabelMapper:
    """Projects labelled depth pixels onto the grid and keeps the element-wise max."""

    def __init__(self, intrinsics: CameraIntrinsics, categories: CategorySet = None,
                 cfg: LabelMapperConfig = LabelMapperConfig(),
                 detection: DetectionConfig = DetectionConfig()):
        self.intrinsics = intrinsics
        self.categories = categories or get_category_set()
        self.cfg = cfg
        self.detection = detection
        self.semantic: Optional[SemanticMap] = None
        self.detector: Optional[ObjectDetector] = None
        self._rays = None

    def reset(self, geometry: MapGeometry) -> None:
        self.semantic = SemanticMap.empty(geometry, self.categories)
        self.detector = ObjectDetector(len(self.categories), geometry.shape, self.detection)

    def update(self, obs: Observation) -> MapUpdate:
        if obs.depth_m is None or obs.labels is None or obs.T_map_optical is None:
            raise ValueError('LabelMapper needs depth_m, labels and T_map_optical')
        t0 = time.perf_counter()
        box = project_labels(self.semantic, obs.depth_m, obs.labels, obs.T_map_optical,
                             self._ray_grid(obs.depth_m.shape), self.cfg, len(self.categories),
                             self.detector)
        return MapUpdate(self.semantic, {'mapping': time.perf_counter() - t0}, changed=box)

    def _ray_grid(self, shape):
        """(x/z, y/z, row index, col index) of the sampled pixels, cached per image size."""
        if self._rays is None or self._rays[0] != shape:
            s = self.cfg.pixel_stride
            k = self.intrinsics
            v, u = np.mgrid[s // 2:shape[0]:s, s // 2:shape[1]:s]
            self._rays = (shape, (u - k.cx) / k.fx, (v - k.cy) / k.fy, v, u)
        return self._rays[1:]


def project_labels(semantic: SemanticMap, depth_m: np.ndarray, labels: np.ndarray,
                   T_map_optical: np.ndarray, rays, cfg: LabelMapperConfig,
                   n_categories: int, detector: Optional[ObjectDetector] = None):
    """Fuse one labelled depth image into ``semantic`` in place.

    Object cells go through ``detector`` (``goal_core.agent.detection``: height band and
    minimum voxels per cell); without one, every object point marks its cell. Returns the
    (r0, r1, c0, c1) box of cells the image reached."""
    xr, yr, v, u = rays
    d = depth_m[v, u].astype(np.float64)
    lab = labels[v, u].astype(np.int64)
    ok = (d > 0) & (d <= cfg.max_depth_m) & (lab >= 0)
    d, lab, xr, yr = d[ok], lab[ok], xr[ok], yr[ok]
    pts = np.stack([xr * d, yr * d, d], axis=1)
    world = pts @ T_map_optical[:3, :3].T + T_map_optical[:3, 3]
    rows, cols = semantic.geometry.world_to_cell(world[:, 0], world[:, 1])
    inside = semantic.geometry.contains(rows, cols)
    rows, cols, z, lab = rows[inside], cols[inside], world[inside, 2], lab[inside]
    box = ((int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1)
           if rows.size else (0, 0, 0, 0))
    data = semantic.data
    wall, floor = n_categories, n_categories + 1
    is_floor = (lab == floor) & (z <= cfg.floor_max_z_m)
    data[FREE_CHANNEL, rows[is_floor], cols[is_floor]] = 1.0
    solid = (lab < floor) & (z >= cfg.obstacle_min_z_m) & (z <= cfg.obstacle_max_z_m)
    data[OBSTACLE_CHANNEL, rows[solid], cols[solid]] = 1.0
    obj = lab < wall
    if detector is None:
        data[FIRST_CATEGORY_CHANNEL + lab[obj], rows[obj], cols[obj]] = 1.0
        return box
    newly = detector.update(lab[obj], rows[obj], cols[obj], z[obj])
    if newly.size:
        data[FIRST_CATEGORY_CHANNEL:].reshape(-1)[newly] = 1.0
    return box
