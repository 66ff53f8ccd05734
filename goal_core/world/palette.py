"""Surface appearance for the renderer: per-category materials with per-instance variation.

Appearance is deliberately ambiguous so that segmentation has to use shape and context, not
a colour lookup: categories share material families (chairs, tables, cabinets, chests of
drawers, stools and counters are all "wood" or "painted"; sofas, cushions, beds and seating
share "fabric"; sinks, toilets, bathtubs and showers share "ceramic"), each instance draws
its own base colour from its family and jitters it, and a procedural texture (wood grain,
tiles, speckle) modulates it at the hit point. The renderer adds shading and pixel noise.

Everything is deterministic: ``surface_base_colors`` is seeded by ``(seed, label, surface)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Sequence, Tuple

import numpy as np

RGB = Tuple[float, float, float]

TEXTURE_FLAT = 0
TEXTURE_GRAIN = 1    # stripes along a per-surface direction (wood, fabric weave)
TEXTURE_TILES = 2    # grid lines (floor and bathroom tiles)
TEXTURE_SPECKLE = 3  # blotchy cell noise (stone, carpet, foliage)
FINE_SPECKLE_MIN_AMP = 0.1  # speckle this strong gets a second, finer layer


@dataclass(frozen=True)
class Material:
    """A family of looks.

    Attributes:
        colors: base RGB colours in [0, 1]; an instance picks one.
        texture: one of the ``TEXTURE_*`` kinds.
        texture_amp: relative brightness modulation of the texture (0 = none).
        texture_scale_m: spatial period / cell size of the texture in metres.
        jitter: per-instance per-channel colour jitter (uniform +-jitter).
    """

    colors: Tuple[RGB, ...]
    texture: int = TEXTURE_FLAT
    texture_amp: float = 0.08
    texture_scale_m: float = 0.1
    jitter: float = 0.05


_WOODS = ((0.72, 0.55, 0.36), (0.45, 0.30, 0.19), (0.60, 0.42, 0.26), (0.33, 0.22, 0.15))
_PAINTED = ((0.86, 0.85, 0.81), (0.17, 0.16, 0.15), (0.52, 0.53, 0.52), (0.40, 0.47, 0.52))
_FABRICS = ((0.74, 0.68, 0.58), (0.45, 0.46, 0.48), (0.20, 0.26, 0.40), (0.42, 0.45, 0.30),
            (0.55, 0.27, 0.22), (0.78, 0.62, 0.30))
_CERAMIC = ((0.93, 0.93, 0.91), (0.86, 0.86, 0.84), (0.80, 0.84, 0.88))
_TEXTILES = ((0.92, 0.92, 0.90), (0.35, 0.52, 0.75), (0.85, 0.58, 0.62), (0.50, 0.68, 0.52),
             (0.62, 0.62, 0.64), (0.75, 0.70, 0.45))
_METAL = ((0.55, 0.56, 0.58), (0.18, 0.18, 0.19), (0.72, 0.73, 0.75))

MATERIALS: Dict[str, Material] = {
    'chair': Material(_WOODS + _PAINTED[:2] + _FABRICS[1:3], TEXTURE_GRAIN, 0.10, 0.04),
    'table': Material(_WOODS + _PAINTED[:3], TEXTURE_GRAIN, 0.12, 0.05),
    'picture': Material(((0.62, 0.45, 0.30), (0.30, 0.42, 0.55), (0.70, 0.66, 0.50),
                         (0.25, 0.35, 0.25), (0.75, 0.40, 0.35)), TEXTURE_SPECKLE, 0.30, 0.06),
    'cabinet': Material(_WOODS + _PAINTED, TEXTURE_GRAIN, 0.08, 0.05),
    'cushion': Material(_FABRICS + _TEXTILES[1:4], TEXTURE_GRAIN, 0.06, 0.015),
    'sofa': Material(_FABRICS, TEXTURE_GRAIN, 0.05, 0.012),
    'bed': Material(_FABRICS[:3] + _TEXTILES[:2] + _CERAMIC[:1], TEXTURE_GRAIN, 0.05, 0.015),
    'chest_of_drawers': Material(_WOODS + _PAINTED[:3], TEXTURE_GRAIN, 0.09, 0.05),
    'plant': Material(((0.22, 0.45, 0.20), (0.30, 0.52, 0.25), (0.18, 0.36, 0.18),
                       (0.40, 0.50, 0.28)), TEXTURE_SPECKLE, 0.35, 0.025, 0.06),
    'sink': Material(_CERAMIC + _METAL[2:], TEXTURE_FLAT, 0.04),
    'toilet': Material(_CERAMIC, TEXTURE_FLAT, 0.03),
    'stool': Material(_WOODS + _METAL[:2], TEXTURE_GRAIN, 0.10, 0.04),
    'towel': Material(_TEXTILES, TEXTURE_GRAIN, 0.07, 0.01),
    'tv_monitor': Material(((0.08, 0.08, 0.09), (0.14, 0.14, 0.16), (0.10, 0.12, 0.16)),
                           TEXTURE_FLAT, 0.03, jitter=0.02),
    'shower': Material(_CERAMIC + _METAL[2:], TEXTURE_TILES, 0.10, 0.15),
    'bathtub': Material(_CERAMIC, TEXTURE_FLAT, 0.03),
    'counter': Material(((0.30, 0.30, 0.31), (0.85, 0.84, 0.82), (0.12, 0.12, 0.13))
                        + _WOODS[:2], TEXTURE_SPECKLE, 0.15, 0.02),
    'fireplace': Material(((0.55, 0.30, 0.22), (0.45, 0.43, 0.42), (0.70, 0.66, 0.60)),
                          TEXTURE_TILES, 0.20, 0.12),
    'gym_equipment': Material(_METAL + ((0.60, 0.15, 0.12),), TEXTURE_FLAT, 0.05),
    'seating': Material(_FABRICS + _WOODS[:2], TEXTURE_GRAIN, 0.06, 0.02),
    'clothes': Material(_TEXTILES + _FABRICS[2:5], TEXTURE_SPECKLE, 0.20, 0.03, 0.08),
    'wall': Material(((0.88, 0.86, 0.82), (0.82, 0.84, 0.84), (0.86, 0.82, 0.74),
                      (0.75, 0.80, 0.78), (0.90, 0.89, 0.88)), TEXTURE_SPECKLE, 0.03, 0.2, 0.03),
    'floor': Material(_WOODS[:3] + ((0.62, 0.62, 0.60), (0.78, 0.74, 0.66), (0.45, 0.45, 0.47)),
                      TEXTURE_TILES, 0.12, 0.45),
    'ceiling': Material(((0.93, 0.93, 0.92), (0.88, 0.88, 0.86)), TEXTURE_FLAT, 0.02, jitter=0.02),
}
DEFAULT_MATERIAL = Material(((0.6, 0.6, 0.6),), TEXTURE_SPECKLE, 0.1, 0.05)


@dataclass
class SurfaceLooks:
    """Per-triangle appearance arrays (T = number of triangles).

    Attributes:
        base_rgb: (T, 3) float32 base colour in [0, 1].
        texture: (T,) int8 ``TEXTURE_*`` kind.
        texture_amp: (T,) float32.
        texture_scale_m: (T,) float32.
        grain_dir: (T, 3) float32 unit direction of the grain stripes.
        texture_offset_m: (T, 3) float32 shift of the texture coordinates.
    """

    base_rgb: np.ndarray
    texture: np.ndarray
    texture_amp: np.ndarray
    texture_scale_m: np.ndarray
    grain_dir: np.ndarray
    texture_offset_m: np.ndarray


def surface_looks(labels: np.ndarray, surface_ids: np.ndarray,
                  label_names: Sequence[str], seed: int = 0) -> SurfaceLooks:
    """Per-triangle looks: every distinct (label, surface id) draws one look from its
    category's material, seeded by ``(seed, label, surface id)``."""
    labels = np.asarray(labels, dtype=np.int64)
    surface_ids = np.asarray(surface_ids, dtype=np.int64)
    keys, inverse = np.unique(np.stack([labels, surface_ids], axis=1), axis=0,
                              return_inverse=True)
    n = len(keys)
    base = np.zeros((n, 3), np.float32)
    kind = np.zeros(n, np.int8)
    amp = np.zeros(n, np.float32)
    scale = np.ones(n, np.float32)
    grain = np.zeros((n, 3), np.float32)
    offset = np.zeros((n, 3), np.float32)
    for k, (label, surface) in enumerate(keys):
        name = label_names[label] if 0 <= label < len(label_names) else ''
        mat = MATERIALS.get(name, DEFAULT_MATERIAL)
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, int(label) + 1,
                                     int(surface) & 0xFFFFFFFF])
        color = np.asarray(mat.colors[rng.integers(len(mat.colors))])
        color = color * rng.uniform(0.88, 1.12) + rng.uniform(-mat.jitter, mat.jitter, 3)
        base[k] = np.clip(color, 0.02, 0.98)
        kind[k] = mat.texture
        amp[k] = mat.texture_amp * rng.uniform(0.7, 1.3)
        scale[k] = mat.texture_scale_m * rng.uniform(0.8, 1.25)
        d = rng.normal(size=3)
        grain[k] = d / max(np.linalg.norm(d), 1e-9)
        offset[k] = rng.uniform(0.0, 10.0, 3)
    inverse = inverse.reshape(-1)
    return SurfaceLooks(base[inverse], kind[inverse], amp[inverse], scale[inverse],
                        grain[inverse], offset[inverse])


