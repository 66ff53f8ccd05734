"""``goal world sample|show|render``: procedural houses, their maps and camera views.

Every ``SCENE`` argument is an integer seed or a scene JSON file (docs/scene.schema.json).

Examples::

    goal world sample 1000000 --out house.json        # generate and save a house
    goal world show house.json --out house.png         # semantic map with a legend
    goal world render 1000000 --out-dir views/         # RGB, depth and label PNGs
"""

from __future__ import annotations

import argparse
import math


def register(subparsers) -> None:
    p = subparsers.add_parser('world', help='procedural houses: generate, draw maps, render views')
    sub = p.add_subparsers(dest='world_cmd', required=True)

    s = sub.add_parser('sample', help='generate a house from a seed and save it as JSON')
    s.add_argument('seed', type=int, help='house seed (see goal_core.seeds for the split ranges)')
    s.add_argument('--out', default=None, help='scene JSON to write')
    s.add_argument('--config', default=None, help='YAML mirroring goal_core.world.config.HouseConfig')
    s.set_defaults(func=_sample)

    sh = sub.add_parser('show', help='write a PNG of the full semantic map with a legend')
    sh.add_argument('scene', help='seed or scene JSON file')
    sh.add_argument('--out', required=True, help='PNG to write')
    sh.add_argument('--navigable', action='store_true', help='overlay the navigable cells')
    sh.add_argument('--mask', choices=('square', 'egocentric'), default=None,
                    help='overlay a simulated partial-map mask instead')
    sh.add_argument('--mask-seed', type=int, default=0)
    sh.set_defaults(func=_show)

    r = sub.add_parser('render', help='render RGB, depth and label images from a pose')
    r.add_argument('scene', help='seed or scene JSON file')
    r.add_argument('--out-dir', required=True)
    r.add_argument('--pose', nargs=3, type=float, metavar=('X', 'Y', 'YAW_DEG'), default=None,
                   help='base pose in metres/degrees (default: a navigable cell of the largest room)')
    r.set_defaults(func=_render)


def _sample(args: argparse.Namespace) -> int:
    from goal_core.config import load_config
    from goal_core.world.config import HouseConfig
    from goal_core.world.house import generate_house
    from goal_core.world.scene_io import save_scene

    scene = generate_house(args.seed, load_config(HouseConfig, args.config))
    kinds = ', '.join(f'{r.id}:{r.kind}' for r in scene.rooms)
    print(f'house {args.seed}: {scene.width_m:.1f} x {scene.depth_m:.1f} m, '
          f'{len(scene.rooms)} rooms ({kinds}), {len(scene.doors)} doors, '
          f'{len(scene.objects)} objects')
    if args.out:
        save_scene(scene, args.out)
        print(f'wrote {args.out}')
    return 0


def _show(args: argparse.Namespace) -> int:
    import numpy as np

    from goal_core.world.maps import full_semantic_map
    from goal_core.world.masks import path_mask
    from goal_core.world.scene_io import scene_from_seed_or_file
    from goal_core.world.viz import save_semantic_png

    scene = scene_from_seed_or_file(args.scene)
    gt = full_semantic_map(scene)
    overlay = gt.navigable if args.navigable else None
    if args.mask:
        overlay = path_mask(gt, args.mask, np.random.default_rng(args.mask_seed))
    title = f'{scene.name or args.scene}: ' + ', '.join(r.kind for r in scene.rooms)
    save_semantic_png(gt.semantic, args.out, title=title, overlay=overlay)
    print(f'wrote {args.out} ({gt.geometry.height}x{gt.geometry.width} cells, '
          f'{len(scene.objects)} objects)')
    return 0


def _render(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from goal_core.geometry import Pose2D
    from goal_core.world.scene_io import scene_from_seed_or_file

    try:
        from goal_core.world.render import Renderer
    except ImportError as exc:
        print(f'goal world render needs goal_core.world.render.Renderer, which is not '
              f'available yet ({exc})')
        return 2
    scene = scene_from_seed_or_file(args.scene)
    pose = Pose2D(args.pose[0], args.pose[1], math.radians(args.pose[2])) if args.pose \
        else default_view_pose(scene)
    renderer = Renderer(scene)
    frame = renderer.render(renderer.base_camera_pose(pose))
    out = Path(args.out_dir)
    paths = write_frame_pngs(frame, out)
    print(f'rendered {scene.name or args.scene} from x={pose.x:.2f} y={pose.y:.2f} '
          f'yaw={math.degrees(pose.yaw):.0f} deg; valid depth '
          f'{100 * np.mean(frame.depth_m > 0):.0f}%; wrote ' + ', '.join(str(p) for p in paths))
    return 0


def default_view_pose(scene):
    """A navigable pose in the largest room, facing its farthest wall."""
    import numpy as np

    from goal_core.geometry import Pose2D
    from goal_core.world.maps import full_semantic_map

    gt = full_semantic_map(scene)
    room = max(scene.rooms, key=lambda r: r.area_m2)
    cells = np.argwhere(gt.navigable & (gt.rooms == room.id))
    if not len(cells):
        cells = np.argwhere(gt.navigable)
    cx, cy = room.center
    xs, ys = gt.geometry.cell_to_world(cells[:, 0], cells[:, 1])
    k = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
    yaw = 0.0 if (room.x1 - room.x0) >= (room.y1 - room.y0) else math.pi / 2
    return Pose2D(float(xs[k]), float(ys[k]), yaw)


def write_frame_pngs(frame, out_dir):
    """rgb.png, depth.png (16-bit millimetres) and labels.png (colour-coded) in ``out_dir``."""
    from pathlib import Path

    import numpy as np
    from PIL import Image

    from goal_core.atomic import atomic_save_with
    from goal_core.world.viz import category_colours

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    depth_mm = np.clip(np.round(frame.depth_m * 1000.0), 0, 65535).astype(np.uint16)
    cols = np.vstack([category_colours(21), [[0.55, 0.55, 0.55], [0.85, 0.8, 0.7]]])
    labels = frame.labels.astype(np.int64)
    rgb_labels = np.zeros(labels.shape + (3,), np.uint8)
    ok = labels >= 0
    rgb_labels[ok] = (cols[np.clip(labels[ok], 0, len(cols) - 1)] * 255).astype(np.uint8)
    images = {'rgb.png': Image.fromarray(frame.rgb), 'depth.png': Image.fromarray(depth_mm),
              'labels.png': Image.fromarray(rgb_labels)}
    paths = []
    for name, img in images.items():
        atomic_save_with(out / name, lambda p, img=img: img.save(p, format='PNG'), suffix='.png')
        paths.append(out / name)
    return paths
