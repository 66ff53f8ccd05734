"""Objects drawn in parts (``HouseConfig.object_style='parts'``): inside their boxes, the
same maps, and a renderer that sees through where a box would be solid."""

import math
from dataclasses import replace

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.embodiment import CameraConfig
from goal_core.geometry import Pose2D
from goal_core.world.config import HouseConfig
from goal_core.world.house import generate_house
from goal_core.world.maps import full_semantic_map
from goal_core.world.mesh import WALL_LABEL_ID, MeshError, build_scene_mesh
from goal_core.world.render import RenderConfig, Renderer
from goal_core.world.scene import ObjectInstance
from goal_core.world.scene_io import scene_from_dict, scene_to_dict
from goal_core.world.shapes import (PART_CATEGORIES, SOOT_TINT, object_parts, part_boxes)

from world_render_scenes import box_room

SMALL = CameraConfig(width=160, height=120)

# Sizes as the generator draws them (furnish / rooms_*: metres).
SIZES = {'sink': [(0.6, 0.5, 0.85), (0.45, 0.4, 0.15)], 'shower': [(0.9, 0.9, 2.1)],
         'counter': [(2.0, 0.62, 0.9), (1.5, 0.9, 0.9)], 'stool': [(0.45, 0.45, 0.4)],
         'fireplace': [(1.5, 0.5, 1.1)], 'gym_equipment': [(0.8, 1.6, 1.4), (0.5, 0.5, 0.5)]}


def _parts_scene(style: str, obj: ObjectInstance):
    scene = box_room(4.0, 3.0, [obj])
    if style != 'box':
        scene.metadata = {'object_style': style}
    return scene


def test_box_style_and_unshaped_categories_are_the_whole_box():
    assert object_parts('sink', (0.6, 0.5, 0.85), 'box') == [(-0.3, 0.3, -0.25, 0.25, 0.0, 0.85)]
    assert object_parts('bed', (2.0, 1.6, 0.5), 'parts') == [(-1.0, 1.0, -0.8, 0.8, 0.0, 0.5)]
    with pytest.raises(ValueError, match='object style'):
        object_parts('sink', (0.6, 0.5, 0.85), 'blobs')
    with pytest.raises(ValueError, match='object_style'):
        HouseConfig(object_style='blobs')


@pytest.mark.parametrize('category', PART_CATEGORIES)
def test_parts_lie_inside_the_box_and_leave_some_of_it_empty(category):
    for size in SIZES[category]:
        X, Y, Z = size
        parts = object_parts(category, size, 'parts')
        assert len(parts) >= 3
        volume = 0.0
        for p in parts:
            x0, x1, y0, y1, z0, z1 = p[:6]
            assert -X / 2 - 1e-9 <= x0 < x1 <= X / 2 + 1e-9
            assert -Y / 2 - 1e-9 <= y0 < y1 <= Y / 2 + 1e-9
            assert -1e-9 <= z0 < z1 <= Z + 1e-9
            volume += (x1 - x0) * (y1 - y0) * (z1 - z0)
        # Overlaps only add volume, so the sum bounds the solid from above: a shape that
        # filled its box would reach X * Y * Z.
        assert volume < 0.97 * X * Y * Z, (category, size)
        # The parts reach every face of the box: the footprint and height are the object's.
        lo = np.min([p[:6] for p in parts], axis=0)
        hi = np.max([p[:6] for p in parts], axis=0)
        np.testing.assert_allclose([lo[0], hi[1], lo[2], hi[3], lo[4], hi[5]],
                                   [-X / 2, X / 2, -Y / 2, Y / 2, 0.0, Z], atol=1e-9)


def test_part_boxes_follow_the_object_pose():
    center, size, yaw = (2.0, 1.0, 0.45), (1.2, 0.5, 0.9), math.pi / 2
    boxes = part_boxes(center, size, yaw, 'counter', 'parts')
    top = max(boxes, key=lambda b: b.center[2])          # the worktop: the whole footprint
    np.testing.assert_allclose(top.center[:2], center[:2], atol=1e-9)
    assert top.center[2] + top.size[2] / 2 == pytest.approx(0.9)
    # The plinth is recessed at the front (+y local): with yaw 90 deg, local +y is world -x,
    # so the plinth's centre moves towards world +x (the back).
    plinth = min(boxes, key=lambda b: b.center[2])
    assert plinth.center[0] > center[0] + 0.01
    assert plinth.center[2] - plinth.size[2] / 2 == pytest.approx(0.0)