def texture_factor(points: np.ndarray, kind: np.ndarray, amp: np.ndarray,
                   scale_m: np.ndarray, grain_dir: np.ndarray) -> np.ndarray:
    """(N,) brightness multipliers around 1 for hit ``points`` (N, 3) world metres; ``kind``
    holds ``TEXTURE_*`` values (any numeric dtype)."""
    out = np.ones(len(points), np.float32)
    g = np.flatnonzero(kind == TEXTURE_GRAIN)
    if len(g):
        phase = np.einsum('ij,ij->i', points[g], grain_dir[g]) / scale_m[g]
        wave = np.sin(2 * np.pi * phase + 1.7 * np.sin(0.9 * phase))
        out[g] += amp[g] * wave
    t = np.flatnonzero(kind == TEXTURE_TILES)
    if len(t):
        q = points[t] / scale_m[t, None]
        cell = np.floor(q)
        frac = q - cell
        edge = np.minimum(frac, 1.0 - frac).min(axis=1)
        out[t] += amp[t] * (0.6 * (_hash01(cell) - 0.5) - 1.5 * (edge < 0.03))
    s = np.flatnonzero(kind == TEXTURE_SPECKLE)
    if len(s):
        q = points[s] / scale_m[s, None]
        out[s] += amp[s] * (_hash01(np.floor(q)) - 0.5) * 1.6
        rich = np.flatnonzero(amp[s] >= FINE_SPECKLE_MIN_AMP)  # a finer layer where visible
        if len(rich):
            fine = _hash01(np.floor(q[rich] * 2.7) + 1000.0)
            out[s[rich]] += amp[s[rich]] * (fine - 0.5) * 0.8
    return out


