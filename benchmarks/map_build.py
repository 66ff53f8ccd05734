"""Per-stage cost of segmentation_node's map build, in process, on a synthetic voxel cloud.

A store of N voxels (half on the floor, one in seven labelled with an object category)
receives one update per frame (M voxels: half new, half seen again) and a relabelling of R
stored rows (what a segmentation pass does); after each, the map is built as
segmentation_node builds it: merge the update (``CloudStore``), project (``LiveProjection``)
and apply the detection rule (``LiveDetections``) on the rows the store wrote and the
relabelled ones only, then the messages (object cells, the OccupancyGrid kept with the map).
For reference the same steps are timed comparing every row (the node before session 19), the
grid built from the whole map, and the projection and rule from scratch
(``project_to_map``, ``detect_voxel_cells``); every variant is checked equal. Prints the
median per stage (ms) over the frames.

    .venv/bin/python benchmarks/map_build.py --voxels 100000,300000,600000
"""

from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

STAGES = ('merge update', 'project (changed rows)', 'detection rule (changed rows)',
          'object cells message', 'OccupancyGrid message')
REFERENCE = ('OccupancyGrid (from the map)', 'project (compare every row)', 'detection rule (read every row)',
             'project (from scratch)', 'detection rule (from scratch)')


def synthetic_cloud(rng, n: int, width_m: float, depth_m: float):
    """(N,3) float32 points (m) in a width x depth x 2.5 m box, half of them on the floor
    (z = 0.02), and (N,3) uint8 random colours."""
    p = np.c_[rng.uniform(0, width_m, n), rng.uniform(0, depth_m, n), rng.uniform(0, 2.5, n)]
    p[rng.random(n) < 0.5, 2] = 0.02
    return p.astype(np.float32), rng.integers(0, 255, (n, 3)).astype(np.uint8)


def synthetic_labels(rng, n: int):
    """(N,) int64 labels, one in seven an object category (0-20), the rest the three
    structural classes (21-23), and (N,) float32 confidences in [0.5, 1)."""
    lab = np.where(rng.random(n) < 1 / 7, rng.integers(0, 21, n), 21 + rng.integers(0, 3, n))
    return lab.astype(np.int64), rng.uniform(0.5, 1.0, n).astype(np.float32)


def run(n_voxels: int, update: int, relabel: int, frames: int, side_m: float,
        seed: int = 0) -> dict:
    from goal_core.agent.detection import LiveDetections, detect_voxel_cells
    from goal_core.categories import get_category_set
    from goal_core.perception.projection import category_index
    from goal_ros import convert as cv
    from goal_ros import core
    from goal_ros.cloud_store import CloudStore
    from goal_ros.config import SegmentationNodeConfig
    cfg = SegmentationNodeConfig()
    cats = get_category_set(cfg.category_set)
    rng = np.random.default_rng(seed)

    cloud = partial(synthetic_cloud, rng, width_m=side_m, depth_m=side_m)
    random_labels = partial(synthetic_labels, rng)
    store = CloudStore(0.05)
    store.replace(*cloud(n_voxels), None, 1)
    labels, conf = random_labels(len(store))
    live = core.live_projection(cfg.projection, cats, cv.OCCUPANCY_CODES,   # the node's:
                                dense_categories=False)                    # no dense map
    live_all = core.live_projection(cfg.projection, cats)
    det = core.live_detections(cats, cfg.detection)
    det_all = LiveDetections(len(cats), cfg.detection,
                             category_of=partial(category_index, categories=cats))
    geo = core.map_geometry_for(store.points, None, cfg.map_margin_m, cfg.min_map_size_m)
    version = None
    times = {k: [] for k in STAGES + REFERENCE}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        times[name].append(time.perf_counter() - t0)
        return out

    for i in range(frames + 1):
        m = len(store)
        seen = store.points[rng.integers(0, m, update // 2)]
        pts, cols = cloud(update - len(seen))
        pts, cols = np.r_[pts, seen], np.r_[cols, cloud(len(seen))[1]]
        timed('merge update', lambda: store.update(pts, cols, None, 10 + i))
        n = len(store)
        new_l, new_c = random_labels(n - m)
        labels, conf = np.r_[labels, new_l], np.r_[conf, new_c]
        moved = rng.choice(m, relabel, replace=False)
        labels[moved], conf[moved] = random_labels(relabel)
        rows = None
        if version is not None:
            rows = np.concatenate([store.rows_written_since(version), moved, np.arange(m, n)])
        version = store.version
        points, sightings = store.points, store.sightings
        timed('project (changed rows)',
              lambda: live.update(points, labels, conf, geo, rows=rows))
        found = timed('detection rule (changed rows)',
                      lambda: det.sync(points, labels, conf, sightings, geo, rows=rows))
        flat, values = core.confirmed_cells(live, found)
        timed('object cells message', lambda: cv.object_cells_to_cloud(geo, flat, values,
                                                                       'odom', None))
        grid = timed('OccupancyGrid message', lambda: cv.array_to_grid(
            live.occupancy, geo, 'odom', None))
        every = timed('project (compare every row)',
                      lambda: live_all.sync(points, labels, conf, geo).semantic)
        timed('OccupancyGrid (from the map)', lambda: cv.array_to_grid(
            cv.semantic_to_occupancy(every), geo, 'odom', None))
        smap = live.semantic_map()              # built on demand, for the check below
        found_all = timed('detection rule (read every row)',
                          lambda: det_all.sync(points, labels, conf, sightings, geo))
        ref = timed('project (from scratch)', lambda: core.project(
            points, labels, conf, geo, cfg.projection, cats).semantic)
        ref_found = timed('detection rule (from scratch)', lambda: detect_voxel_cells(
            points, category_index(labels, cats), conf, sightings, geo, len(cats),
            cfg.detection))
        if not (np.array_equal(smap.data, ref.data) and np.array_equal(every.data, ref.data)
                and np.array_equal(cv.grid_to_arrays(grid).values, cv.semantic_to_occupancy(ref))):
            raise AssertionError('a live projection differs from the whole-cloud projection')
        for got in (found, found_all):
            if not (np.array_equal(got.cells, ref_found.cells)
                    and np.array_equal(got.candidates, ref_found.candidates)):
                raise AssertionError('live detections differ from the whole-cloud rule')
    med = {k: 1000 * float(np.median(v[1:])) for k, v in times.items()}   # first: warm-up
    med['total'] = sum(med[k] for k in STAGES)
    med['map'] = f'{geo.width}x{geo.height}'
    med['voxels'] = len(store)
    return med


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--voxels', default='100000,300000', help='store sizes (comma-separated)')
    ap.add_argument('--update', type=int, default=6000, help='voxels per frame (half new)')
    ap.add_argument('--relabel', type=int, default=2000, help='rows relabelled per frame')
    ap.add_argument('--frames', type=int, default=10)
    ap.add_argument('--side-m', type=float, default=25.0, help='side of the cloud (metres)')
    args = ap.parse_args(argv)
    rows = [run(int(v), args.update, args.relabel, args.frames, args.side_m)
            for v in args.voxels.split(',')]
    print('| stage (median ms) | ' + ' | '.join(f"{r['voxels']:,} voxels, {r['map']}"
                                                for r in rows) + ' |')
    print('|---|' + '---|' * len(rows))
    for k in STAGES + ('total',) + REFERENCE:
        label = f'**{k}**' if k == 'total' else k
        print(f'| {label} | ' + ' | '.join(f'{r[k]:.1f}' for r in rows) + ' |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
