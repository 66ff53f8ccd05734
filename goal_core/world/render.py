"""RGB-D and label rendering of a scene by Open3D ray casting.

``Renderer(scene, camera).render(T_map_optical)`` casts one ray per pixel through the pinhole
``camera.intrinsics`` (pixel (u, v) looks along ``K^-1 [u, v, 1]``) and returns a
``RenderedFrame``:

* ``rgb`` (H, W, 3) uint8: material colour (``palette``) x texture x Lambertian shading from
  the face normal (a fixed "sun" plus a head light) + Gaussian pixel noise;
* ``depth_m`` (H, W) float32: metric z-depth along the optical axis (not ray length), 0 where
  the ray hits nothing or the depth lies outside ``[min_depth_m, max_depth_m]``;
* ``labels`` (H, W) int16: label id of the hit triangle (``goal_core.world.mesh``: 0..20
  mp3d21 category, 21 wall, 22 floor, 23 ceiling), -1 where nothing is hit; labels are kept
  for every hit, also where ``depth_m`` is 0 because of the depth range;
* ``instances`` (H, W) int32: object id, -1 for walls, floors, ceilings and misses.

Open3D is imported lazily, in this module only.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np

from goal_core.embodiment import CameraConfig
from goal_core.geometry import CameraIntrinsics, Pose2D, camera_pose_from_base
from goal_core.world.mesh import NO_INSTANCE, NO_LABEL, SceneMesh, build_scene_mesh
from goal_core.world.palette import surface_looks, texture_factor
from goal_core.world.scene import Scene

logger = logging.getLogger(__name__)

_INVALID_ID = 4294967295
_SUN = np.array([0.35, 0.55, 0.76], dtype=np.float32) / np.linalg.norm([0.35, 0.55, 0.76])


class RenderError(ValueError):
    """A bad camera pose or render request."""


@dataclass(frozen=True)
class RenderConfig:
    """Appearance knobs (the geometry comes from ``CameraConfig``).

    Attributes:
        seed: seeds the per-instance looks and the pixel-noise stream.
        noise_std: std of the Gaussian pixel noise, in 0..255 intensity units.
        ambient: shading floor; ``sun`` and ``headlight`` weight the two Lambert terms.
        ceiling: add ceiling quads so that every view is closed.
        n_threads: Open3D ray-casting threads (0 = automatic).
    """

    seed: int = 0
    noise_std: float = 4.0
    ambient: float = 0.30
    sun: float = 0.40
    headlight: float = 0.40
    ceiling: bool = True
    n_threads: int = 0


@dataclass
class RenderedFrame:
    """One camera frame; see the module docstring for units and sentinels."""

    rgb: np.ndarray
    depth_m: np.ndarray
    labels: np.ndarray
    instances: np.ndarray
    T_map_optical: np.ndarray
    intrinsics: CameraIntrinsics

    @property
    def valid_depth(self) -> np.ndarray:
        """(H, W) bool: pixels with a depth inside the camera's range."""
        return self.depth_m > 0