def _hash01(cells: np.ndarray) -> np.ndarray:
    """(N,) pseudo-random value in [0, 1) for integer-valued (N, 3) lattice cells."""
    c = cells.astype(np.int32)
    h = (c[:, 0] * np.int32(73856093)) ^ (c[:, 1] * np.int32(19349663)) ^ (
        c[:, 2] * np.int32(83492791))
    h = (h ^ (h >> 13)) * np.int32(1274126177)
    h = h ^ (h >> 16)
    return ((h & 0xFFFF).astype(np.float32)) / 65536.0


@dataclass
class ShadingTables:
    """Per-row shading data for the renderer (R rows).

    Rows ``0..T-1`` are the mesh triangles, row ``T`` is the "miss" row (black), and rows
    above ``T`` are (wall triangle, room) pairs: a wall pixel takes the paint of the room
    it faces (``RoomGrid``), so that all walls of a room share one look and overlapping
    coplanar wall boxes cannot flicker between two looks.

    Attributes:
        lit_rgb: (R, 3) base colour x (ambient + sun Lambert term of the face normal).
        head_rgb: (R, 3) base colour x head-light weight (x |cos| to the view ray per pixel).
        normal: (R, 3) unit face normal.
        texture: (R, 9) kind, amplitude, scale (m), grain direction (3), coordinate
            offset (3, metres).
        wall_base: (T + 1,) first (wall, room) row of each wall triangle, -1 otherwise.
        rooms: the room lookup grid.
    """

    lit_rgb: np.ndarray
    head_rgb: np.ndarray
    normal: np.ndarray
    texture: np.ndarray
    wall_base: np.ndarray
    rooms: 'RoomGrid'


