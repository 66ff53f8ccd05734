"""``goal train segmentation``: render labelled clouds (resumable), train, export, write a card.

Registered by ``goal_core.cli.train`` through ``register_train(train_subparsers)``. Torch is
imported only inside the command. Being library code (outside ``goal_core/cli``), it reports
through logging (WARNING level, so it shows with the default CLI log level), never print.
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path
from typing import Optional

from goal_core.world.shapes import OBJECT_STYLES

logger = logging.getLogger(__name__)


def register_train(sub) -> None:
    p = sub.add_parser('segmentation', help='train the sparse-UNet point-cloud segmenter',
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument('--data-dir', default='data/segmentation', help='labelled cloud shards')
    p.add_argument('--train-houses', type=int, default=30, help="houses from the 'train' seeds")
    p.add_argument('--val-houses', type=int, default=4, help="houses from the 'val' seeds")
    p.add_argument('--first-house', type=int, default=0,
                   help="index of the first 'train' house: with --build-only, builds of disjoint "
                        'seed ranges into one --data-dir run side by side (one process or host '
                        'each); the training call (first house 0) then finds every shard built')
    p.add_argument('--steps-per-trajectory', type=int, default=60)
    p.add_argument('--trajectories', type=int, default=3, help='trajectories (clouds) per train house')
    p.add_argument('--image-size', default='160x120', help='rendered WxH of the training frames')
    p.add_argument('--pixel-stride', type=int, default=1, help='mapping pixel stride of the data')
    p.add_argument('--object-style', default='box', choices=OBJECT_STYLES,
                   help="how the houses' objects are drawn (HouseConfig.object_style; "
                        "'parts': six categories in parts inside their boxes)")
    p.add_argument('--work-dir', default='runs/segmentation', help='last.pt + metrics.jsonl')
    p.add_argument('--out', default='models/segmentation_spunet16.pt', help='exported weights')
    p.add_argument('--steps', type=int, default=1500)
    p.add_argument('--batch-size', type=int, default=2)
    p.add_argument('--crop-points', type=int, default=30_000)
    p.add_argument('--base-channels', type=int, default=16)
    p.add_argument('--blocks-per-level', default=None,
                   help='residual blocks per encoder level, e.g. 1,1,4,4 (default: '
                        'UNetConfig.blocks_per_level); with '
                        '--init, more than the file has grows it (new blocks start as identities)')
    p.add_argument('--features', default='xyz,rgb',
                   help='per-voxel inputs, comma separated (xyz, rgb, normal, height)')
    p.add_argument('--object-crop-fraction', type=float, default=0.5,
                   help='share of training crops centred on an object voxel')
    p.add_argument('--crop-class-power', type=float, default=0.0,
                   help="how that voxel's category is drawn: ~ count^(1 - power) "
                        '(0 = uniform over object voxels, 1 = uniform over categories)')
    p.add_argument('--class-weight-power', type=float, default=0.5,
                   help='CE class weights ~ frequency^-power (0 = unweighted)')
    p.add_argument('--eval-checkpoint', default=None,
                   help='only score these weights on the val clouds (per-class IoU) and exit')
    p.add_argument('--lr', type=float, default=0.05)
    p.add_argument('--eval-every', type=int, default=300)
    p.add_argument('--checkpoint-every', type=int, default=25)
    p.add_argument('--threads', type=int, default=1, help='torch CPU threads')
    p.add_argument('--max-minutes', type=float, default=None,
                   help='stop (resumably) after this much training time')
    p.add_argument('--init', default=None,
                   help='start from these weights (a fresh run only; ignored when resuming)')
    p.add_argument('--build-only', action='store_true', help='only render the clouds')
    p.add_argument('--force', action='store_true',
                   help='resume even though last.pt was made with another config')
    p.set_defaults(func=run_train)


def _blocks(text: Optional[str]) -> dict:
    """{'blocks_per_level': (ints)} from '1,1,4,4'; {} (the UNetConfig default) for None."""
    if text is None:
        return {}
    try:
        return {'blocks_per_level': tuple(int(x) for x in text.split(','))}
    except ValueError:
        raise SystemExit(f'goal train segmentation: --blocks-per-level {text!r}: comma-separated '
                         'integers, e.g. 1,1,2,2') from None


def _saved_miou(path: Path) -> float:
    """Validation mIoU stored in an exported checkpoint, -inf when there is none."""
    if not path.exists():
        return float('-inf')
    from goal_core.perception.segmenter import load_checkpoint
    value = load_checkpoint(path)['meta'].get('val_object_miou')
    return float(value) if value is not None else float('-inf')


def _eval_only(path: Path, val) -> int:
    import json
    from goal_core.perception.seg_train import per_class_report
    from goal_core.perception.segmenter import Segmenter
    rep = per_class_report(Segmenter.from_checkpoint(path).model, val)
    logger.warning('%s on %d val clouds: object mIoU %.4f, mIoU %.4f\n%s', path, len(val),
                   rep['object_miou'], rep['miou'], json.dumps(rep['iou']))
    return 0


def _image_size(text: str):
    try:
        w, h = (int(v) for v in text.lower().split('x'))
    except ValueError:
        raise SystemExit(f'--image-size must look like 160x120, got {text!r}') from None
    if w < 16 or h < 16:
        raise SystemExit(f'--image-size too small: {text}')
    return w, h


def run_train(args) -> int:
    from goal_core.cli.common import progress
    from goal_core.perception.config import MappingConfig, SegDataConfig, SegTrainConfig, UNetConfig
    from goal_core.perception.model_card import write_model_card
    from goal_core.perception.seg_data import build_rendered_clouds, load_cloud
    from goal_core.perception.seg_train import SegTrainer
    from goal_core.threads import limit_threads

    limit_threads(args.threads)
    data = Path(args.data_dir)
    width, height = _image_size(args.image_size)
    common = dict(steps_per_trajectory=args.steps_per_trajectory, image_width=width,
                  image_height=height, object_style=args.object_style)
    splits = {'val': SegDataConfig('val', args.val_houses, **common),
              'train': SegDataConfig('train', args.train_houses, seed_offset=args.first_house,
                                     trajectories_per_house=args.trajectories, **common)}
    if args.first_house < 0:
        raise SystemExit(f'--first-house must be >= 0, got {args.first_house}')
    if args.first_house and not args.build_only:
        raise SystemExit('--first-house is for sharded --build-only runs; train with the '
                         'whole range (--train-houses FIRST+N from house 0)')
    mapping = MappingConfig(pixel_stride=args.pixel_stride)
    shards = {}
    for name, cfg in splits.items():   # val first: --eval-checkpoint needs only val
        if name == 'train' and args.eval_checkpoint:
            break
        if name == 'val' and args.first_house:
            continue                   # a later shard of a sharded build: train houses only
        try:
            shards[name] = build_rendered_clouds(data / name, cfg, mapping, progress)
        except ValueError as exc:        # a folder of another object style
            raise SystemExit(str(exc)) from None
    if args.build_only:
        logger.warning('built %d clouds under %s', sum(map(len, shards.values())), data)
        return 0
    val = [load_cloud(p) for p in shards['val']]
    if args.eval_checkpoint:
        return _eval_only(Path(args.eval_checkpoint), val)
    train = [load_cloud(p) for p in shards['train']]
    cfg = SegTrainConfig(steps=args.steps, batch_size=args.batch_size, lr=args.lr,
                         crop_points=args.crop_points, eval_every=args.eval_every,
                         checkpoint_every=args.checkpoint_every, threads=args.threads,
                         object_crop_fraction=args.object_crop_fraction,
                         crop_class_power=args.crop_class_power,
                         class_weight_power=args.class_weight_power,
                         model=UNetConfig.for_features(tuple(args.features.split(',')),
                                                       base_channels=args.base_channels,
                                                       **_blocks(args.blocks_per_level)))
    trainer = SegTrainer(cfg, train, val, Path(args.work_dir))
    try:
        resumed = trainer.resume(force=args.force)
    except ValueError as exc:            # training_io.ResumeConfigError
        raise SystemExit(f'goal train segmentation: {exc}')
    if not resumed and args.init:
        trainer.init_from(Path(args.init))
    command = 'goal train segmentation ' + ' '.join(
        f'--{k.replace("_", "-")} {v}' for k, v in sorted(vars(args).items())
        if k not in ('func', 'command', 'train_command', 'build_only', 'verbose', 'eval_checkpoint')
        and v is not None and not isinstance(v, bool))
    out = Path(args.out)
    started = time.time()

    best_path = Path(args.work_dir) / 'best.pt'
    best = {'miou': _saved_miou(best_path)}

    def export(tr: SegTrainer) -> None:
        tr.export(out, {'data_dir': str(data), 'command': command})
        score = tr.last_object_miou   # selection: object-class val mIoU
        if score == score and score > best['miou']:   # not NaN, better
            best['miou'] = score
            tr.export(best_path, {'data_dir': str(data), 'command': command})
            logger.warning('step %d: best val object mIoU so far %.4f -> %s', tr.step, score,
                           best_path)

    stop = None if args.max_minutes is None else 60 * args.max_minutes
    result = trainer.run(progress, stop_after_s=stop, on_save=export)
    export(trainer)
    write_model_card(out, trainer, val, splits, command)
    logger.warning('step %d/%d, val mIoU %.3f, %.0f s this run -> %s (card %s)', result.step,
                   cfg.steps, result.val_miou, time.time() - started, out, out.with_suffix('.md'))
    return 0
