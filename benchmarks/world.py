"""World throughput: houses/s (with maps), dataset samples/s, rendered frames/s.

Houses come from the TEST seed range (nothing is tuned on them). Prints a markdown table;
numbers are wall-clock on the machine it runs on (say which, and whether it is shared).

    .venv/bin/python benchmarks/world.py --houses 20 --frames 10
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from goal_core.seeds import split_seeds  # noqa: E402
from goal_core.world.house import generate_house  # noqa: E402
from goal_core.world.maps import full_semantic_map  # noqa: E402
from goal_core.world.masks import path_mask  # noqa: E402


def _timed(fn, n):
    t = time.perf_counter()
    out = [fn(i) for i in range(n)]
    return (time.perf_counter() - t) / max(n, 1), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--houses', type=int, default=20)
    ap.add_argument('--samples', type=int, default=4, help='masks per house and kind')
    ap.add_argument('--frames', type=int, default=10)
    args = ap.parse_args(argv)
    seeds = list(split_seeds('test', args.houses))
    rows = []

    t_gen, scenes = _timed(lambda i: generate_house(seeds[i]), len(seeds))
    t_map, gts = _timed(lambda i: full_semantic_map(scenes[i]), len(seeds))
    rows.append(('house generation', f'{1 / t_gen:.1f} houses/s', f'{1000 * t_gen:.0f} ms'))
    rows.append(('full semantic map (5 cm)', f'{1 / t_map:.1f} maps/s', f'{1000 * t_map:.0f} ms'))
    rows.append(('house + map', f'{1 / (t_gen + t_map):.1f} houses/s',
                 f'{1000 * (t_gen + t_map):.0f} ms'))
    for kind in ('square', 'egocentric'):
        n = len(gts) * args.samples
        t, _ = _timed(lambda i: path_mask(gts[i % len(gts)], kind, np.random.default_rng(i)), n)
        rows.append((f'{kind} mask (path + mask)', f'{1 / t:.1f} samples/s', f'{1000 * t:.0f} ms'))

    from goal_core.world.dataset import build_dataset
    with tempfile.TemporaryDirectory() as tmp:
        k = min(len(seeds), 8)
        t0 = time.perf_counter()
        m = build_dataset(tmp, list(split_seeds('train', k)), samples_per_house=args.samples,
                          mask_kinds=('square', 'egocentric'), workers=1, split='train')
        dt = time.perf_counter() - t0
        rows.append((f'goal dataset build (1 worker, {k} houses, both masks)',
                     f'{m["num_samples"] / dt:.1f} samples/s', f'{k / dt:.2f} houses/s'))

    try:
        from goal_core.geometry import Pose2D
        from goal_core.world.render import Renderer
        from goal_core.cli.world import default_view_pose
        r = Renderer(scenes[0])
        base = default_view_pose(scenes[0])
        poses = [Pose2D(base.x, base.y, base.yaw + 0.3 * i) for i in range(args.frames)]
        r.render_base(poses[0])
        t, _ = _timed(lambda i: r.render_base(poses[i]), args.frames)
        rows.append(('render 640x480 RGB-D + labels (world-B Renderer)', f'{1 / t:.1f} frames/s',
                     f'{1000 * t:.0f} ms'))
    except ImportError as exc:
        rows.append(('render', f'renderer unavailable: {exc}', ''))

    print(f'World throughput, {len(seeds)} test-split houses, {platform.processor() or "CPU"} '
          f'({platform.machine()}), single process\n')
    print('| stage | throughput | per item |')
    print('|---|---|---|')
    for name, a, b in rows:
        print(f'| {name} | {a} | {b} |')
    n_obj = np.mean([len(s.objects) for s in scenes])
    n_rooms = np.mean([len(s.rooms) for s in scenes])
    cells = np.mean([g.geometry.height * g.geometry.width for g in gts])
    print(f'\nmean per house: {n_rooms:.1f} rooms, {n_obj:.0f} objects, {cells / 1e3:.0f}k cells')
    return 0


if __name__ == '__main__':
    sys.exit(main())