class RoomGrid:
    """5 cm grid of room indices over a scene (``n_rooms`` = outside every room)."""

    RESOLUTION_M = 0.05

    def __init__(self, rooms, width_m: float, depth_m: float):
        res = self.RESOLUTION_M
        self.origin = (-1.0, -1.0)
        self.n_rooms = len(rooms)
        w = int(math.ceil((width_m + 2.0) / res))
        h = int(math.ceil((depth_m + 2.0) / res))
        self.grid = np.full((h, w), self.n_rooms, np.intp)
        for k, room in enumerate(rooms):
            c0, c1 = (int(round((v - self.origin[0]) / res)) for v in (room.x0, room.x1))
            r0, r1 = (int(round((v - self.origin[1]) / res)) for v in (room.y0, room.y1))
            self.grid[max(r0, 0):max(r1, 0), max(c0, 0):max(c1, 0)] = k

    def room_index(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Room index (position in ``scene.rooms``; ``n_rooms`` outside) of world points."""
        h, w = self.grid.shape
        col = np.clip(((x_m - self.origin[0]) / self.RESOLUTION_M).astype(np.intp), 0, w - 1)
        row = np.clip(((y_m - self.origin[1]) / self.RESOLUTION_M).astype(np.intp), 0, h - 1)
        return self.grid[row, col]


def build_shading_tables(mesh, scene, seed: int, ambient: float, sun: float,
                         headlight: float, sun_dir: np.ndarray) -> ShadingTables:
    """Shading tables of a ``SceneMesh`` (see ``ShadingTables``)."""
    wall_label = mesh.label_names.index('wall')
    n_tri = mesh.n_triangles
    walls = np.flatnonzero(mesh.labels == wall_label)
    n_rooms = len(scene.rooms)
    room_ids = np.array([r.id for r in scene.rooms] + [-1])  # paint keys, outside = -1
    # Looks: triangles, then one wall look per room.
    labels = np.concatenate([mesh.labels, np.full(n_rooms + 1, wall_label)])
    surfaces = np.concatenate([mesh.surface_ids, room_ids])
    looks = surface_looks(labels, surfaces, mesh.label_names, seed)
    pair_tri = np.repeat(walls, n_rooms + 1)                      # (wall, room) pairs
    pair_look = n_tri + np.tile(np.arange(n_rooms + 1), len(walls))
    rows_look = np.concatenate([np.arange(n_tri), [0], pair_look])
    rows_tri = np.concatenate([np.arange(n_tri), [0], pair_tri])
    normal = mesh.normals[rows_tri].astype(np.float32)
    normal[n_tri] = 0.0
    base = looks.base_rgb[rows_look]
    base[n_tri] = 0.0
    if getattr(mesh, 'tint', None) is not None:     # tinted parts (goal_core.world.shapes)
        base[:n_tri] *= mesh.tint[:, None]
    lambert = ambient + sun * np.abs(normal @ sun_dir)
    texture = np.concatenate([looks.texture[rows_look, None].astype(np.float32),
                              looks.texture_amp[rows_look, None],
                              looks.texture_scale_m[rows_look, None],
                              looks.grain_dir[rows_look], looks.texture_offset_m[rows_look]],
                             axis=1).astype(np.float32)
    texture[n_tri] = [TEXTURE_FLAT, 0, 1, 0, 0, 0, 0, 0, 0]
    wall_base = np.full(n_tri + 1, -1, np.intp)
    wall_base[walls] = n_tri + 1 + np.arange(len(walls)) * (n_rooms + 1)
    return ShadingTables((base * lambert[:, None]).astype(np.float32),
                         (base * headlight).astype(np.float32), normal, texture, wall_base,
                         RoomGrid(scene.rooms, scene.width_m, scene.depth_m))