def pixel_rays_optical(intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H, W, 3) float64 ray directions in the optical frame with z = 1 (so a hit at
    ``t`` along the ray has z-depth ``t``)."""
    u = np.arange(intrinsics.width, dtype=np.float64)
    v = np.arange(intrinsics.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu - intrinsics.cx) / intrinsics.fx,
                     (vv - intrinsics.cy) / intrinsics.fy,
                     np.ones_like(uu)], axis=-1)


class Renderer:
    """Ray-casting RGB-D + label camera for one scene.

    Args:
        scene: the house.
        camera: image size, field of view, mounting height/tilt and depth range.
        config: appearance (seed, noise, shading).
        mesh: a prebuilt ``SceneMesh`` (built from ``scene`` when omitted).
    """

    def __init__(self, scene: Scene, camera: CameraConfig = CameraConfig(),
                 config: RenderConfig = RenderConfig(), mesh: Optional[SceneMesh] = None):
        import open3d as o3d
        self.scene = scene
        self.camera = camera
        self.config = config
        self.intrinsics = camera.intrinsics
        self.mesh = mesh if mesh is not None else build_scene_mesh(scene, config.ceiling)
        self._raycaster = o3d.t.geometry.RaycastingScene()
        self._raycaster.add_triangles(
            o3d.core.Tensor(np.ascontiguousarray(self.mesh.vertices, np.float32)),
            o3d.core.Tensor(np.ascontiguousarray(self.mesh.triangles, np.uint32)))
        self._o3d = o3d
        self._looks = surface_looks(self.mesh.labels, self.mesh.surface_ids,
                                    self.mesh.label_names, config.seed)
        self._rays_optical = pixel_rays_optical(self.intrinsics).reshape(-1, 3)
        self._noise_rng = np.random.default_rng([config.seed & 0xFFFFFFFF, 7])

    def base_camera_pose(self, pose: Pose2D) -> np.ndarray:
        """4x4 ``T_map_optical`` of this camera on a base at ``pose``."""
        return camera_pose_from_base(pose, self.camera.height_m,
                                     math.radians(self.camera.tilt_deg))

    def render_base(self, pose: Pose2D) -> RenderedFrame:
        """Render from the camera mounted on a base at ``pose``."""
        return self.render(self.base_camera_pose(pose))

    def render(self, T_map_optical: np.ndarray) -> RenderedFrame:
        """Render the view of a camera whose optical frame sits at ``T_map_optical`` (4x4)."""
        T = _checked_pose(T_map_optical)
        h, w = self.intrinsics.height, self.intrinsics.width
        dirs = self._rays_optical @ T[:3, :3].T
        rays = np.empty((h * w, 6), np.float32)
        rays[:, :3] = T[:3, 3]
        rays[:, 3:] = dirs
        ans = self._raycaster.cast_rays(self._o3d.core.Tensor(rays),
                                        nthreads=self.config.n_threads)
        t_hit = ans['t_hit'].numpy()
        prim = ans['primitive_ids'].numpy()
        hit = np.isfinite(t_hit) & (prim != _INVALID_ID)
        tri = prim[hit].astype(np.int64)

        depth = np.zeros(h * w, np.float32)
        z = t_hit[hit]
        in_range = (z >= self.camera.min_depth_m) & (z <= self.camera.max_depth_m)
        depth[np.flatnonzero(hit)[in_range]] = z[in_range]
        labels = np.full(h * w, NO_LABEL, np.int16)
        labels[hit] = self.mesh.labels[tri]
        instances = np.full(h * w, NO_INSTANCE, np.int32)
        instances[hit] = self.mesh.instances[tri]

        points = rays[hit, :3] + dirs[hit] * z[:, None]
        rgb = self._shade(tri, points, dirs[hit]).reshape(-1, 3)
        image = np.zeros((h * w, 3), np.float32)
        image[hit] = rgb
        if self.config.noise_std > 0:
            image += self._noise_rng.normal(0.0, self.config.noise_std / 255.0,
                                            image.shape).astype(np.float32)
        rgb8 = (np.clip(image, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
        return RenderedFrame(rgb8.reshape(h, w, 3), depth.reshape(h, w),
                             labels.reshape(h, w), instances.reshape(h, w), T.copy(),
                             self.intrinsics)

    def _shade(self, tri: np.ndarray, points: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """(N, 3) float32 linear colour of hits on triangles ``tri`` at world ``points``."""
        looks, cfg = self._looks, self.config
        normals = self.mesh.normals[tri]
        view = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        sun = np.abs(normals @ _SUN)
        head = np.abs(np.einsum('ij,ij->i', normals, view.astype(np.float32)))
        shade = cfg.ambient + cfg.sun * sun + cfg.headlight * head
        tex = texture_factor(points, looks.texture[tri], looks.texture_amp[tri],
                             looks.texture_scale_m[tri], looks.grain_dir[tri])
        return looks.base_rgb[tri] * (shade * tex)[:, None]


def _checked_pose(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise RenderError(f'T_map_optical must be a finite 4x4 matrix, got shape {T.shape}')
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise RenderError('T_map_optical rotation is not orthonormal and right-handed')
    return T
