"""The scene mesh: triangle counts, outward normals and labels against the scene."""

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.world.mesh import (CEILING_LABEL_ID, FLOOR_LABEL_ID, NO_INSTANCE,
                                  WALL_LABEL_ID, MeshError, build_scene_mesh)
from goal_core.world.scene import ObjectInstance

from world_render_scenes import box_room


def test_label_constants_follow_mp3d21():
    assert (WALL_LABEL_ID, FLOOR_LABEL_ID, CEILING_LABEL_ID) == (21, 22, 23)
    assert len(MP3D21) == 21


def test_triangle_counts_and_metadata(scene_two_rooms):
    scene = scene_two_rooms
    mesh = build_scene_mesh(scene, ceiling=True)
    n_walls = len(scene.wall_boxes())
    expected = 2 * 2 * len(scene.rooms) + 12 * (n_walls + len(scene.objects))
    assert mesh.n_triangles == expected
    assert (mesh.labels == WALL_LABEL_ID).sum() == 12 * n_walls
    assert (mesh.labels == FLOOR_LABEL_ID).sum() == 2 * len(scene.rooms)
    assert (mesh.labels == CEILING_LABEL_ID).sum() == 2 * len(scene.rooms)
    for obj in scene.objects:
        mine = mesh.instances == obj.id
        assert mine.sum() == 12
        assert np.all(mesh.labels[mine] == MP3D21.index(obj.category))
    structural = mesh.labels >= WALL_LABEL_ID
    assert np.all(mesh.instances[structural] == NO_INSTANCE)
    assert mesh.label_names[WALL_LABEL_ID] == 'wall'
    assert mesh.label_names[CEILING_LABEL_ID] == 'ceiling'
    no_ceiling = build_scene_mesh(scene, ceiling=False)
    assert no_ceiling.n_triangles == expected - 2 * len(scene.rooms)


def test_box_normals_point_outward(scene_two_rooms):
    mesh = build_scene_mesh(scene_two_rooms)
    obj = scene_two_rooms.objects[1]  # the yawed table
    mine = np.flatnonzero(mesh.instances == obj.id)
    centre = np.asarray(obj.center)
    cent = mesh.triangle_centroids()[mine]
    assert np.all(np.einsum('ij,ij->i', cent - centre, mesh.normals[mine]) > 0)
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
    floors = mesh.labels == FLOOR_LABEL_ID
    ceilings = mesh.labels == CEILING_LABEL_ID
    assert np.allclose(mesh.normals[floors], [0, 0, 1])
    assert np.allclose(mesh.normals[ceilings], [0, 0, -1])


def test_yawed_box_corners_match_footprint(scene_two_rooms):
    mesh = build_scene_mesh(scene_two_rooms, ceiling=False)
    box = scene_two_rooms.object_boxes()[1]
    tris = mesh.triangles[mesh.instances == box.instance]
    corners = np.unique(mesh.vertices[tris.reshape(-1)][:, :2].round(5), axis=0)
    expected = np.unique(np.round(box.footprint_corners(), 5), axis=0)
    np.testing.assert_allclose(corners, expected, atol=1e-4)


def test_bad_objects_are_rejected():
    with pytest.raises(MeshError, match='unknown category'):
        build_scene_mesh(box_room(objects=[ObjectInstance(1, 'spaceship', (1, 1, 0.5),
                                                          (0.5, 0.5, 1.0))]))
    with pytest.raises(MeshError, match='size'):
        build_scene_mesh(box_room(objects=[ObjectInstance(1, 'chair', (1, 1, 0.5),
                                                          (0.5, 0.0, 1.0))]))
