"""``goal dataset build|info``: partial/full map pairs for training the imagination model.

Examples::

    goal dataset build --out data/pairs_train --split train --houses 200
    goal dataset build --out data/pairs_val --split val --houses 50 --mask-kinds square egocentric
    goal dataset info data/pairs_train
"""

from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser('dataset', help='build or inspect map-pair training datasets')
    sub = p.add_subparsers(dest='dataset_cmd', required=True)

    b = sub.add_parser('build', help='generate houses and partial/full map pairs (resumable)')
    b.add_argument('--out', required=True, help='output directory (rerun the same command to resume)')
    b.add_argument('--split', default='train', choices=('train', 'val', 'test'),
                   help="seed range to draw houses from (default: train; see goal_core.seeds)")
    b.add_argument('--houses', type=int, default=200, help='number of houses (seeds)')
    b.add_argument('--offset', type=int, default=0, help='skip this many seeds of the split')
    b.add_argument('--samples-per-house', type=int, default=None,
                   help='partial maps per house and mask kind (default 4)')
    b.add_argument('--mask-kinds', nargs='+', default=None, choices=('square', 'egocentric'),
                   help='visibility masks to simulate (default: square)')
    b.add_argument('--houses-per-shard', type=int, default=None,
                   help='seeds per shard file (default 16, or the --config value)')
    b.add_argument('--workers', type=int, default=1, help='processes (2 cores are shared: keep it low)')
    b.add_argument('--config', default=None, help='YAML mirroring goal_core.world.config.DatasetConfig')
    b.add_argument('--no-progress', action='store_true', help='no progress bar')
    b.set_defaults(func=_build)

    i = sub.add_parser('info', help='summarise a built dataset')
    i.add_argument('path')
    i.add_argument('--png', default=None, help='also write a picture of sample --index here')
    i.add_argument('--index', type=int, default=0)
    i.set_defaults(func=_info)


def _build(args: argparse.Namespace) -> int:
    from goal_core.cli.common import progress
    from goal_core.config import load_config
    from goal_core.seeds import split_seeds
    from goal_core.world.config import DatasetConfig
    from goal_core.world.dataset import build_dataset

    over = {} if args.houses_per_shard is None else {'houses_per_shard': args.houses_per_shard}
    cfg = load_config(DatasetConfig, args.config, over)
    seeds = split_seeds(args.split, args.houses, args.offset)
    manifest = build_dataset(args.out, seeds, args.samples_per_house, args.mask_kinds,
                             args.workers, cfg, split=args.split,
                             progress=None if args.no_progress else
                             (lambda total, initial: progress(total=total, initial=initial,
                                                              desc='houses')))
    print(f"{args.out}: {manifest['num_samples']} samples from {manifest['num_houses']} houses "
          f"(seeds {seeds.start}..{seeds.stop - 1}, split {args.split}) in "
          f"{len(manifest['shards'])} shards; complete={manifest['complete']}")
    return 0


def _info(args: argparse.Namespace) -> int:
    import collections
    from pathlib import Path

    import numpy as np

    from goal_core.world.dataset import open_dataset

    ds = open_dataset(args.path, allow_incomplete=True)
    m = ds.manifest
    size = sum(p.stat().st_size for p in Path(args.path).glob('shard_*.npz'))
    kinds = collections.Counter(x['mask_kind'] for x in ds.sample_records())
    print(f"path:      {args.path}")
    print(f"format:    {m['format']} v{m['version']}, category set {m['category_set']} "
          f"({len(m['channels'])} channels)")
    print(f"split:     {m['split']}, seeds {m['seeds']['first']}..{m['seeds']['last']} "
          f"({m['seeds']['count']})")
    print(f"samples:   {len(ds)} from {m.get('num_houses', 0)} houses; "
          f"mask kinds {dict(kinds)}")
    print(f"shards:    {len(m['shards'])} ({size / 1e6:.1f} MB); complete={m['complete']}")
    if len(ds):
        pair = ds[min(args.index, len(ds) - 1)]
        known = pair.mask.mean()
        print(f"sample {args.index}: seed {pair.seed}, {pair.mask_kind}, map "
              f"{pair.geometry.height}x{pair.geometry.width}, {100 * known:.1f}% revealed, "
              f"{int(np.count_nonzero(pair.full[2:].any(axis=(1, 2))))} categories present")
        if args.png:
            from goal_core.maps import SemanticMap
            from goal_core.world.viz import save_semantic_png
            sem = SemanticMap(pair.full.astype(np.float32), pair.geometry, ds.categories)
            save_semantic_png(sem, args.png, title=f'seed {pair.seed} {pair.mask_kind}',
                              overlay=pair.mask)
            print(f'wrote {args.png}')
    return 0
