"""RGB-D and label rendering of a scene by Open3D ray casting.

``Renderer(scene, camera).render(T_map_optical)`` casts one ray per pixel through the pinhole
``camera.intrinsics`` (pixel (u, v) looks along ``K^-1 [u, v, 1]``) and returns a
``RenderedFrame``:

* ``rgb`` (H, W, 3) uint8: material colour (``palette``) x texture x Lambertian shading from
  the face normal (a fixed "sun" plus a head light) x a per-frame exposure / white-balance
  gain + Gaussian pixel noise;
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
from goal_core.world.palette import build_shading_tables, texture_factor
from goal_core.world.scene import Scene

logger = logging.getLogger(__name__)

_SUN = np.array([0.35, 0.55, 0.76], dtype=np.float32) / np.linalg.norm([0.35, 0.55, 0.76])


class RenderError(ValueError):
    """A bad camera pose or render request."""


@dataclass(frozen=True)
class RenderConfig:
    """Appearance knobs (the geometry comes from ``CameraConfig``).

    Attributes:
        seed: seeds the per-instance looks (mixed with the scene's seed, so the same
            object id looks different in another house) and the pixel-noise stream.
        noise_std: std of the Gaussian pixel noise, in 0..255 intensity units.
        exposure_jitter: per-frame random gain in ``1 +- exposure_jitter`` with a white
            balance shift of a third of that per channel (auto-exposure-like); 0 = off.
        ambient: shading floor; ``sun`` and ``headlight`` weight the two Lambert terms.
        ceiling: add ceiling quads so that every view is closed.
        n_threads: Open3D ray-casting threads (0 = automatic).
    """

    seed: int = 0
    noise_std: float = 4.0
    exposure_jitter: float = 0.08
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
        # Per-triangle tables with one extra row (index T) that every miss points at.
        self._miss = self.mesh.n_triangles
        self._labels = np.append(self.mesh.labels, np.int16(NO_LABEL))
        self._instances = np.append(self.mesh.instances, np.int32(NO_INSTANCE))
        # Looks vary per instance and per house: mix the scene's seed into the palette seed.
        looks_seed = (int(config.seed) * 1000003 + int(scene.seed or 0)) & 0xFFFFFFFF
        self._tables = build_shading_tables(self.mesh, scene, looks_seed, config.ambient,
                                            config.sun, config.headlight, _SUN)
        # Open3D puts pixel centres at u + 0.5; our K has them at u (cx = (W - 1) / 2).
        k = self.intrinsics.matrix.copy()
        k[0, 2] += 0.5
        k[1, 2] += 0.5
        self._o3d_k = o3d.core.Tensor(k)
        rays = pixel_rays_optical(self.intrinsics).reshape(-1, 3)
        self._inv_ray_len = (1.0 / np.linalg.norm(rays, axis=1)).astype(np.float32)
        self._noise_rng = np.random.default_rng([config.seed & 0xFFFFFFFF, 7])
        n_values = self.intrinsics.width * self.intrinsics.height * 3
        self._noise_bank = (self._noise_rng.normal(0.0, config.noise_std / 255.0,
                                                   2 * n_values).astype(np.float32)
                            if config.noise_std > 0 else np.zeros(0, np.float32))

    def base_camera_pose(self, pose: Pose2D) -> np.ndarray:
        """4x4 ``T_map_optical`` of this camera on a base at ``pose``."""
        return camera_pose_from_base(pose, self.camera.height_m,
                                     math.radians(self.camera.tilt_deg))

    def render_base(self, pose: Pose2D, with_rgb: bool = True) -> RenderedFrame:
        """Render from the camera mounted on a base at ``pose``."""
        return self.render(self.base_camera_pose(pose), with_rgb)

    def render(self, T_map_optical: np.ndarray, with_rgb: bool = True) -> RenderedFrame:
        """Render the view of a camera whose optical frame sits at ``T_map_optical`` (4x4).

        ``with_rgb=False`` skips shading (about half the time) and returns a black image,
        for users that need only depth and labels (ground-truth-segmentation baselines).
        """
        T = _checked_pose(T_map_optical)
        h, w = self.intrinsics.height, self.intrinsics.width
        # Directions K^-1 [u, v, 1] rotated into the map frame (z-component 1 in the optical
        # frame, so the hit parameter t is the z-depth).
        rays_t = self._o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            self._o3d_k, self._o3d.core.Tensor(np.linalg.inv(T)), w, h)
        ans = self._raycaster.cast_rays(rays_t, nthreads=self.config.n_threads)
        rays = rays_t.numpy().reshape(-1, 6)
        z = ans['t_hit'].numpy().reshape(-1)
        # Misses carry Open3D's INVALID_ID (2**32 - 1): clamp them onto the miss row.
        tri = np.minimum(ans['primitive_ids'].numpy().reshape(-1), self._miss).astype(np.intp)
        hit = tri != self._miss
        z = np.where(hit, z, np.float32(0.0))
        depth = np.where((z >= self.camera.min_depth_m) & (z <= self.camera.max_depth_m),
                         z, np.float32(0.0))
        if with_rgb:
            image = self._shade(tri, rays, z)
            rgb8 = self._add_noise_to_uint8(image)
        else:
            rgb8 = np.zeros((h * w, 3), np.uint8)
        return RenderedFrame(rgb8.reshape(h, w, 3), depth.reshape(h, w),
                             self._labels[tri].reshape(h, w),
                             self._instances[tri].reshape(h, w), T.copy(), self.intrinsics)

    def _shade(self, tri: np.ndarray, rays: np.ndarray, z: np.ndarray) -> np.ndarray:
        """(N, 3) float32 colour (about [0, 1]) of the hits: (ambient + sun + head light)
        Lambert shading x texture x base colour; black on misses."""
        tables = self._tables
        dirs = rays[:, 3:]
        normals = np.take(tables.normal, tri, axis=0)
        points = rays[:, :3] + dirs * z[:, None]
        row = tri
        wall_base = tables.wall_base[tri]
        walls = np.flatnonzero(wall_base >= 0)
        if len(walls):  # a wall pixel takes the paint of the room 5 cm in front of it
            probe = points[walls] + 0.05 * normals[walls]
            row = tri.copy()
            row[walls] = wall_base[walls] + tables.rooms.room_index(probe[:, 0], probe[:, 1])
        tex = np.take(tables.texture, row, axis=0)
        head = np.abs(np.einsum('ij,ij->i', normals, dirs)) * self._inv_ray_len
        # Texture coordinates: the hit point without its (numerically noisy) component
        # along the face normal, plus a per-surface offset, so that a face lying on a
        # texture-lattice plane does not flicker between two cells.
        points -= normals * np.einsum('ij,ij->i', points, normals)[:, None]
        points += tex[:, 6:9]
        factor = texture_factor(points, tex[:, 0], tex[:, 1], tex[:, 2], tex[:, 3:6])
        lit = np.take(tables.lit_rgb, row, axis=0)
        lit += np.take(tables.head_rgb, row, axis=0) * head[:, None]
        lit *= factor[:, None]
        return lit

    def _add_noise_to_uint8(self, image: np.ndarray) -> np.ndarray:
        """Apply the frame's exposure gain, add Gaussian pixel noise (a random window of a
        pre-drawn bank) and quantise."""
        j = self.config.exposure_jitter
        if j > 0:
            gain = self._noise_rng.uniform(1 - j, 1 + j) * (
                1.0 + self._noise_rng.uniform(-j / 3, j / 3, 3))
            image *= gain.astype(np.float32)
        flat = image.reshape(-1)
        if self.config.noise_std > 0:
            start = int(self._noise_rng.integers(0, len(self._noise_bank) - flat.size + 1))
            flat += self._noise_bank[start:start + flat.size]
        return (np.clip(flat, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8).reshape(image.shape)


def _checked_pose(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise RenderError(f'T_map_optical must be a finite 4x4 matrix, got shape {T.shape}')
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise RenderError('T_map_optical rotation is not orthonormal and right-handed')
    return T
