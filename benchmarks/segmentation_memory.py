"""Memory segmentation_node holds per voxel, by structure, on a synthetic growing cloud.

Feeds a store (``CloudStore``) updates of ``--update`` voxels (half new, half seen again),
tells the node's ``RowSegmenter`` (labels per store row) and keeps its ``RowLabels`` copy,
the live projection and the detection rule up to date as the node does, until the cloud
holds the largest of ``--voxels``. The same points also go to an ``IncrementalSegmenter``
(``observe`` only: no network), what the node used until session 21: a voxel hash map of
its own beside the store, for comparison (its arrays are subtracted from "traced in all").
At each mark it prints the bytes the numpy arrays of each structure hold (their allocated
capacity, doubling buffers included; the resident share is smaller where a buffer's tail
was never written) and what ``tracemalloc`` traces in all.
The "per added voxel" row divides the growth between the first two marks by the voxels
added (the pipeline benchmark's "growth after warm-up" window on its walk is ~165k -> 265k).

    .venv/bin/python benchmarks/segmentation_memory.py --voxels 165000,265000
"""

from __future__ import annotations

import argparse
import sys
import tracemalloc
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from map_build import synthetic_cloud, synthetic_labels  # noqa: E402 -- benchmarks/ sibling


def array_bytes(obj, depth: int = 2) -> int:
    """Bytes of the numpy arrays an object holds in its attributes (``depth`` levels)."""
    total = 0
    for value in vars(obj).values():
        if isinstance(value, np.ndarray):
            total += value.nbytes
        elif depth > 1 and hasattr(value, '__dict__') and not isinstance(value, type):
            total += array_bytes(value, depth - 1)
    return total


def run(marks, update: int, side_m: float, seed: int = 0):
    from goal_core.categories import get_category_set
    from goal_core.perception.incremental import IncrementalSegmenter
    from goal_ros import convert as cv
    from goal_ros import core
    from goal_core.perception.incremental import RowSegmenter
    from goal_ros.cloud_store import CloudStore, RowLabels
    from goal_ros.config import SegmentationNodeConfig
    cfg = SegmentationNodeConfig()
    cats = get_category_set(cfg.category_set)
    rng = np.random.default_rng(seed)

    cloud = partial(synthetic_cloud, rng, width_m=side_m, depth_m=1.15 * side_m)
    tracemalloc.start()
    old = IncrementalSegmenter(None, cfg.incremental)
    store = CloudStore(0.05)
    segmenter, row_labels = RowSegmenter(None, cfg.incremental), RowLabels()
    live = core.live_projection(cfg.projection, cats, cv.OCCUPANCY_CODES,   # as the node:
                                dense_categories=False)                    # no dense map
    det = core.live_detections(cats, cfg.detection)
    labels, conf = np.zeros(0, np.int64), np.zeros(0, np.float32)
    geo, rows = None, []
    frame = 0
    for mark in sorted(marks):
        while len(store) < mark:
            m = len(store)
            pts, cols = cloud(update // 2 if m else update)
            if m:
                seen = store.points[rng.integers(0, m, update // 2)]
                pts, cols = np.r_[pts, seen], np.r_[cols, cloud(len(seen))[1]]
            segmenter.observe(store.update(pts, cols, None, 10 + frame).n_rows)
            old.observe(pts, cols)
            row_labels.get(segmenter, len(store))
            frame += 1
            new_labels, new_conf = synthetic_labels(rng, len(store) - m)
            labels, conf = np.r_[labels, new_labels], np.r_[conf, new_conf]
            if geo is None or frame % 50 == 0:
                geo = core.map_geometry_for(store.points, None, cfg.map_margin_m,
                                            cfg.min_map_size_m)
            live.update(store.points, labels, conf, geo)
            det.sync(store.points, labels, conf, store.sightings, geo)
        traced = tracemalloc.get_traced_memory()[0] - array_bytes(old.voxels, 3)
        rows.append({'voxels': len(store), 'store': array_bytes(store),
                     'segmenter': array_bytes(segmenter) + array_bytes(row_labels),
                     'old': array_bytes(old.voxels, 3),
                     'projection': array_bytes(live), 'detections': array_bytes(det),
                     'traced': traced, 'map': f'{geo.width}x{geo.height}'})
    tracemalloc.stop()
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--voxels', default='165000,265000', help='comma-separated marks')
    ap.add_argument('--update', type=int, default=6000, help='voxels per update message')
    ap.add_argument('--side', type=float, default=30.0, help='side of the area (m)')
    args = ap.parse_args(argv)
    marks = [int(v) for v in args.voxels.split(',')]
    rows = run(marks, args.update, args.side)
    keys = ('store', 'segmenter', 'projection', 'detections', 'traced', 'old')
    print('| voxels | map | store | row segmenter + row labels | live projection '
          '| live detections | traced in all | before: segmenter voxel map |')
    print('|---:|---|---:|---:|---:|---:|---:|---:|')
    for r in rows:
        cells = ' | '.join(f"{r[k] / 2 ** 20:.1f} MiB ({r[k] / r['voxels']:.0f} B)" for k in keys)
        print(f"| {r['voxels']:,} | {r['map']} | {cells} |")
    if len(rows) > 1:
        a, b = rows[0], rows[1]
        dv = max(b['voxels'] - a['voxels'], 1)
        cells = ' | '.join(f'{(b[k] - a[k]) / dv:.0f} B' for k in keys)
        print(f'| per added voxel ({a["voxels"]:,} -> {b["voxels"]:,}) | | {cells} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
