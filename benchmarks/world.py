"""World throughput (houses/s with maps, dataset samples/s, frames/s) and house statistics.

Throughput houses come from the TEST seed range (nothing is tuned on them); ``--stats N``
adds the floor-plan distributions over the first N VAL seeds (footprint, navigable area,
rooms, doors, corridors, objects per category) next to the MP3D figures, and the
generation + map rate over them. ``--png`` draws a few of those houses, one per shape.
Prints markdown tables; numbers are wall-clock on the machine it runs on, with its load.

    .venv/bin/python benchmarks/world.py --houses 20 --frames 10
    .venv/bin/python benchmarks/world.py --no-throughput --stats 200 --png docs/world_houses.png
"""

from __future__ import annotations

import argparse
import os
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
from goal_core.world.stats import house_stats  # noqa: E402

# MP3D reference figures (sources in docs/world.md).
MP3D = {'rooms': '~23 per building (2,056 rooms / 90; HM3DSem table 1), multi-floor',
        'navigable_m2': '~340-890 per building (HM3D: 112.5k m^2 over 1,000 scenes, '
                        '"1.4-3.7x larger than MP3D"), multi-floor',
        'objects': '~565 per building, all annotated categories (50,851 / 90; HM3DSem table 1)'}


def _timed(fn, n):
    t = time.perf_counter()
    out = [fn(i) for i in range(n)]
    return (time.perf_counter() - t) / max(n, 1), out


def _load() -> str:
    try:
        return '/'.join(f'{v:.1f}' for v in os.getloadavg())
    except OSError:
        return 'n/a'


def _dist_row(name, values, mp3d='', fmt='{:.0f}'):
    v = np.asarray(values, dtype=float)
    q = np.percentile(v, [0, 10, 50, 90, 100])
    cells = [fmt.format(x) for x in (q[0], q[1], q[2], v.mean(), q[3], q[4])]
    return f'| {name} | ' + ' | '.join(cells) + f' | {mp3d} |'


def stats_tables(n: int, split: str = 'val', png: str = '') -> None:
    """Print the distribution tables over the first ``n`` seeds of ``split``."""
    import time as _time
    seeds = list(split_seeds(split, n))
    load0 = _load()
    t0 = _time.perf_counter()
    stats, examples = [], {}
    for seed in seeds:
        scene = generate_house(seed)
        gt = full_semantic_map(scene)
        st = house_stats(scene, gt)
        stats.append(st)
        if png and st.shape not in examples and len(examples) < 6:
            examples[st.shape] = (seed, scene, gt)
    dt = _time.perf_counter() - t0
    print(f'House statistics over {n} {split} seeds ({seeds[0]}..{seeds[-1]}), generator '
          f'version {stats and generate_house(seeds[0]).metadata["version"]}; generation + '
          f'ground-truth map: {n / dt:.2f} houses/s ({1000 * dt / n:.0f} ms/house, one '
          f'process, load average {load0} before, {_load()} after, '
          f'{os.cpu_count()} cores).\n')
    print('| per house | min | p10 | median | mean | p90 | max | MP3D |')
    print('|---|---|---|---|---|---|---|---|')
    col = lambda k: [getattr(s, k) for s in stats]  # noqa: E731
    print(_dist_row('footprint (m^2, inside rooms)', col('footprint_m2')))
    print(_dist_row('bounding box (m^2)', col('bbox_m2')))
    print(_dist_row('footprint / bounding box', [s.footprint_m2 / s.bbox_m2 for s in stats],
                    fmt='{:.2f}'))
    print(_dist_row('navigable (m^2, 0.18 m radius)', col('navigable_m2'), MP3D['navigable_m2']))
    print(_dist_row('rooms (corridors included)', col('rooms'), MP3D['rooms']))
    print(_dist_row('corridors', col('corridors')))
    print(_dist_row('corridor length (m, summed)', col('corridor_length_m'), fmt='{:.1f}'))
    print(_dist_row('dead-end corridor ends', col('dead_end_corridors')))
    print(_dist_row('rooms reached only through another room', col('rooms_behind_others')))
    print(_dist_row('doors and openings', col('doors')))
    print(_dist_row('objects', col('objects'), MP3D['objects']))
    shapes = {}
    for s_ in stats:
        shapes[s_.shape] = shapes.get(s_.shape, 0) + 1
    print('\nshapes: ' + ', '.join(f'{k} {100 * v / n:.0f}%' for k, v in
                                   sorted(shapes.items(), key=lambda kv: -kv[1])))
    from goal_core.categories import MP3D21
    print('\n| category | houses with it | instances per house (mean) | median |')
    print('|---|---|---|---|')
    for c in MP3D21:
        v = np.array([s_.per_category.get(c, 0) for s_ in stats])
        print(f'| {c} | {100 * np.mean(v > 0):.0f}% | {v.mean():.2f} | {np.median(v):.0f} |')
    if png:
        from goal_core.world.viz import save_houses_png
        panels = [(f'{seed} ({shape}): {house_stats(sc).footprint_m2:.0f} m^2, '
                   f'{len(sc.rooms)} rooms', sc, gt) for shape, (seed, sc, gt) in examples.items()]
        save_houses_png(panels, png, ncols=3)
        print(f'\nwrote {png}')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--houses', type=int, default=20)
    ap.add_argument('--samples', type=int, default=4, help='masks per house and kind')
    ap.add_argument('--frames', type=int, default=10)
    ap.add_argument('--stats', type=int, default=0, help='distribution tables over N val seeds')
    ap.add_argument('--png', default='', help='with --stats: example houses, one per shape')
    ap.add_argument('--no-throughput', action='store_true')
    args = ap.parse_args(argv)
    if args.stats:
        stats_tables(args.stats, 'val', args.png)
        if args.no_throughput:
            return 0
        print()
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
          f'({platform.machine()}), single process, load average {_load()}\n')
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
