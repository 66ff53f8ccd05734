"""Markdown model card for exported segmentation weights (``models/segmentation_<name>.md``)."""

from __future__ import annotations

import platform
from pathlib import Path

from goal_core.atomic import atomic_write_text
from goal_core.config import to_dict
from goal_core.perception.labels import LABEL_NAMES


def write_model_card(weights: Path, trainer, val_clouds, data_cfgs: dict, command: str) -> Path:
    """Write ``weights.with_suffix('.md')`` describing data, schedule and validation IoU."""
    from goal_core.perception.seg_train import per_class_report
    weights = Path(weights)
    rep = per_class_report(trainer.model, val_clouds) if val_clouds else None
    cfg = trainer.cfg
    n_params = sum(p.numel() for p in trainer.model.parameters())
    lines = [
        f'# Segmentation model `{weights.name}`',
        '',
        'Sparse-convolution UNet (spconv 2.x, `goal_core.perception.sparse_unet`) labelling every',
        '5 cm voxel of an accumulated RGB-D point cloud with 24 classes: the 21 mp3d21 objects,',
        'wall, floor and other (ceiling). Paper section 4.3 / appendix C.3.',
        '',
        '## Training data',
        '',
    ]
    for name, dc in data_cfgs.items():
        lines.append(f'- {name}: {dc.n_houses} procedural houses (seed split `{dc.split}`), '
                     f'{dc.trajectories_per_house} random trajectory(ies) x '
                     f'{dc.steps_per_trajectory} frames each, rendered at '
                     f'{dc.image_width}x{dc.image_height}, 79 deg HFOV; voxel labels = majority '
                     'of the renderer labels.')
    lines += [
        f'- clouds: {len(trainer.train_clouds)} train, {len(val_clouds)} val.',
        '',
        '## Model and schedule',
        '',
        f'- UNet: `{to_dict(cfg.model)}` ({n_params / 1e6:.2f} M parameters); input features '
        f'{", ".join(cfg.model.features)}.',
        f'- Loss class-weighted CE (weights ~ frequency^-{cfg.class_weight_power}, clipped to '
        f'[0.1, 10]) + {cfg.lovasz_weight} x Lovasz-softmax; SGD lr {cfg.lr}, momentum '
        f'{cfg.momentum}, wd {cfg.weight_decay}; {cfg.warmup_fraction:.0%} warm-up, cosine.',
        f'- Batch {cfg.batch_size} random crops of <= {cfg.crop_points} voxels, '
        f'{cfg.object_crop_fraction:.0%} of them centred on an object voxel (category drawn '
        f'~ count^{1 - cfg.crop_class_power:g}); rotation/mirror/scale/colour augmentation.',
        f'- **Steps trained: {trainer.step} of {cfg.steps} planned**, '
        f'{trainer.wall_s / 60:.1f} min of training wall time on CPU '
        f'({cfg.threads} thread(s), shared 2-core machine, {platform.processor() or "x86"}).',
    ]
    init = getattr(trainer, 'init_meta', None)
    if init:
        lines.append(f'- Warm-started from `{init.get("path")}` ({init.get("step")} steps, '
                     f'{float(init.get("wall_s", 0)) / 60:.1f} min, on {init.get("n_train_clouds")} '
                     'train clouds), then trained with a fresh warm-up + cosine schedule.')
    lines += [
        '',
        '## Validation (held-out `val` seeds, per voxel)',
        '',
    ]
    if rep is not None:
        lines.append(f'Object-class mIoU (the 21 categories, those present): '
                     f'**{rep["object_miou"]:.3f}**; mIoU over all classes present: '
                     f'{rep["miou"]:.3f}')
        lines += ['', '| class | IoU | voxels |', '|---|---|---|']
        for n in LABEL_NAMES:
            if rep['support'][n]:
                lines.append(f'| {n} | {rep["iou"][n]:.3f} | {rep["support"][n]} |')
    lines += ['', '## Reproduce', '', '```', command, '```', '']
    card = weights.with_suffix('.md')
    atomic_write_text(card, '\n'.join(lines))
    return card
