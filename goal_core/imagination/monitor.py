"""Val metrics per checkpoint during training, the best weights so far, and a curve plot.

``ValMonitor(trainer)`` is an ``on_checkpoint`` callback: it wraps the EMA model in an
``Imaginer`` with the run's own inference settings, computes ``evaluate.waypoint_metrics``
on the val dataset ``train.val_data``, appends a row to ``<out_dir>/val_metrics.jsonl``,
writes the EMA weights to ``<out_dir>/best.pt`` (atomic, fp16) when the val argmax
hit@2m is the best so far, and redraws ``<out_dir>/curves.png`` (loss and val metrics).
"""

from __future__ import annotations

import copy
import json
import logging
from pathlib import Path

logger = logging.getLogger(__name__)

VAL_NAME = 'val_metrics.jsonl'
BEST_NAME = 'best.pt'
PLOT_NAME = 'curves.png'


def read_jsonl(path) -> list:
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    for ln in path.read_text().splitlines():
        try:
            rows.append(json.loads(ln))
        except json.JSONDecodeError:
            continue
    return rows


class ValMonitor:
    def __init__(self, trainer, dataset=None):
        from goal_core.world.dataset import open_dataset
        tr = trainer.cfg.train
        self.dataset = dataset if dataset is not None else open_dataset(tr.val_data)
        self.max_samples, self.n_steps = tr.val_max_samples, tr.val_n_steps
        self.path = Path(trainer.out_dir) / VAL_NAME

    def imaginer(self, trainer):
        from goal_core.imagination.config import ImaginationConfig
        from goal_core.imagination.imagine import Imaginer
        c = trainer.cfg.coupling
        model = copy.deepcopy(trainer.ema.model).cpu().float()
        return Imaginer(model, ImaginationConfig(crop_expand=c.crop_expand, noise_std=c.noise_std),
                        c.kind, c.source_std, 'val', crop_mode=c.crop_mode, crop_m=c.crop_m)

    def __call__(self, trainer) -> dict:
        from goal_core.atomic import atomic_write_text
        from goal_core.config import to_dict
        from goal_core.imagination.checkpoint import save_weights
        from goal_core.imagination.evaluate import waypoint_metrics
        if trainer.rank != 0:
            return {}
        m = waypoint_metrics(self.imaginer(trainer), self.dataset, self.max_samples,
                             self.n_steps).as_dict()
        bs = trainer.cfg.train.batch_size * trainer.world
        row = {'step': trainer.step, 'samples_seen': trainer.step * bs,
               'elapsed_s': round(trainer.elapsed_s, 1), **m}
        rows = [r for r in read_jsonl(self.path) if r.get('step', 0) < trainer.step]
        best = max((r['hit2'] for r in rows), default=-1.0)
        rows.append(row)
        atomic_write_text(self.path, ''.join(json.dumps(r) + '\n' for r in rows))
        if m['hit2'] > best:
            save_weights(Path(trainer.out_dir) / BEST_NAME, trainer.ema.model.state_dict(),
                         to_dict(trainer.cfg), {'name': 'best', 'step': trainer.step,
                                                'samples_seen': row['samples_seen'],
                                                'val': m, 'n_steps': self.n_steps})
        logger.info('val at step %d: %s', trainer.step, m)
        try:
            plot_curves(trainer.out_dir)
        except Exception as exc:  # a plot is a convenience, never a reason to stop training
            logger.warning('curve plot failed: %s', exc)
        return row


def plot_curves(run_dir, out=None) -> Path:
    """``curves.png``: training loss (smoothed) and val hit@1m / hit@2m / AUROC vs samples."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    from goal_core.atomic import atomic_save_with
    run_dir = Path(run_dir)
    train = read_jsonl(run_dir / 'metrics.jsonl')
    val = read_jsonl(run_dir / VAL_NAME)
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    if train:
        s = np.array([r['step'] for r in train])
        loss = np.array([r['loss'] for r in train])
        k = max(1, len(loss) // 50)
        sm = np.convolve(loss, np.ones(k) / k, mode='valid')
        a.plot(s[k - 1:], sm)
        a.set_yscale('log')
    a.set_xlabel('step')
    a.set_ylabel('training loss')
    a.set_title(run_dir.name)
    if val:
        x = [r['samples_seen'] for r in val]
        for key in ('hit1', 'hit2', 'auroc'):
            b.plot(x, [r[key] for r in val], marker='o', ms=3, label=key)
        b.legend()
    b.set_xlabel('samples seen')
    b.set_ylabel('val (argmax)')
    b.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(out or run_dir / PLOT_NAME)
    atomic_save_with(path, lambda tmp: fig.savefig(tmp, format='png', dpi=90), suffix='.png')
    plt.close(fig)
    return path
