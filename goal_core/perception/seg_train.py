"""Training of the segmentation ``SparseUNet`` (paper C.3).

Loss cross-entropy + Lovasz-softmax; SGD (lr 0.05, momentum 0.9, weight decay 1e-4);
linear warm-up over the first 5% of the steps, cosine decay to 0 over the rest.

Resumable and exact: ``<work_dir>/last.pt`` (atomic) holds the model, the optimiser and
the step; the data of step ``s`` are drawn from ``default_rng([seed, s])``, so a run that
is killed and resumed sees the same batches as one that is not. ``metrics.jsonl`` is
trimmed to the checkpoint's step on resume.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, Optional, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from goal_core.config import from_dict, to_dict
from goal_core.perception.config import FEATURE_WIDTHS, SegTrainConfig, UNetConfig
from goal_core.perception.labels import (IGNORE_LABEL, LABEL_NAMES, NUM_CATEGORIES,
                                         NUM_CLASSES, is_category)
from goal_core.perception.lovasz import lovasz_softmax
from goal_core.perception.metrics import confusion_matrix, iou_from_confusion
from goal_core.perception.seg_data import LabelledCloud
from goal_core.perception.segmenter import Segmenter, load_checkpoint, save_checkpoint
from goal_core.perception.sparse_unet import SparseUNet, voxelize
from goal_core.training_io import check_resume_config, claim_run_dir, trim_metrics

logger = logging.getLogger(__name__)


def lr_at(step: int, total: int, base_lr: float, warmup_fraction: float) -> float:
    """Learning rate of (0-based) ``step``: linear warm-up, then cosine to zero."""
    warm = max(1, int(round(warmup_fraction * total)))
    if step < warm:
        return base_lr * (step + 1) / warm
    t = (step - warm) / max(1, total - warm)
    return 0.5 * base_lr * (1.0 + math.cos(math.pi * min(1.0, t)))


def crop(cloud: LabelledCloud, max_points: int, rng: np.random.Generator,
         object_fraction: float = 0.0, class_power: float = 0.0) -> LabelledCloud:
    """The ``max_points`` points nearest (in xy, Chebyshev) to a random point of the cloud.

    With probability ``object_fraction`` the centre is an object-category point (class
    balancing at the sampling level: most voxels are wall, floor or ceiling): its category
    is drawn with probability ~ count^(1 - ``class_power``) over the categories present,
    then a point of that category uniformly (``class_power`` 0: uniform over object points)."""
    if len(cloud) <= max_points:
        return cloud
    pool = None
    if object_fraction > 0 and rng.random() < object_fraction:
        pool = np.flatnonzero(is_category(cloud.labels))
        if len(pool) and class_power > 0:
            cats, inv, counts = np.unique(cloud.labels[pool], return_inverse=True,
                                          return_counts=True)
            w = counts.astype(np.float64) ** (1.0 - class_power)
            pool = pool[inv.reshape(-1) == rng.choice(len(cats), p=w / w.sum())]
    if pool is not None and len(pool):
        centre = cloud.points[pool[rng.integers(len(pool))], :2]
    else:
        centre = cloud.points[rng.integers(len(cloud)), :2]
    d = np.abs(cloud.points[:, :2] - centre).max(axis=1)
    keep = np.argpartition(d, max_points - 1)[:max_points]
    return LabelledCloud(cloud.points[keep], cloud.colors[keep], cloud.labels[keep], cloud.seed)


def augment(cloud: LabelledCloud, rng: np.random.Generator) -> LabelledCloud:
    """Random rotation about z, mirror, scale, point jitter and colour jitter."""
    a = rng.uniform(0, 2 * math.pi)
    c, s = math.cos(a), math.sin(a)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    if rng.random() < 0.5:
        R = R @ np.diag([-1.0, 1.0, 1.0])
    pts = cloud.points.astype(np.float64) @ R.T * rng.uniform(0.95, 1.05)
    pts += rng.normal(0, 0.005, pts.shape)
    col = cloud.colors.astype(np.float64) * rng.uniform(0.8, 1.2) + rng.uniform(-20, 20, 3)
    col += rng.normal(0, 4, col.shape)
    return LabelledCloud(pts.astype(np.float32), np.clip(col, 0, 255).astype(np.uint8),
                         cloud.labels, cloud.seed)


def class_weights(clouds: Sequence[LabelledCloud], power: float) -> Optional[torch.Tensor]:
    """(NUM_CLASSES,) CE weights ~ frequency^-power, mean 1 over present classes, in [0.1, 10]."""
    if power <= 0:
        return None
    counts = np.zeros(NUM_CLASSES)
    for c in clouds:
        lab = c.labels[(c.labels >= 0) & (c.labels < NUM_CLASSES)]
        counts += np.bincount(lab, minlength=NUM_CLASSES)
    present = counts > 0
    w = np.ones(NUM_CLASSES)
    w[present] = counts[present] ** -power
    w[present] /= w[present].mean()
    return torch.tensor(np.clip(w, 0.1, 10.0), dtype=torch.float32)


def loss_fn(logits: torch.Tensor, labels: torch.Tensor, lovasz_weight: float,
            weight: Optional[torch.Tensor] = None) -> torch.Tensor:
    ce = F.cross_entropy(logits, labels, weight=weight, ignore_index=IGNORE_LABEL)
    if lovasz_weight <= 0:
        return ce
    return ce + lovasz_weight * lovasz_softmax(torch.softmax(logits, 1), labels, IGNORE_LABEL)


def evaluate(model: SparseUNet, clouds: Sequence[LabelledCloud]):
    """Per-class IoU of ``model`` on whole clouds (an ``IoUReport``)."""
    seg = Segmenter(model)
    cm = np.zeros((NUM_CLASSES, NUM_CLASSES), np.int64)
    for cl in clouds:
        cm += confusion_matrix(seg.segment(cl.points, cl.colors).labels, cl.labels, NUM_CLASSES)
    model.train()
    return iou_from_confusion(cm)


_STEM_WEIGHT = 'stem.0.weight'


def _feature_slices(features) -> dict:
    """Feature name -> slice of the input channels (``config.FEATURE_WIDTHS`` order)."""
    out, at = {}, 0
    for f in features:
        out[f] = slice(at, at + FEATURE_WIDTHS[f])
        at += FEATURE_WIDTHS[f]
    return out


def _remap_stem(weight: torch.Tensor, old_features, new_features) -> torch.Tensor:
    """Stem kernel (out, k, k, k, in) for ``new_features`` from one for ``old_features``."""
    old_sl, new_sl = _feature_slices(old_features), _feature_slices(new_features)
    out = torch.zeros(weight.shape[:-1] + (sum(FEATURE_WIDTHS[f] for f in new_features),),
                      dtype=torch.float32)
    for name, sl in new_sl.items():
        if name in old_sl:
            out[..., sl] = weight[..., old_sl[name]].float()
        elif name == 'height' and 'xyz' in old_sl:
            z = old_sl['xyz'].start + 2
            out[..., sl] = weight[..., z:z + 1].float()
    return out


@dataclass
class TrainResult:
    step: int
    wall_s: float
    val_miou: float
    checkpoint: Path


def grow_encoder(model: SparseUNet, weights: dict, old_blocks: Sequence[int]) -> dict:
    """``weights`` of a UNet with ``old_blocks`` residual blocks per encoder level, completed
    for ``model`` (the same UNet with at least as many per level): each new block keeps the
    model's fresh weights but its last BatchNorm's scale and shift are zeroed, so the block
    returns ``relu(x) = x`` (its input is a ReLU output) and the grown UNet computes what the
    file's did ("zero-init residual"); training moves the scale off zero."""
    out = dict(weights)
    fresh = model.state_dict()
    for level, n_old in enumerate(old_blocks):
        for j in range(n_old, len(model.encoders[level])):
            prefix = f'encoders.{level}.{j}.'
            for k, v in fresh.items():
                if k.startswith(prefix):
                    out[k] = (torch.zeros_like(v) if k in (prefix + 'bn2.weight', prefix + 'bn2.bias')
                              else v.clone())
    return out


