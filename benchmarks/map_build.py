"""Per-stage cost of segmentation_node's map build, in process, on a synthetic voxel cloud.

A store of N voxels (half on the floor, one in seven labelled with an object category)
receives updates of M new voxels, one per frame; after each, the map is built as
segmentation_node builds it: merge the update (``CloudStore``), snapshot, project
(``LiveProjection``: only the changed rows; the whole-cloud ``project_to_map`` is timed
beside it for reference and checked equal), copy, detection rule, 8-bit semantic Image and
OccupancyGrid. Prints the median per stage (ms) over the frames.

    .venv/bin/python benchmarks/map_build.py --voxels 100000,300000,800000
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

STAGES = ('merge update', 'snapshot', 'project (live)', 'copy', 'detection rule',
          'semantic Image (8UC)', 'OccupancyGrid')


def run(n_voxels: int, update: int, frames: int, side_m: float, seed: int = 0) -> dict:
    from goal_core.categories import get_category_set
    from goal_ros import convert as cv
    from goal_ros import core
    from goal_ros.cloud_store import CloudStore
    from goal_ros.config import SegmentationNodeConfig
    cfg = SegmentationNodeConfig()
    cats = get_category_set(cfg.category_set)
    rng = np.random.default_rng(seed)

    def cloud(n):
        p = np.c_[rng.uniform(0, side_m, n), rng.uniform(0, side_m, n), rng.uniform(0, 2.5, n)]
        p[rng.random(n) < 0.5, 2] = 0.02
        return p.astype(np.float32), rng.integers(0, 255, (n, 3)).astype(np.uint8)

    store = CloudStore(0.05)
    store.replace(*cloud(n_voxels), None, 1)
    live = core.live_projection(cfg.projection, cats)
    times = {k: [] for k in STAGES + ('project (whole cloud)',)}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times[name].append(time.perf_counter() - t0)
        return out

    for i in range(frames + 1):
        pts, cols = cloud(update)
        timed('merge update', lambda: store.update(pts, cols, None, 10 + i))
        snap = timed('snapshot', store.snapshot)
        n = len(snap.points)
        labels = np.where(np.arange(n) % 7 == 0, (np.arange(n) // 7) % 21, -1)
        conf = np.ones(n, np.float32)
        geo = core.map_geometry_for(snap.points, None, cfg.map_margin_m, cfg.min_map_size_m)
        ref = timed('project (whole cloud)', lambda: core.project(
            snap.points, labels, conf, geo, cfg.projection, cats).semantic)
        smap = timed('project (live)', lambda: live.sync(snap.points, labels, conf, geo).semantic)
        smap = timed('copy', smap.copy)
        if not np.array_equal(smap.data, ref.data):
            raise AssertionError('live projection differs from the whole-cloud projection')
        timed('detection rule', lambda: core.confirm_objects(
            smap, snap.points, labels, conf, snap.sightings, cfg.detection))
        timed('semantic Image (8UC)', lambda: cv.semantic_map_to_image(smap, 'odom', None, '8UC'))
        timed('OccupancyGrid', lambda: cv.array_to_grid(cv.semantic_to_occupancy(smap),
                                                        smap.geometry, 'odom', None))
    med = {k: 1000 * float(np.median(v[1:])) for k, v in times.items()}   # first: warm-up
    med['total'] = sum(med[k] for k in STAGES)
    med['map'] = f'{geo.width}x{geo.height}'
    med['voxels'] = len(snap.points)
    return med


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--voxels', default='100000,300000', help='store sizes (comma-separated)')
    ap.add_argument('--update', type=int, default=6000, help='new voxels per frame')
    ap.add_argument('--frames', type=int, default=10)
    ap.add_argument('--side-m', type=float, default=25.0, help='side of the cloud (metres)')
    args = ap.parse_args(argv)
    rows = [run(int(v), args.update, args.frames, args.side_m) for v in args.voxels.split(',')]
    print('| stage (median ms) | ' + ' | '.join(f"{r['voxels']:,} voxels, {r['map']}"
                                                for r in rows) + ' |')
    print('|---|' + '---|' * len(rows))
    for k in STAGES + ('total', 'project (whole cloud)'):
        label = f'**{k}**' if k == 'total' else k
        print(f'| {label} | ' + ' | '.join(f'{r[k]:.1f}' for r in rows) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
