"""Labelled point clouds for segmentation training: shards, synthetic rooms, rendered houses.

A shard is one compressed ``.npz`` per trajectory with ``points`` (N,3) float32 metres,
``colors`` (N,3) uint8, ``labels`` (N,) int16 (``labels.LABEL_NAMES`` ids, -1 none) and
``seed``. ``build_rendered_clouds`` writes them atomically and skips shards already on
disk, so an interrupted build resumes where it stopped.
"""

from __future__ import annotations

import io
import logging
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import List

import numpy as np

from goal_core.atomic import atomic_write_bytes, atomic_write_json
from goal_core.config import to_dict
from goal_core.perception.config import MappingConfig, SegDataConfig
from goal_core.perception.labels import FLOOR_LABEL, NUM_CATEGORIES, NUM_CLASSES, WALL_LABEL
from goal_core.perception.pointcloud import PointCloudMapper

logger = logging.getLogger(__name__)


@dataclass
class LabelledCloud:
    points: np.ndarray
    colors: np.ndarray
    labels: np.ndarray
    seed: int = -1

    def __len__(self) -> int:
        return len(self.points)


def save_cloud(path: Path, cloud: LabelledCloud) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, points=cloud.points.astype(np.float32),
                        colors=cloud.colors.astype(np.uint8), labels=cloud.labels.astype(np.int16),
                        seed=np.int64(cloud.seed))
    atomic_write_bytes(path, buf.getvalue())


def load_cloud(path: Path) -> LabelledCloud:
    with np.load(path) as z:
        return LabelledCloud(z['points'], z['colors'], z['labels'], int(z['seed']))


def list_shards(directory: Path) -> List[Path]:
    return sorted(Path(directory).glob('cloud_*.npz'))