def test_house_in_parts_has_the_same_objects_and_maps():
    cfg = HouseConfig.small()
    a = generate_house(5, cfg)
    b = generate_house(5, replace(cfg, object_style='parts'))
    assert 'object_style' not in a.metadata and b.metadata['object_style'] == 'parts'
    assert a.objects == b.objects
    np.testing.assert_array_equal(full_semantic_map(a).semantic.data,
                                  full_semantic_map(b).semantic.data)
    ma, mb = build_scene_mesh(a), build_scene_mesh(b)
    shaped = [o for o in b.objects if o.category in PART_CATEGORIES]
    assert shaped, 'the house should hold some of the shaped categories'
    assert mb.n_triangles > ma.n_triangles
    for o in b.objects:
        mine = mb.instances == o.id
        n_parts = len(object_parts(o.category, o.size, 'parts'))
        assert mine.sum() == 12 * n_parts
        assert np.all(mb.labels[mine] == MP3D21.index(o.category))
        # Every vertex of the object's parts lies inside its yawed box.
        tri = mb.vertices[mb.triangles[mine]].reshape(-1, 3).astype(np.float64)
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        d = tri - np.asarray(o.center)
        local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], 1)
        assert np.all(np.abs(local) <= np.asarray(o.size) / 2 + 1e-4)
    # The style travels with the scene file.
    assert scene_from_dict(scene_to_dict(b)).metadata['object_style'] == 'parts'
    assert ma.tint is None


def test_unknown_style_in_a_scene_file_is_a_mesh_error():
    scene = _parts_scene('blobs', ObjectInstance(1, 'sink', (2.0, 0.3, 0.425), (0.6, 0.5, 0.85)))
    with pytest.raises(MeshError, match='object_style'):
        build_scene_mesh(scene)


def test_a_pedestal_sink_shows_the_wall_behind_it():
    """Seen from the front, a box sink covers its whole outline; the pedestal sink leaves
    the wall visible on both sides of its pedestal, below the bowl."""
    sink = ObjectInstance(1, 'sink', (2.0, 0.3, 0.425), (0.6, 0.5, 0.85), 0.0)
    frames = {style: Renderer(_parts_scene(style, sink), SMALL, RenderConfig(noise_std=0.0))
              .render_base(Pose2D(2.0, 2.2, -math.pi / 2)) for style in ('box', 'parts')}
    outline = frames['box'].instances == 1
    parts = frames['parts'].instances == 1
    assert parts.any() and not (parts & ~outline).any()      # inside the box's outline
    assert parts.sum() < 0.75 * outline.sum()
    # where the box was solid, the wall behind the sink now shows
    assert (outline & (frames['parts'].labels == WALL_LABEL_ID)).sum() > 0.1 * outline.sum()


def test_the_firebox_is_darker_than_the_fireplace():
    fire = ObjectInstance(1, 'fireplace', (2.0, 0.3, 0.55), (1.5, 0.5, 1.1), 0.0)
    scene = _parts_scene('parts', fire)
    mesh = build_scene_mesh(scene)
    assert mesh.tint is not None
    assert set(np.unique(mesh.tint[mesh.instances == 1])) == {SOOT_TINT, 1.0}
    frame = Renderer(scene, SMALL, RenderConfig(noise_std=0.0)).render_base(
        Pose2D(2.0, 2.4, -math.pi / 2))
    mine = frame.instances == 1
    grey = frame.rgb.astype(np.float64).mean(axis=2)
    depth = frame.depth_m
    front = mine & (depth < depth[mine].min() + 0.05)       # the face towards the camera
    deep = mine & (depth > depth[mine].min() + 0.25)        # the firebox, 0.38 m further in
    assert front.sum() > 100 and deep.sum() > 30
    assert np.median(grey[deep]) < 0.6 * np.median(grey[front])