class SegTrainer:
    """Owns the model, optimiser and run directory of one training run."""

    def __init__(self, cfg: SegTrainConfig, train: List[LabelledCloud],
                 val: List[LabelledCloud], work_dir: Path):
        if not train:
            raise ValueError('no training clouds')
        self.cfg, self.train_clouds, self.val_clouds = cfg, train, val
        self.work_dir = Path(work_dir)
        torch.manual_seed(cfg.seed)
        self.model = SparseUNet(cfg.model)
        self.opt = torch.optim.SGD(self.model.parameters(), lr=cfg.lr, momentum=cfg.momentum,
                                   weight_decay=cfg.weight_decay)
        self.class_weight = class_weights(train, cfg.class_weight_power)
        self.step = 0
        self.wall_s = 0.0
        self.last_miou = float('nan')
        self.last_object_miou = float('nan')
        self.init_meta = None

    @property
    def last_path(self) -> Path:
        return self.work_dir / 'last.pt'

    @property
    def metrics_path(self) -> Path:
        return self.work_dir / 'metrics.jsonl'

    def resume(self, force: bool = False) -> bool:
        """Load ``last.pt`` if it exists (and was made with the same config, or ``force``)."""
        claim_run_dir(self.work_dir)         # one run per directory; killed saves' temps go
        if not self.last_path.exists():
            return False
        state = load_checkpoint(self.last_path)
        check_resume_config(state.get('train_config'), to_dict(self.cfg), self.last_path, force)
        self.model.load_state_dict(state['state_dict'])
        self.opt.load_state_dict(state['optimizer'])
        self.step = int(state['step'])
        self.wall_s = float(state['meta'].get('wall_s', 0.0))
        self.init_meta = state['meta'].get('init')
        self.last_miou = float(state['meta'].get('val_miou', float('nan')))
        self.last_object_miou = float(state['meta'].get('val_object_miou', float('nan')))
        self._trim_metrics()
        logger.info('resumed %s at step %d', self.last_path, self.step)
        return True

    def init_from(self, path: Path) -> None:
        """Warm start from a checkpoint of the same UNet layout.

        The input features may differ: stem input channels of features both models share
        are copied (``height`` takes the old ``xyz`` z column), new ones start at zero.
        ``blocks_per_level`` may be larger than the file's (``grow_encoder``): the file's
        blocks come first, the new ones start as identities."""
        state = load_checkpoint(path)
        old = from_dict(UNetConfig, state['unet'])
        skip = ('in_channels', 'features', 'blocks_per_level')
        same = lambda c: {k: v for k, v in to_dict(c).items() if k not in skip}
        more = [a - b for a, b in zip(self.cfg.model.blocks_per_level, old.blocks_per_level)]
        if same(old) != same(self.cfg.model) or min(more, default=0) < 0:
            raise ValueError(f'{path} has UNet {state["unet"]}, this run {to_dict(self.cfg.model)}')
        weights = dict(state['state_dict'])
        if old.features != self.cfg.model.features:
            weights[_STEM_WEIGHT] = _remap_stem(weights[_STEM_WEIGHT], old.features,
                                                self.cfg.model.features)
        if any(more):
            weights = grow_encoder(self.model, weights, old.blocks_per_level)
            logger.info('grew the encoder from %s to %s blocks per level (new blocks: identity)',
                        old.blocks_per_level, self.cfg.model.blocks_per_level)
        self.model.load_state_dict({k: v.float() for k, v in weights.items()})
        self.init_meta = {'path': str(path), **state['meta']}
        logger.info('initialised from %s (step %s)', path, state['meta'].get('step'))

    def _trim_metrics(self) -> None:
        trim_metrics(self.metrics_path, self.step)      # tolerates a line torn by a kill

    def _log(self, record: dict) -> None:
        self.metrics_path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.metrics_path, 'a') as fh:
            fh.write(json.dumps(record) + '\n')

    def meta(self) -> dict:
        return {'step': self.step, 'steps': self.cfg.steps, 'wall_s': round(self.wall_s, 1),
                'val_miou': self.last_miou, 'val_object_miou': self.last_object_miou,
                'n_train_clouds': len(self.train_clouds),
                'n_val_clouds': len(self.val_clouds), 'init': self.init_meta}

    def save(self) -> None:
        save_checkpoint(self.last_path, self.model, self.meta(),
                        {'optimizer': self.opt.state_dict(), 'step': self.step,
                         'train_config': to_dict(self.cfg)})

    def train_step(self) -> float:
        cfg = self.cfg
        rng = np.random.default_rng([cfg.seed, self.step])
        idx = rng.choice(len(self.train_clouds), cfg.batch_size,
                         replace=len(self.train_clouds) < cfg.batch_size)
        clouds = [augment(crop(self.train_clouds[i], cfg.crop_points, rng,
                               cfg.object_crop_fraction, cfg.crop_class_power), rng)
                  for i in idx]
        batch = voxelize([(c.points, c.colors) for c in clouds], cfg.model.voxel_size_m,
                         features=cfg.model.features)
        labels = torch.from_numpy(np.concatenate([c.labels for c in clouds]).astype(np.int64))
        for group in self.opt.param_groups:
            group['lr'] = lr_at(self.step, cfg.steps, cfg.lr, cfg.warmup_fraction)
        self.model.train()
        logits = self.model(batch.tensor)[batch.point_to_voxel]
        loss = loss_fn(logits, labels, cfg.lovasz_weight, self.class_weight)
        self.opt.zero_grad()
        loss.backward()
        self.opt.step()
        self.step += 1
        return float(loss.detach())

    def run(self, progress: Optional[Callable] = None, stop_after_s: float = None,
            on_save: Optional[Callable[['SegTrainer'], None]] = None) -> TrainResult:
        """Train to ``cfg.steps`` (or for ``stop_after_s`` seconds); ``on_save(self)`` runs
        after every checkpoint (e.g. to export inference weights)."""
        cfg = self.cfg
        bar = progress(total=cfg.steps, initial=self.step, desc='train segmentation') \
            if progress else None
        started = time.perf_counter()
        while self.step < cfg.steps:
            t0 = time.perf_counter()
            loss = self.train_step()
            self.wall_s += time.perf_counter() - t0
            record = {'step': self.step, 'loss': round(loss, 5),
                      'lr': lr_at(self.step - 1, cfg.steps, cfg.lr, cfg.warmup_fraction)}
            if self.val_clouds and (self.step % cfg.eval_every == 0 or self.step == cfg.steps):
                rep = evaluate(self.model, self.val_clouds)
                self.last_miou = rep.miou
                self.last_object_miou = rep.miou_over(range(NUM_CATEGORIES))
                record['val_miou'] = round(self.last_miou, 4)
                record['val_object_miou'] = round(self.last_object_miou, 4)
            self._log(record)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f'{loss:.3f}', miou=f'{self.last_miou:.3f}')
            out_of_time = stop_after_s is not None and time.perf_counter() - started > stop_after_s
            if self.step % cfg.checkpoint_every == 0 or self.step == cfg.steps or out_of_time:
                self.save()
                if on_save is not None:
                    on_save(self)
            if out_of_time:
                break
        if bar is not None:
            bar.close()
        return TrainResult(self.step, self.wall_s, self.last_miou, self.last_path)

    def export(self, path: Path, extra_meta: dict = None) -> None:
        """Write inference-only weights (no optimiser state)."""
        meta = self.meta()
        meta.update(extra_meta or {})
        save_checkpoint(path, self.model, meta, half=True)


def per_class_report(model: SparseUNet, clouds: Sequence[LabelledCloud]) -> dict:
    rep = evaluate(model, clouds)
    return {'miou': rep.miou, 'object_miou': rep.miou_over(range(NUM_CATEGORIES)),
            'iou': rep.as_dict(LABEL_NAMES),
            'support': {n: int(s) for n, s in zip(LABEL_NAMES, rep.support)}}
