"""`goal train imagination|segmentation`: train the flow model (here) or the segmenter.

``goal train imagination --config config/models/imagination_goal.yaml`` trains (resuming
from ``<out_dir>/checkpoint.pt`` when it exists), logs ``metrics.jsonl``, checkpoints
atomically every ``train.ckpt_every`` steps and, with ``--export``, writes the EMA
weights (fp16) as a shipped-model file. Under ``torchrun`` it trains with DDP.
``goal train houses --out DIR --houses N`` builds the house cache that recipe-v2 configs
train on (``train.data: houses:DIR``; a fresh mask per sample). ``--export --best`` writes
the run's best VAL checkpoint instead of the last EMA. ``--init-from PT`` (or
``train.init_from``) starts a fresh run from trained weights (model and EMA; optimiser
and schedule fresh) and logs their VAL metrics as step 0.
The ``segmentation`` sub-parser belongs to ``goal_core.perception.cli.register_train``.
"""

from __future__ import annotations

import argparse
import logging

logger = logging.getLogger(__name__)


def register(subparsers) -> None:
    p = subparsers.add_parser('train', help='train the imagination model or the segmenter')
    sub = p.add_subparsers(dest='train_command', metavar='MODEL')
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    _register_imagination(sub)
    _register_houses(sub)
    try:
        from goal_core.perception.cli import register_train
    except ImportError:
        seg = sub.add_parser('segmentation', help='(perception is not installed)')
        seg.set_defaults(func=lambda args: (_ for _ in ()).throw(
            SystemExit('goal train segmentation: goal_core.perception.cli is not available')))
    else:
        register_train(sub)


