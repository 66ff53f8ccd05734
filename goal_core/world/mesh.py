"""Triangle mesh of a scene with a category label and an instance id on every triangle.

The mesh is what the renderer ray-casts. It holds, in the world frame (metres, z up):

* one floor quad per room at z = 0 (facing up), label ``FLOOR_LABEL_ID``;
* every wall segment of ``Scene.wall_boxes()`` as a closed box, label ``WALL_LABEL_ID``;
* every object of ``Scene.object_boxes()`` as a closed yawed box, label = its index in the
  scene's category set (mp3d21: 0..20), instance = the object's id; or, when the scene's
  ``metadata['object_style']`` is ``'parts'``, as the solid parts of
  ``goal_core.world.shapes`` inside that box (same label, instance and surface);
* optionally one ceiling quad per room at the wall height (facing down), label
  ``CEILING_LABEL_ID``, so that every view is closed.

Labels (int16):

====================  =====  =====================================================
constant              value  meaning
====================  =====  =====================================================
(category index)      0..20  ``get_category_set(scene.category_set).index(name)``
``WALL_LABEL_ID``     21     wall
``FLOOR_LABEL_ID``    22     floor
``CEILING_LABEL_ID``  23     ceiling
``NO_LABEL``          -1     nothing (a ray that hits no triangle)
====================  =====  =====================================================

The three structural ids follow the category count, so they are 21, 22, 23 for mp3d21
(``structural_label_ids(n_categories)`` gives them for another set). Instance ids are the
object ids, ``NO_INSTANCE`` (-1) for walls, floors and ceilings. ``surface_ids`` are an
extra per-triangle key for colour variation only (object id, room id for floors and
ceilings, wall segment index for walls; the renderer paints walls per room itself).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from goal_core.categories import MP3D21, get_category_set
from goal_core.world.scene import FLOOR_LABEL, WALL_LABEL, Box, Scene
from goal_core.world.shapes import OBJECT_STYLES, PART_CATEGORIES, part_boxes

logger = logging.getLogger(__name__)

NO_LABEL = -1
NO_INSTANCE = -1
WALL_LABEL_ID = len(MP3D21)          # 21
FLOOR_LABEL_ID = len(MP3D21) + 1     # 22
CEILING_LABEL_ID = len(MP3D21) + 2   # 23
CEILING_LABEL = 'ceiling'

# Box corner order: bit 0 -> +x, bit 1 -> +y, bit 2 -> +z (local frame, before yaw).
_CORNER_SIGNS = np.array([[(i >> 0) & 1, (i >> 1) & 1, (i >> 2) & 1] for i in range(8)],
                         dtype=np.float64) * 2.0 - 1.0
# 12 triangles, counter-clockwise seen from outside (outward normals by the right-hand rule).
_BOX_TRIANGLES = np.array([
    [0, 2, 3], [0, 3, 1],   # -z (bottom)
    [4, 5, 7], [4, 7, 6],   # +z (top)
    [0, 1, 5], [0, 5, 4],   # -y
    [2, 6, 7], [2, 7, 3],   # +y
    [0, 4, 6], [0, 6, 2],   # -x
    [1, 3, 7], [1, 7, 5],   # +x
], dtype=np.int32)


class MeshError(ValueError):
    """A scene that cannot be turned into a mesh (unknown label, degenerate box)."""


def structural_label_ids(n_categories: int) -> Tuple[int, int, int]:
    """(wall, floor, ceiling) label ids for a category set of ``n_categories`` names."""
    return n_categories, n_categories + 1, n_categories + 2


@dataclass
class SceneMesh:
    """A triangle soup with per-triangle metadata.

    Attributes:
        vertices: (V, 3) float32 world metres.
        triangles: (T, 3) int32 vertex indices, counter-clockwise seen from outside.
        labels: (T,) int16 label ids (see module docstring).
        instances: (T,) int32 object ids, -1 for walls, floors and ceilings.
        surface_ids: (T,) int32 key for per-surface colour variation (object id for objects,
            room id for floors and ceilings, wall segment index for walls).
        normals: (T, 3) float32 unit outward face normals.
        label_names: name of every label id, index = label id.
        tint: (T,) float32 colour multiplier per triangle (1 everywhere but on the tinted
            parts of ``goal_core.world.shapes``, e.g. a firebox), or None: all 1.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    labels: np.ndarray
    instances: np.ndarray
    surface_ids: np.ndarray
    normals: np.ndarray
    label_names: Tuple[str, ...]
    tint: Optional[np.ndarray] = None

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])

    def triangle_centroids(self) -> np.ndarray:
        """(T, 3) float64 centroid of every triangle."""
        return self.vertices[self.triangles].astype(np.float64).mean(axis=1)


def box_vertices(box: Box) -> np.ndarray:
    """(8, 3) world corners of a yawed box, ordered as ``_CORNER_SIGNS``."""
    half = np.asarray(box.size, dtype=np.float64) / 2.0
    local = _CORNER_SIGNS * half
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return local @ rot.T + np.asarray(box.center, dtype=np.float64)