# ---------------------------------------------------------------- synthetic rooms
def synthetic_room(rng: np.random.Generator, size_m: float = 4.0, n_objects: int = 4,
                   spacing_m: float = 0.05, colour_noise: float = 12.0) -> LabelledCloud:
    """A box room (floor, four walls) with axis-aligned boxes of random categories.

    Each category has a fixed colour (so a tiny network can learn it); surfaces are sampled
    on a ``spacing_m`` grid.
    """
    pts, labs = [], []
    g = np.arange(0, size_m, spacing_m) + spacing_m / 2
    xx, yy = np.meshgrid(g, g)
    pts.append(np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], 1))
    labs.append(np.full(xx.size, FLOOR_LABEL))
    h = np.arange(0, 2.0, spacing_m) + spacing_m / 2
    aa, hh = np.meshgrid(g, h)
    for fixed, axis in ((0.0, 0), (size_m, 0), (0.0, 1), (size_m, 1)):
        w = np.stack([aa.ravel(), aa.ravel(), hh.ravel()], 1)
        w[:, axis] = fixed
        pts.append(w)
        labs.append(np.full(len(w), WALL_LABEL))
    cats = rng.choice(NUM_CATEGORIES, size=n_objects, replace=False)
    k = int(math.ceil(math.sqrt(n_objects)))   # boxes sit in distinct cells of a k x k grid
    cell = (size_m - 0.2) / k
    slots = rng.choice(k * k, size=n_objects, replace=False)
    for c, slot in zip(cats, slots):
        sx, sy = rng.uniform(0.4, 0.9, 2) * cell
        sz = rng.uniform(0.3, 1.2)
        x0 = 0.1 + (slot % k) * cell + rng.uniform(0, cell - sx)
        y0 = 0.1 + (slot // k) * cell + rng.uniform(0, cell - sy)
        box = _box_surface(x0, y0, sx, sy, sz, spacing_m)
        pts.append(box)
        labs.append(np.full(len(box), c))
    points = np.concatenate(pts)
    labels = np.concatenate(labs).astype(np.int16)
    palette = np.random.default_rng(1234).integers(30, 226, (NUM_CLASSES, 3))
    colors = palette[labels] + rng.normal(0, colour_noise, (len(labels), 3))
    return LabelledCloud(points.astype(np.float32), np.clip(colors, 0, 255).astype(np.uint8),
                         labels)


def _box_surface(x0, y0, sx, sy, sz, step) -> np.ndarray:
    """Points on the top and four sides of an axis-aligned box standing on the floor."""
    xs = np.arange(x0, x0 + sx, step)
    ys = np.arange(y0, y0 + sy, step)
    zs = np.arange(0, sz, step)
    out = [np.stack(np.meshgrid(xs, ys, [sz]), -1).reshape(-1, 3)]
    for y in (y0, y0 + sy):
        out.append(np.stack(np.meshgrid(xs, [y], zs), -1).reshape(-1, 3))
    for x in (x0, x0 + sx):
        out.append(np.stack(np.meshgrid([x], ys, zs), -1).reshape(-1, 3))
    return np.concatenate(out)


# ---------------------------------------------------------------- rendered houses
def rendered_clouds_for_seed(seed: int, cfg: SegDataConfig,
                             mapping: MappingConfig) -> List[LabelledCloud]:
    """``cfg.trajectories_per_house`` labelled clouds of house ``seed``: each renders a
    ``random_trajectory`` (world-B), accumulates its frames with a ``PointCloudMapper``
    and labels every voxel with the majority of the renderer's per-pixel labels."""
    from goal_core.embodiment import CameraConfig
    from goal_core.world.house import generate_house
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.render import RenderConfig, Renderer
    from goal_core.world.trajectories import random_trajectory
    from goal_core.world.config import HouseConfig
    scene = generate_house(seed, HouseConfig(object_style=cfg.object_style))
    gt = full_semantic_map(scene)
    camera = CameraConfig(width=cfg.image_width, height=cfg.image_height)
    renderer = Renderer(scene, camera, RenderConfig(seed=seed, n_threads=1))
    mapping = replace(mapping, n_label_classes=NUM_CLASSES)
    clouds = []
    for t in range(cfg.trajectories_per_house):
        rng = np.random.default_rng([seed, t])
        mapper = PointCloudMapper(mapping)
        for pose in random_trajectory(scene, cfg.steps_per_trajectory, rng, gt=gt):
            frame = renderer.render_base(pose)
            mapper.integrate(frame.rgb, frame.depth_m, frame.intrinsics, frame.T_map_optical,
                             'm', labels=frame.labels)
        pts, cols = mapper.cloud()
        lab = mapper.voxels.majority_labels()
        if cfg.max_points_per_cloud and len(pts) > cfg.max_points_per_cloud:
            keep = np.sort(rng.choice(len(pts), cfg.max_points_per_cloud, replace=False))
            pts, cols, lab = pts[keep], cols[keep], lab[keep]
        clouds.append(LabelledCloud(pts, cols, lab, seed))
    return clouds


def _check_same_world(out_dir: Path, cfg: SegDataConfig) -> None:
    """Refuse to add clouds to a folder whose earlier builds drew the objects otherwise (a
    config without ``object_style`` predates the option: boxes)."""
    import json
    for path in sorted(Path(out_dir).glob('config*.json')):
        try:
            style = json.loads(path.read_text()).get('data', {}).get('object_style', 'box')
        except (OSError, ValueError, AttributeError):
            continue
        if style != cfg.object_style:
            raise ValueError(f'{out_dir} holds clouds of object style {style!r} ({path.name}); '
                             f'this build draws {cfg.object_style!r}: use another folder')


def build_rendered_clouds(out_dir: Path, cfg: SegDataConfig, mapping: MappingConfig,
                          progress=None) -> List[Path]:
    """Render and save the clouds of ``cfg`` into ``out_dir`` (resumable, atomic per shard).

    Builds of disjoint seed ranges (``cfg.seed_offset``) may share ``out_dir`` and run at the
    same time: a shard's name holds its seed, and a build that does not start at the first
    seed keeps its config and manifest under names of its own (``config_<first>-<end>.json``).
    """
    from goal_core.seeds import split_seeds
    out_dir = Path(out_dir)
    seeds = list(split_seeds(cfg.split, cfg.n_houses, cfg.seed_offset))
    tag = '' if cfg.seed_offset == 0 else f'_{cfg.seed_offset}-{cfg.seed_offset + cfg.n_houses}'
    _check_same_world(out_dir, cfg)
    atomic_write_json(out_dir / f'config{tag}.json', {'data': to_dict(cfg), 'mapping': to_dict(mapping)})
    paths = []
    it = progress(seeds, desc=f'render {cfg.split} clouds') if progress else seeds
    for seed in it:
        targets = [out_dir / f'cloud_{seed}_{t}.npz' for t in range(cfg.trajectories_per_house)]
        if not all(p.exists() for p in targets):
            for p, cloud in zip(targets, rendered_clouds_for_seed(seed, cfg, mapping)):
                save_cloud(p, cloud)
            logger.info('house %d: %s voxels', seed, [len(load_cloud(p)) for p in targets])
        paths += targets
    atomic_write_json(out_dir / f'manifest{tag}.json', {'shards': [p.name for p in paths],
                                                  'complete': True})
    return paths