def _register_imagination(sub) -> None:
    p = sub.add_parser('imagination', help='train the GOAL flow model (or an ablation)',
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--config', help='YAML (config/models/imagination_*.yaml)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override a config field, e.g. train.steps=500 (YAML value syntax)')
    p.add_argument('--data', help='dataset dir, poni:<dir> or synthetic:<n> (overrides config)')
    p.add_argument('--out', help='run directory (overrides train.out_dir)')
    p.add_argument('--steps', type=int, help='stop at this step (the schedule keeps train.steps)')
    p.add_argument('--init-from', metavar='PT',
                   help='a fresh run starts from these weights (EMA if the file has them; '
                        'sets train.init_from); its VAL metrics are logged as step 0')
    p.add_argument('--fresh', action='store_true',
                   help='ignore an existing checkpoint in the run directory (it is overwritten)')
    p.add_argument('--force', action='store_true',
                   help='resume even though the checkpoint was made with another config')
    p.add_argument('--export', metavar='PT', help='after training write EMA weights (fp16) here')
    p.add_argument('--export-only', action='store_true',
                   help='do not train: export the EMA weights of the run\'s checkpoint')
    p.add_argument('--name', default='', help='model name stored in the exported file')
    p.add_argument('--waypoint-threshold', type=float, default=None,
                   help='store this (val-calibrated) confidence threshold in the exported file')
    p.add_argument('--best', action='store_true',
                   help='export the run\'s best.pt (best val hit@2m) instead of the last EMA')
    p.add_argument('--n-steps', type=int, default=None,
                   help='store this default number of Euler steps in the exported file')
    p.add_argument('--samples-per-call', type=int, default=None,
                   help='store this default number of draws averaged per imagination (e.g. 8 '
                        'for the independent coupling, whose single draws are noise-driven)')
    p.add_argument('--no-progress', action='store_true')
    p.set_defaults(func=run_imagination)


def _register_houses(sub) -> None:
    p = sub.add_parser('houses', help='build (or resume) the house cache for online-mask training',
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--out', required=True, help='cache directory (rerun to resume)')
    p.add_argument('--split', default='train', choices=('train', 'val', 'test'))
    p.add_argument('--houses', type=int, default=2000)
    p.add_argument('--offset', type=int, default=0)
    p.add_argument('--houses-per-shard', type=int, default=50)
    p.add_argument('--config', help='YAML mirroring goal_core.world.config.DatasetConfig')
    p.add_argument('--no-progress', action='store_true')
    p.set_defaults(func=run_houses)


def run_houses(args) -> int:
    from goal_core.cli.common import progress
    from goal_core.imagination.houses import build_house_cache
    from goal_core.seeds import split_seeds
    cfg = None
    if args.config:
        from goal_core.config import load_config
        from goal_core.world.config import DatasetConfig
        cfg = load_config(DatasetConfig, args.config, {})
    man = build_house_cache(args.out, list(split_seeds(args.split, args.houses, args.offset)),
                            args.split, args.houses_per_shard, cfg,
                            None if args.no_progress else progress)
    print(f"{args.out}: {man['num_houses']} houses in {len(man['shards'])} shards")
    return 0


def _overrides(items):
    import yaml
    out = {}
    for item in items:
        if '=' not in item:
            raise SystemExit(f'--set expects KEY=VALUE, got {item!r}')
        k, v = item.split('=', 1)
        out[k] = yaml.safe_load(v)
    return out


def run_imagination(args) -> int:
    from pathlib import Path

    from goal_core.cli.common import progress
    from goal_core.config import ConfigError, load_config, to_dict
    from goal_core.imagination.checkpoint import CheckpointError, save_weights
    from goal_core.imagination.config import ImaginationTrainConfig
    from goal_core.imagination.data import open_training_data
    from goal_core.imagination.train import CKPT_NAME, Trainer

    over = _overrides(args.set)
    if args.data:
        over['train.data'] = args.data
    if args.out:
        over['train.out_dir'] = args.out
    if args.init_from:
        over['train.init_from'] = args.init_from
    try:
        cfg = load_config(ImaginationTrainConfig, args.config, over)
    except ConfigError as exc:
        raise SystemExit(f'goal train imagination: {exc}')
    dataset = open_training_data(cfg.train.data)
    trainer = Trainer(cfg, dataset)
    ckpt = Path(cfg.train.out_dir) / CKPT_NAME
    if ckpt.exists() and not args.fresh:
        try:
            trainer.load(ckpt, force=args.force)
        except (CheckpointError, ValueError) as exc:
            raise SystemExit(f'goal train imagination: {exc} (use --fresh to start over)')
        print(f'resumed from {ckpt} at step {trainer.step}')
    if not args.export_only:
        print(f'training {cfg.model.name} ({cfg.coupling.kind}, lambda={cfg.coupling.prior_lambda}) '
              f'on {len(dataset)} samples -> {cfg.train.out_dir}')
    if args.export_only and not args.export:
        raise SystemExit('goal train imagination: --export-only needs --export PT')
    monitor = None
    if cfg.train.val_data and not args.export_only:
        from goal_core.imagination.monitor import ValMonitor
        monitor = ValMonitor(trainer)
        if trainer.step == 0 and cfg.train.init_from:
            Path(cfg.train.out_dir).mkdir(parents=True, exist_ok=True)
            monitor(trainer)                # the starting weights' VAL row (and best.pt)
    hist = [] if args.export_only else trainer.run(
        args.steps, progress=None if args.no_progress else progress, on_checkpoint=monitor)
    if hist:
        print(f'step {trainer.step}: loss {hist[-1].loss:.5f} ({trainer.elapsed_s:.0f} s total)')
    if args.export and trainer.rank == 0:
        meta = {'name': args.name or Path(args.export).stem, 'step': trainer.step,
                'wall_time_s': round(trainer.elapsed_s, 1), 'data': cfg.train.data,
                'n_samples': len(dataset),
                'samples_seen': trainer.step * cfg.train.batch_size * trainer.world}
        weights = trainer.ema.model.state_dict()
        if args.best:                       # the checkpoint with the best val hit@2m
            from goal_core.imagination.checkpoint import extract_state_dict, read_checkpoint
            from goal_core.imagination.monitor import BEST_NAME
            best = Path(cfg.train.out_dir) / BEST_NAME
            w = extract_state_dict(read_checkpoint(best), best)
            weights = w.state_dict
            meta.update({k: w.meta[k] for k in ('step', 'samples_seen', 'val') if k in w.meta})
        if args.waypoint_threshold is not None:
            meta['waypoint_threshold'] = args.waypoint_threshold
        if args.n_steps is not None:
            meta['n_steps'] = args.n_steps
        if args.samples_per_call is not None:
            if args.samples_per_call < 1:
                raise SystemExit('--samples-per-call must be >= 1')
            meta['samples_per_call'] = args.samples_per_call
        save_weights(args.export, weights, to_dict(cfg), meta)
        print(f'wrote {args.export}')
    return 0
