"""Resident memory of a real segmentation_node, in process, fed a growing synthetic cloud.

Where ``segmentation_memory.py`` counts the bytes the node's arrays hold, this one reads what
the process keeps resident (RSS, anonymous and shared memory from ``/proc``, read by
``ros_pipeline.proc_sample``) while a ``SegmentationNode`` with its default parameters (the
shipped UNet; passes run in the callback, ``segment_async`` false, so the run is repeatable)
takes ``--updates`` update clouds of ``--per-update`` new voxels each (random colours, a
20 x 20 x 2 m block filled row by row) and builds a map after each. The gap between RSS growth and the arrays' growth is
memory the allocator kept after it was freed. Prints a table every ``--every`` updates; no DDS
traffic leaves the process (nothing subscribes).

    .venv/bin/python benchmarks/segmentation_rss.py --updates 400 --every 50
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from ros_pipeline import proc_sample  # noqa: E402 -- benchmarks/ sibling


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--updates', type=int, default=400)
    ap.add_argument('--per-update', type=int, default=1000, help='new voxels per update')
    ap.add_argument('--every', type=int, default=50, help='a table row every N updates')
    ap.add_argument('--threads', type=int, default=1)
    args = ap.parse_args(argv)
    os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    import torch
    from builtin_interfaces.msg import Time
    from rclpy.parameter import Parameter

    from goal_ros.convert.pointcloud import arrays_to_cloud
    from goal_ros.nodes.segmentation_node import SegmentationNode

    from goal_core.threads import limit_threads
    limit_threads(args.threads)
    rclpy.init()
    node = SegmentationNode(parameter_overrides=[Parameter('segment_async', value=False),
                                                 Parameter('torch_threads', value=args.threads)])
    rng = np.random.default_rng(0)
    n = args.per_update
    rows = []
    print('| updates | voxels | RSS (MiB) | anonymous | shared | CPU s |')
    print('|---:|---:|---:|---:|---:|---:|')
    cpu0 = proc_sample(os.getpid())[0]
    try:
        for k in range(args.updates):
            ijk = np.stack(np.unravel_index(np.arange(k * n, (k + 1) * n), (400, 400, 40)), 1)
            pts = (ijk * 0.05 + 0.025).astype(np.float32)
            cols = rng.integers(0, 255, (n, 3), dtype=np.uint8)
            node.on_update(arrays_to_cloud(pts, 'odom', Time(sec=k + 1), colors=cols))
            node.next_publish_t = 0.0
            node._publish_pending()
            if (k + 1) % args.every == 0:
                cpu, rss, anon, _, shared = proc_sample(os.getpid())
                rows.append(((k + 1) * n, rss, anon))
                print(f'| {k + 1} | {(k + 1) * n} | {rss:.1f} | {anon:.1f} | {shared:.1f} | '
                      f'{cpu - cpu0:.1f} |', flush=True)
    finally:
        node.destroy_node()
        rclpy.shutdown()
    if len(rows) >= 2:          # from the second row on (the first holds the warm-up) if it can
        (v0, rss0, anon0), (v1, rss1, anon1) = rows[1 if len(rows) > 2 else 0], rows[-1]
        print(f'\nRSS per added voxel between {v0} and {v1} voxels: '
              f'{(rss1 - rss0) * 2 ** 20 / (v1 - v0):.0f} B '
              f'(anonymous {(anon1 - anon0) * 2 ** 20 / (v1 - v0):.0f} B)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
