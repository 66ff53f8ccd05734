"""The renderer against analytic ray casting: depth, labels, instances, clipping, looks."""

import math

import numpy as np
import pytest

from goal_core.categories import MP3D21
from goal_core.embodiment import CameraConfig
from goal_core.geometry import Pose2D
from goal_core.world.mesh import (CEILING_LABEL_ID, FLOOR_LABEL_ID, NO_LABEL,
                                  WALL_LABEL_ID)
from goal_core.world.render import RenderConfig, Renderer, RenderError, pixel_rays_optical
from goal_core.world.scene import ObjectInstance

from world_render_scenes import box_room

SMALL = CameraConfig(width=160, height=120)


def _ray_box_t(origin, dirs, box):
    """Slab-method entry distance of rays (N, 3) into a yawed box; inf on a miss."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    o = (origin - np.asarray(box.center)) @ rot
    d = dirs @ rot
    half = np.asarray(box.size) / 2.0
    with np.errstate(divide='ignore', invalid='ignore'):
        t1 = (-half - o) / d
        t2 = (half - o) / d
    t_near = np.nanmax(np.minimum(t1, t2), axis=1)
    t_far = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_far >= t_near) & (t_near > 0), t_near, np.inf)


def _ray_plane_t(origin, dirs, z, rooms):
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (z - origin[2]) / dirs[:, 2]
    p = origin + dirs * t[:, None]
    inside = np.zeros(len(dirs), bool)
    for r in rooms:
        inside |= (p[:, 0] >= r.x0) & (p[:, 0] <= r.x1) & (p[:, 1] >= r.y0) & (p[:, 1] <= r.y1)
    return np.where(inside & (t > 0), t, np.inf)


def analytic_depth(scene, T, camera):
    """(H, W) nearest-hit z-depth by brute-force ray casting against boxes and planes."""
    dirs = pixel_rays_optical(camera.intrinsics).reshape(-1, 3) @ T[:3, :3].T
    origin = T[:3, 3]
    ts = [_ray_box_t(origin, dirs, b) for b in scene.boxes()]
    ts.append(_ray_plane_t(origin, dirs, 0.0, scene.rooms))
    ts.append(_ray_plane_t(origin, dirs, scene.wall_height_m, scene.rooms))
    return np.min(ts, axis=0).reshape(camera.height, camera.width)


def test_facing_a_wall_gives_its_distance_everywhere_on_it():
    scene = box_room(4.0, 3.0)
    frame = Renderer(scene, SMALL).render_base(Pose2D(1.0, 1.5, 0.0))
    k = SMALL.intrinsics
    wall = frame.labels == WALL_LABEL_ID
    assert wall[SMALL.height // 2].all()  # the centre row sees only walls
    # The east wall's inner face (x = 3.95) spans y in [0.05, 2.95]: columns whose ray
    # meets it there see it at z-depth 2.95 whatever the row.
    lateral = (np.arange(k.width) - k.cx) / k.fx * 2.95
    east = wall & (np.abs(lateral) < 1.45 - 0.02)[None, :]
    assert east.sum() > 0.3 * k.width * k.height
    np.testing.assert_allclose(frame.depth_m[east], 3.95 - 1.0, atol=1e-4)
    # The floor at z = 0 seen from 0.88 m: z-depth = 0.88 * fy / (v - cy) on every floor row.
    rows, cols = np.nonzero(frame.labels == FLOOR_LABEL_ID)
    np.testing.assert_allclose(frame.depth_m[rows, cols], 0.88 * k.fy / (rows - k.cy),
                               rtol=1e-4)
    rows, cols = np.nonzero(frame.labels == CEILING_LABEL_ID)
    np.testing.assert_allclose(frame.depth_m[rows, cols], (2.5 - 0.88) * k.fy / (k.cy - rows),
                               rtol=1e-4)


def test_box_shows_its_label_and_instance_in_the_projected_pixels():
    table = ObjectInstance(7, 'table', (2.5, 1.5, 0.5), (0.6, 0.6, 1.0), 0.0, 0)
    scene = box_room(4.0, 3.0, [table])
    frame = Renderer(scene, SMALL).render_base(Pose2D(0.5, 1.5, 0.0))
    k = SMALL.intrinsics
    z = 2.2 - 0.5  # front face
    u0, u1 = k.cx - k.fx * 0.3 / z, k.cx + k.fx * 0.3 / z
    v0, v1 = k.cy - k.fy * (1.0 - 0.88) / z, k.cy + k.fy * 0.88 / z
    uu, vv = np.meshgrid(np.arange(k.width), np.arange(k.height))
    inner = (uu > u0 + 1) & (uu < u1 - 1) & (vv > v0 + 1) & (vv < v1 - 1)
    outer = (uu < u0 - 1) | (uu > u1 + 1) | (vv < v0 - 1) | (vv > v1 + 1)
    assert inner.sum() > 100
    assert np.all(frame.labels[inner] == MP3D21.index('table'))
    assert np.all(frame.instances[inner] == 7)
    np.testing.assert_allclose(frame.depth_m[inner], z, atol=1e-4)
    assert not np.any(frame.instances[outer] == 7)


@pytest.mark.parametrize('pose', [Pose2D(0.8, 0.6, 0.4), Pose2D(4.4, 2.0, 2.6),
                                  Pose2D(7.5, 2.2, -2.0), Pose2D(3.0, 0.9, 1.2)])
def test_depth_matches_brute_force_ray_box_distances(scene_two_rooms, pose):
    camera = CameraConfig(width=64, height=48, tilt_deg=10.0, max_depth_m=20.0,
                          min_depth_m=0.01)
    renderer = Renderer(scene_two_rooms, camera)
    T = renderer.base_camera_pose(pose)
    frame = renderer.render(T)
    expected = analytic_depth(scene_two_rooms, T, camera)
    assert np.isfinite(expected).all()
    np.testing.assert_allclose(frame.depth_m, expected, atol=2e-4)


def test_labels_and_instances_agree_with_the_scene(scene_two_rooms):
    frame = Renderer(scene_two_rooms, SMALL).render_base(Pose2D(3.5, 1.0, 2.4))
    category = {o.id: MP3D21.index(o.category) for o in scene_two_rooms.objects}
    objects = frame.instances >= 0
    assert len(np.unique(frame.instances[objects])) >= 2
    for inst in np.unique(frame.instances[objects]):
        assert np.all(frame.labels[frame.instances == inst] == category[inst])
    structural = np.isin(frame.labels, [WALL_LABEL_ID, FLOOR_LABEL_ID, CEILING_LABEL_ID])
    assert np.all(frame.instances[~objects] == -1)
    assert np.all(structural == ~objects)


def test_depth_outside_the_range_is_zero_but_labels_stay():
    near = Renderer(box_room(4.0, 3.0), SMALL).render_base(Pose2D(3.65, 1.5, 0.0))
    wall = near.labels == WALL_LABEL_ID
    assert wall[SMALL.height // 2].all()
    assert np.all(near.depth_m[wall] == 0.0)  # 0.3 m < min depth 0.5 m
    far = Renderer(box_room(12.0, 3.0), SMALL).render_base(Pose2D(1.0, 1.5, 0.0))
    k = SMALL.intrinsics
    centre = far.labels[:, int(k.cx) - 1:int(k.cx) + 2]
    assert np.all(centre[k.height // 2 - 5:k.height // 2 + 5] == WALL_LABEL_ID)
    assert np.all(far.depth_m[:, int(k.cx) - 1:int(k.cx) + 2][centre == WALL_LABEL_ID] == 0.0)
    assert far.depth_m.max() <= 5.0 and far.depth_m[far.depth_m > 0].min() >= 0.5


def test_rays_that_hit_nothing():
    scene = box_room(4.0, 3.0)
    frame = Renderer(scene, SMALL, RenderConfig(noise_std=0.0)).render_base(
        Pose2D(-1.0, 1.5, math.pi))  # outside, looking away from the house
    assert np.all(frame.labels == NO_LABEL) and np.all(frame.instances == -1)
    assert np.all(frame.depth_m == 0.0) and np.all(frame.rgb == 0)


def test_looks_are_seeded_noisy_and_vary_per_instance(scene_two_rooms):
    pose = Pose2D(4.4, 2.0, 2.6)
    a = Renderer(scene_two_rooms, SMALL, RenderConfig(seed=3))
    b = Renderer(scene_two_rooms, SMALL, RenderConfig(seed=3))
    c = Renderer(scene_two_rooms, SMALL, RenderConfig(seed=4))
    fa, fb, fc = a.render_base(pose), b.render_base(pose), c.render_base(pose)
    assert fa.rgb.dtype == np.uint8 and fa.rgb.shape == (120, 160, 3)
    np.testing.assert_array_equal(fa.rgb, fb.rgb)
    assert np.abs(fa.rgb.astype(int) - fc.rgb.astype(int)).mean() > 5
    steady = Renderer(scene_two_rooms, SMALL, RenderConfig(seed=3, exposure_jitter=0.0))
    first, again = steady.render_base(pose), steady.render_base(pose)  # fresh noise draw
    diff = again.rgb.astype(float) - first.rgb.astype(float)
    assert 0.5 < diff.std() < 10 and abs(diff.mean()) < 1.0  # zero-mean pixel noise
    # Exposure jitter changes the frame's overall brightness from frame to frame.
    means = [a.render_base(pose).rgb.mean() for _ in range(6)]
    assert np.ptp(means) > 2.0
    # Same category, different instance: a different mean colour (seeded by the instance).
    flat = RenderConfig(seed=3, noise_std=0.0, exposure_jitter=0.0)
    r = Renderer(scene_two_rooms, CameraConfig(width=320, height=240), flat)
    means = []
    for inst, pose in ((12, Pose2D(2.5, 0.6, math.pi)), (16, Pose2D(5.6, 1.2, -0.3))):
        frame = r.render_base(pose)
        assert (frame.instances == inst).sum() > 200
        means.append(frame.rgb[frame.instances == inst].mean(axis=0))
    assert np.abs(means[0] - means[1]).max() > 8


def test_bad_pose_is_rejected():
    r = Renderer(box_room(), SMALL)
    with pytest.raises(RenderError, match='4x4'):
        r.render(np.eye(3))
    bad = np.eye(4)
    bad[0, 0] = 2.0
    with pytest.raises(RenderError, match='orthonormal'):
        r.render(bad)


def test_geometry_only_render_matches_the_full_one(scene_two_rooms):
    r = Renderer(scene_two_rooms, SMALL)
    pose = Pose2D(3.5, 1.0, 2.4)
    full, geo = r.render_base(pose), r.render_base(pose, with_rgb=False)
    np.testing.assert_array_equal(full.depth_m, geo.depth_m)
    np.testing.assert_array_equal(full.labels, geo.labels)
    assert geo.rgb.shape == full.rgb.shape and not geo.rgb.any()


def test_walls_take_the_paint_of_the_room_they_face(scene_two_rooms):
    from goal_core.world.palette import RoomGrid
    grid = RoomGrid(scene_two_rooms.rooms, scene_two_rooms.width_m, scene_two_rooms.depth_m)
    x = np.array([0.1, 4.9, 5.1, 8.9, -0.5, 2.0])
    y = np.array([2.0, 3.9, 0.2, 2.0, 2.0, 4.5])
    np.testing.assert_array_equal(grid.room_index(x, y), [0, 0, 1, 1, 2, 2])
    # Every wall triangle's "living room" row carries the same paint (only the shading
    # differs), and the kitchen's paint row differs from it.
    flat = RenderConfig(noise_std=0.0)
    r = Renderer(scene_two_rooms, SMALL, flat)
    t = r._tables
    walls = np.flatnonzero(t.wall_base >= 0)
    rows = t.wall_base[walls][:, None] + np.arange(len(scene_two_rooms.rooms) + 1)
    living = rows[:, 0]
    # The same room's look on every wall triangle: base colours agree up to the shading.
    ratio = t.head_rgb[living] / t.head_rgb[living][:1]
    np.testing.assert_allclose(ratio, 1.0, rtol=1e-5)
    assert not np.allclose(t.head_rgb[rows[0, 0]], t.head_rgb[rows[0, 1]])


def test_back_projected_depth_lands_on_the_surfaces(scene_two_rooms):
    """The convention perception relies on: p_map = T @ (depth * K^-1 [u, v, 1])."""
    camera = CameraConfig(width=120, height=90, tilt_deg=15.0)
    renderer = Renderer(scene_two_rooms, camera)
    frame = renderer.render_base(Pose2D(1.0, 2.0, 0.1))
    k = frame.intrinsics
    v, u = np.nonzero(frame.valid_depth)
    z = frame.depth_m[v, u].astype(np.float64)
    cam = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)
    pts = cam @ frame.T_map_optical[:3, :3].T + frame.T_map_optical[:3, 3]
    labels = frame.labels[v, u]
    np.testing.assert_allclose(pts[labels == FLOOR_LABEL_ID, 2], 0.0, atol=1e-3)
    east = (labels == WALL_LABEL_ID) & (np.abs(pts[:, 0] - 4.95) < 0.02)
    assert east.sum() > 50  # the living room's east wall (x = 5 - 0.05)
    sofa = labels == MP3D21.index('sofa')
    assert sofa.any() and np.all(np.abs(pts[sofa, 1] - 3.4) <= 0.45 + 1e-3)
    assert np.all(pts[sofa, 2] <= 0.8 + 1e-3)


def test_palette_shares_colours_across_categories():
    """Colour alone must not identify a category: material families are shared."""
    from goal_core.world.palette import MATERIALS
    shared = {(a, b) for a in MP3D21 for b in MP3D21 if a < b
              and set(MATERIALS[a].colors) & set(MATERIALS[b].colors)}
    for pair in (('chair', 'table'), ('cushion', 'sofa'), ('sink', 'toilet'),
                 ('bathtub', 'toilet'), ('cabinet', 'chest_of_drawers')):
        assert tuple(sorted(pair)) in shared
    assert len(shared) >= 20
    assert set(MATERIALS) >= set(MP3D21) | {'wall', 'floor', 'ceiling'}