def _quad(x0: float, y0: float, x1: float, y1: float, z: float, up: bool):
    """Two triangles of an axis-aligned horizontal rectangle, normal +z if ``up`` else -z."""
    v = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]], dtype=np.float64)
    tri = np.array([[0, 1, 2], [0, 2, 3]] if up else [[0, 2, 1], [0, 3, 2]], dtype=np.int32)
    return v, tri


class _MeshBuilder:
    def __init__(self):
        self.vertices: List[np.ndarray] = []
        self.triangles: List[np.ndarray] = []
        self.surfaces: List[np.ndarray] = []
        self.meta: List[Tuple[int, int, int, float]] = []  # (label, instance, n_triangles, tint)
        self.n_vertices = 0

    def add(self, vertices: np.ndarray, triangles: np.ndarray, label: int, instance: int,
            surface, tint: float = 1.0) -> None:
        """``surface`` is one id for all of ``triangles`` or a (len(triangles),) array."""
        self.vertices.append(vertices)
        self.triangles.append(triangles + self.n_vertices)
        self.surfaces.append(np.broadcast_to(np.asarray(surface, np.int32), len(triangles)))
        self.meta.append((label, instance, len(triangles), float(tint)))
        self.n_vertices += len(vertices)

    def build(self, label_names: Tuple[str, ...]) -> SceneMesh:
        if not self.triangles:
            raise MeshError('scene has no rooms, walls or objects to mesh')
        vertices = np.concatenate(self.vertices).astype(np.float32)
        triangles = np.concatenate(self.triangles).astype(np.int32)
        counts = [m[2] for m in self.meta]
        labels = np.repeat([m[0] for m in self.meta], counts).astype(np.int16)
        instances = np.repeat([m[1] for m in self.meta], counts).astype(np.int32)
        surfaces = np.concatenate(self.surfaces).astype(np.int32)
        tints = [m[3] for m in self.meta]
        tint = None if all(t == 1.0 for t in tints) else \
            np.repeat(tints, counts).astype(np.float32)
        return SceneMesh(vertices, triangles, labels, instances, surfaces,
                         face_normals(vertices, triangles), label_names, tint)


def face_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(T, 3) float32 unit normals by the right-hand rule (zero for degenerate triangles)."""
    v = vertices.astype(np.float64)[triangles]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.maximum(length, 1e-12)).astype(np.float32)


def build_scene_mesh(scene: Scene, ceiling: bool = True) -> SceneMesh:
    """Triangle mesh of ``scene``: room floors, walls, objects and (optionally) ceilings.

    Raises:
        MeshError: an object whose category is not in the scene's category set, or a box
            with a non-positive size.
    """
    categories = get_category_set(scene.category_set)
    wall_id, floor_id, ceiling_id = structural_label_ids(len(categories))
    label_names = tuple(categories.names) + (WALL_LABEL, FLOOR_LABEL, CEILING_LABEL)
    builder = _MeshBuilder()
    for room in scene.rooms:
        v, t = _quad(room.x0, room.y0, room.x1, room.y1, 0.0, up=True)
        builder.add(v, t, floor_id, NO_INSTANCE, room.id)
        if ceiling:
            v, t = _quad(room.x0, room.y0, room.x1, room.y1, scene.wall_height_m, up=False)
            builder.add(v, t, ceiling_id, NO_INSTANCE, room.id)
    for k, box in enumerate(scene.wall_boxes()):
        builder.add(_checked_box_vertices(box), _BOX_TRIANGLES, wall_id, NO_INSTANCE, k)
    style = scene_object_style(scene)
    for box in scene.object_boxes():
        try:
            label = categories.index(box.label)
        except KeyError as err:
            raise MeshError(f'object {box.instance}: {err}') from None
        if style == 'box' or box.label not in PART_CATEGORIES:     # one solid, as always
            builder.add(_checked_box_vertices(box), _BOX_TRIANGLES, label, box.instance,
                        box.instance)
            continue
        _checked_box_vertices(box)                 # the object's own extents first
        for part in part_boxes(box.center, box.size, box.yaw, box.label, style):
            solid = Box(part.center, part.size, box.yaw, box.label, box.instance)
            builder.add(_checked_box_vertices(solid), _BOX_TRIANGLES, label, box.instance,
                        box.instance, part.tint)
    mesh = builder.build(label_names)
    logger.debug('scene mesh: %d triangles, %d vertices', mesh.n_triangles,
                 len(mesh.vertices))
    return mesh


def scene_object_style(scene: Scene) -> str:
    """How the scene's objects are drawn: ``metadata['object_style']`` ('box' when absent)."""
    style = (scene.metadata or {}).get('object_style', 'box')
    if style not in OBJECT_STYLES:
        raise MeshError(f'scene metadata object_style {style!r} is not one of {OBJECT_STYLES}')
    return style


def _checked_box_vertices(box: Box) -> np.ndarray:
    if not all(s > 0 and math.isfinite(s) for s in box.size):
        raise MeshError(f'box {box.label!r} (instance {box.instance}) has size {box.size}; '
                        'every extent must be positive and finite')
    return box_vertices(box)
