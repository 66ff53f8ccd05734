"""Flow-matching training of the imagination model (paper alg. 1), resumable exactly.

One step: a batch of map pairs -> epsilon crops at L with the prior field -> coupling
(X0, X1) -> t ~ U[0, 1] -> X_t -> MSE(u(X_t, t), X1 - X0) -> AdamW with clipping ->
schedule -> EMA. The batch order and all per-step randomness are functions of
(seed, step), and the checkpoint holds model, EMA, optimiser, scheduler, data position
and RNG states, so a killed run resumed from its last checkpoint continues bit-for-bit.
DDP is used only when launched by torchrun (``WORLD_SIZE`` > 1).
"""

from __future__ import annotations

import json
import logging
import os
import random
import re
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch

from goal_core.atomic import atomic_save_with, atomic_write_text
from goal_core.config import to_dict
from goal_core.imagination.checkpoint import CheckpointError, read_checkpoint
from goal_core.imagination.config import ImaginationTrainConfig
from goal_core.imagination.coupling import (interpolate, make_coupling, make_grid_coupling,
                                             sample_times)
from goal_core.imagination.data import BatchStream, make_batch, make_grid_batch
from goal_core.imagination.models import build_model, count_parameters
from goal_core.imagination.optim import EMA, make_optimizer, make_scheduler
from goal_core.training_io import check_resume_config, claim_run_dir

logger = logging.getLogger(__name__)

CKPT_NAME = 'checkpoint.pt'
METRICS_NAME = 'metrics.jsonl'


@dataclass
class StepResult:
    step: int
    loss: float
    grad_norm: float
    lr: float


def pick_device(name: str) -> torch.device:
    if name == 'auto':
        return torch.device('cuda' if torch.cuda.is_available() else 'cpu')
    return torch.device(name)


def _dist_info():
    world = int(os.environ.get('WORLD_SIZE', '1'))
    return world, int(os.environ.get('RANK', '0')), int(os.environ.get('LOCAL_RANK', '0'))


class Trainer:
    """Owns model, EMA, optimiser, schedule and data stream for one run directory."""

    def __init__(self, cfg: ImaginationTrainConfig, dataset, out_dir=None):
        self.cfg = cfg
        tr = cfg.train
        self.world, self.rank, local = _dist_info()
        self.device = pick_device(tr.device)
        if self.world > 1:
            import torch.distributed as dist
            if not dist.is_initialized():
                dist.init_process_group('nccl' if self.device.type == 'cuda' else 'gloo')
            if self.device.type == 'cuda':
                self.device = torch.device('cuda', local)
                torch.cuda.set_device(self.device)
        if tr.num_threads > 0:
            from goal_core.threads import limit_threads
            limit_threads(tr.num_threads)
        self.out_dir = Path(out_dir or tr.out_dir)
        self.dit_cfg = cfg.model.dit_config(cfg.coupling.kind)
        torch.manual_seed(tr.seed)
        self.model = build_model(self.dit_cfg).to(self.device)
        self.ema = EMA(self.model, tr.ema_decay, tr.ema_warmup)
        self.net = self.model
        if self.world > 1:
            from torch.nn.parallel import DistributedDataParallel
            ids = [self.device.index] if self.device.type == 'cuda' else None
            self.net = DistributedDataParallel(self.model, device_ids=ids)
        self.dataset = dataset
        self.stream = BatchStream(dataset, tr.batch_size, tr.seed, self.rank, self.world)
        self.prior = None
        if cfg.coupling.prior_lambda > 0:
            from goal_core.priors.matrices import load_prior
            self.prior = load_prior(cfg.coupling.prior_file, cfg.coupling.category_set)
        self.step = 0
        self.elapsed_s = 0.0
        self.new_blocks = []          # parameter names init_grow added (init_from fills it)
        self.init_meta = self.init_from(tr.init_from) if tr.init_from else None
        self.opt = make_optimizer(self.model, tr.lr, tr.weight_decay, self.new_blocks,
                                  tr.grow_lr_mult)
        self.sched = make_scheduler(self.opt, tr.steps, tr.warmup_frac, tr.plateau_frac,
                                    tr.final_lr / tr.lr)
        logger.info('model %s: %d parameters on %s', self.dit_cfg, count_parameters(self.model),
                    self.device)

    def init_from(self, path) -> dict:
        """Start from the weights of ``path`` (``ema_model`` preferred): model and EMA get
        them, optimiser and schedule stay fresh. The file's architecture (its stored model
        config, when it has one) must equal this run's, or with ``train.init_grow`` differ
        only by fewer blocks (``grown_state_dict``); returns the file's ``meta``."""
        from goal_core.config import ConfigError, from_dict
        from goal_core.imagination.config import ModelSection
        from goal_core.imagination.checkpoint import check_compatible, extract_state_dict
        path = Path(path)
        grow = self.cfg.train.init_grow
        w = extract_state_dict(read_checkpoint(path), path)
        if w.config is not None and isinstance(w.config.get('model'), dict):
            try:
                theirs = from_dict(ModelSection, w.config['model'])
            except (ConfigError, TypeError, ValueError) as exc:
                raise CheckpointError(f'{path}: unreadable model config ({exc})') from None
            kind = (w.config.get('coupling') or {}).get('kind', 'dependent')
            other = theirs.dit_config(kind)
            fits = other == self.dit_cfg or (
                grow and other.depth <= self.dit_cfg.depth
                and replace(other, depth=self.dit_cfg.depth) == self.dit_cfg)
            if not fits:
                raise CheckpointError(f'{path}: made for {other}, this run builds {self.dit_cfg}'
                                      + ('' if grow else ' (train.init_grow adds blocks)'))
        ref = self.model.state_dict()
        weights = grown_state_dict(ref, w.state_dict, path) if grow else w.state_dict
        self.new_blocks = [k for k in ref if k not in w.state_dict]
        check_compatible(self.model, weights, path)
        sd = {k: v.to(ref[k].dtype) for k, v in weights.items()}
        self.model.load_state_dict(sd)
        self.ema.model.load_state_dict(sd)
        logger.info('initialised from %s (%s; its step %s)', path, w.source_key or 'flat',
                    w.meta.get('step', '?'))
        return dict(w.meta)

    # ---- one step -------------------------------------------------------------------------
    def train_step(self) -> StepResult:
        cfg, tr = self.cfg.coupling, self.cfg.train
        if cfg.crop_mode == 'metric':
            return self._grid_step()
        idx = self.stream.next_indices()
        batch = make_batch(self.dataset, idx, self.dit_cfg.input_size, cfg.crop_expand,
                           self.prior, cfg.prior, tr.seed, self.step * self.world + self.rank)
        gen = torch.Generator().manual_seed(tr.seed * 1_000_003 + self.step * self.world + self.rank)
        dev = self.device
        pair = make_coupling(batch.partial.to(dev), batch.full.to(dev), batch.prior.to(dev),
                             cfg.kind, cfg.prior_lambda, cfg.noise_std, cfg.source_std,
                             cfg.dilate_cells, gen)
        t = sample_times(len(idx), cfg.time_sampling, gen).to(dev)
        xt = interpolate(pair.x0, pair.x1, t)
        self.model.train()
        with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=tr.bf16):
            pred = self.net(xt, t, pair.cond)
        loss = torch.mean((pred.float() - (pair.x1 - pair.x0)) ** 2)
        return self._optimise(loss)

    def _optimise(self, loss: torch.Tensor) -> StepResult:
        """Backward, clip, optimiser + schedule + EMA step; one training step done."""
        clip = self.cfg.train.grad_clip
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        gn = torch.nn.utils.clip_grad_norm_(self.model.parameters(),
                                            clip if clip > 0 else float('inf'))
        self.opt.step()
        self.sched.step()
        self.ema.update(self.model)
        self.step += 1
        return StepResult(self.step, float(loss.detach()), float(gn), self.sched.get_last_lr()[0])

    def _grid_step(self) -> StepResult:
        """One step of the metric-crop recipe: grid batch, grid coupling, weighted loss on
        the pixels that may move (unknown + boundary) when ``loss_region = 'moving'``."""
        cfg, tr = self.cfg.coupling, self.cfg.train
        idx = self.stream.next_indices()
        b = make_grid_batch(self.dataset, idx, self.dit_cfg.input_size, cfg.crop_m, self.prior,
                            cfg.prior, tr.seed, self.step * self.world + self.rank, cfg.target,
                            cfg.potential_sigma_m)
        gen = torch.Generator().manual_seed(tr.seed * 1_000_003 + self.step * self.world + self.rank)
        dev = self.device
        pair = make_grid_coupling(b.partial.to(dev), b.target.to(dev), b.prior.to(dev),
                                  b.seen_any.to(dev), b.frozen.to(dev), cfg.kind,
                                  cfg.prior_lambda, cfg.noise_std, cfg.source_std, gen)
        t = sample_times(len(idx), cfg.time_sampling, gen, cfg.t0_mass).to(dev)
        xt = interpolate(pair.x0, pair.x1, t)
        self.model.train()
        with torch.autocast(dev.type, dtype=torch.bfloat16, enabled=tr.bf16):
            pred = self.net(xt, t, pair.cond)
        v, move = pred.float(), 1.0 - b.frozen.to(dev)
        loss = weighted_loss(v, pair.x1 - pair.x0, move,
                             tr.loss_region, tr.loss_category_weight, tr.loss_free_obstacle_weight)
        if tr.loss_rank_weight > 0:
            target = b.target.to(dev)
            x1_hat = xt + (1.0 - t.view(-1, 1, 1, 1).to(xt.dtype)) * v
            loss = loss + tr.loss_rank_weight * ranking_loss(
                x1_hat, target, move, house_mask(target), tr.loss_rank_tau)
        return self._optimise(loss)

    # ---- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {'format': 'goal-imagination-train-v1', 'config': to_dict(self.cfg),
                'step': self.step, 'elapsed_s': self.elapsed_s,
                'model': self.model.state_dict(), 'ema_model': self.ema.model.state_dict(),
                'ema_updates': self.ema.updates, 'optimizer': self.opt.state_dict(),
                'scheduler': self.sched.state_dict(), 'data': self.stream.state_dict(),
                'rng': {'torch': torch.get_rng_state(),
                        'numpy': json.dumps(_np_state()), 'python': json.dumps(_py_state())}}

    def save(self, path=None) -> Optional[Path]:
        if self.rank != 0:
            return None
        path = Path(path or self.out_dir / CKPT_NAME)
        st = self.state_dict()
        atomic_save_with(path, lambda tmp: torch.save(st, tmp))
        return path

    def load(self, path=None, force: bool = False) -> None:
        path = Path(path or self.out_dir / CKPT_NAME)
        st = read_checkpoint(path)
        if st.get('format') != 'goal-imagination-train-v1':
            raise CheckpointError(f'{path}: not a training checkpoint (no resumable state)')
        check_resume_config(st.get('config'), to_dict(self.cfg), path, force,
                            ignore=('train.out_dir',))
        self.model.load_state_dict(st['model'])
        self.ema.model.load_state_dict(st['ema_model'])
        self.ema.updates = int(st['ema_updates'])
        self.opt.load_state_dict(st['optimizer'])
        self.sched.load_state_dict(st['scheduler'])
        self.stream.load_state_dict(st['data'])
        self.step, self.elapsed_s = int(st['step']), float(st['elapsed_s'])
        torch.set_rng_state(st['rng']['torch'])
        _set_np_state(json.loads(st['rng']['numpy']))
        random.setstate(_tuplify(json.loads(st['rng']['python'])))
        logger.info('resumed %s at step %d', path, self.step)

    # ---- loop -----------------------------------------------------------------------------
    def run(self, steps: Optional[int] = None, progress: Callable = None,
            on_step: Callable[[StepResult], None] = None,
            on_checkpoint: Callable[['Trainer'], None] = None) -> list:
        """Train until ``steps`` (default: the config's); log and checkpoint on the way
        (``on_checkpoint(trainer)`` after each checkpoint, e.g. val metrics)."""
        tr = self.cfg.train
        total = steps if steps is not None else tr.steps
        metrics_path = self.out_dir / METRICS_NAME
        if self.rank == 0:
            claim_run_dir(self.out_dir)      # one run per directory; killed saves' temps go
            _truncate_metrics(metrics_path, self.step)
        bar = progress(total=total, initial=self.step, desc='train') if progress else None
        history, t0 = [], time.monotonic()
        while self.step < total:
            res = self.train_step()
            history.append(res)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f'{res.loss:.4f}')
            now = time.monotonic()
            self.elapsed_s += now - t0
            t0 = now
            if self.rank == 0 and (res.step % tr.log_every == 0 or res.step == total):
                _append_metrics(metrics_path, {'step': res.step, 'loss': res.loss,
                                               'grad_norm': res.grad_norm, 'lr': res.lr,
                                               'elapsed_s': round(self.elapsed_s, 2),
                                               'epoch': self.stream.epoch})
            if on_step:
                on_step(res)
            if res.step % tr.ckpt_every == 0 or res.step == total:
                self.save()
                if on_checkpoint is not None:
                    on_checkpoint(self)
        if bar is not None:
            bar.close()
        return history


_BLOCK_KEY = re.compile(r'^blocks\.(\d+)\.')


def grown_state_dict(model_sd: dict, file_sd: dict, path='checkpoint') -> dict:
    """``file_sd`` (a DiT of n blocks) completed to ``model_sd`` (the same DiT with m >= n
    blocks): the file's tensors, and for blocks n..m-1 the model's own (freshly initialised)
    ones, whose adaLN-Zero gates are zero, so the grown DiT computes what the file's did.
    ``CheckpointError`` if anything but whole blocks is missing, or a new block's gates are
    not zero."""
    def block_of(key: str) -> int:     # the block index of a key, -1 outside the blocks
        m = _BLOCK_KEY.match(key)
        return int(m.group(1)) if m else -1

    missing = [k for k in model_sd if k not in file_sd]
    depth = 1 + max(map(block_of, file_sd), default=-1)
    bad = [k for k in missing if block_of(k) < depth]
    if bad:
        raise CheckpointError(f'{path}: cannot grow into this model; missing outside new '
                              f'blocks: {", ".join(bad[:8])}')
    for k in missing:
        if k.endswith('adaLN_modulation.1.weight') or k.endswith('adaLN_modulation.1.bias'):
            if torch.count_nonzero(model_sd[k]):
                raise CheckpointError(f'{path}: new block gate {k} is not zero-initialised')
    out = dict(file_sd)
    out.update({k: model_sd[k] for k in missing})
    if missing:
        logger.info('grew %s: %d blocks from the file, %d new (identity at start)', path,
                    depth, 1 + max(map(block_of, missing)) - depth)
    return out


def weighted_loss(pred: torch.Tensor, target: torch.Tensor, move: torch.Tensor,
                  region: str = 'moving', category_weight: float = 1.0,
                  free_obstacle_weight: float = 1.0) -> torch.Tensor:
    """Mean squared error, channel-weighted (free/obstacle: channels 0-1; categories: the
    rest), over the pixels where ``move`` ((N, 1, L, L)) is 1 (``region='moving'``) or all."""
    from goal_core.maps import FIRST_CATEGORY_CHANNEL
    c = pred.shape[1]
    w = torch.full((1, c, 1, 1), float(category_weight), device=pred.device)
    w[:, :FIRST_CATEGORY_CHANNEL] = float(free_obstacle_weight)
    err = (pred - target) ** 2 * w
    if region == 'moving':
        m = move.expand_as(err)
        return (err * m).sum() / (m.sum().clamp_min(1.0))
    return err.mean()


def house_mask(target: torch.Tensor) -> torch.Tensor:
    """(N, 1, L, L) float: pixels that are free or obstacle in the true map (the house)."""
    from goal_core.maps import FIRST_CATEGORY_CHANNEL
    return (target[:, :FIRST_CATEGORY_CHANNEL].amax(dim=1, keepdim=True) > 0.5).float()


def ranking_loss(x1_hat: torch.Tensor, target: torch.Tensor, move: torch.Tensor,
                 house: torch.Tensor, tau: float = 0.1) -> torch.Tensor:
    """Mean over (sample, category) pairs of KL(q || p) on the candidate pixels (moving and
    house): q = the category's true potential there, normalised; p = softmax(x1_hat / tau)
    of the category channel there. Pairs whose potential has no mass on the candidates are
    left out (0 when none is left). Shapes (N, C, L, L), masks (N, 1, L, L)."""
    from goal_core.maps import FIRST_CATEGORY_CHANNEL
    k0 = FIRST_CATEGORY_CHANNEL
    cand = ((move * house) > 0.5).flatten(2)                      # (N, 1, L*L)
    q = (target[:, k0:].flatten(2) * cand).clamp_min(0.0)          # (N, K, L*L)
    mass = q.sum(-1)                                               # (N, K)
    use = mass > 1e-3
    if not bool(use.any()):
        return x1_hat.sum() * 0.0
    q = q / mass.clamp_min(1e-12).unsqueeze(-1)
    live = cand | ~cand.any(dim=-1, keepdim=True)  # a sample without candidates: no -inf row
    logits = (x1_hat[:, k0:].flatten(2) / tau).masked_fill(~live, float('-inf'))
    logp = torch.log_softmax(logits, dim=-1)
    zero = torch.zeros((), dtype=q.dtype, device=q.device)
    kl = torch.where(q > 0, q * (torch.log(q.clamp_min(1e-30)) - logp), zero).sum(-1)
    return kl[use].mean()


def _np_state():
    name, keys, pos, has_g, g = np.random.get_state()
    return [name, keys.tolist(), int(pos), int(has_g), float(g)]


def _set_np_state(st):
    np.random.set_state((st[0], np.asarray(st[1], dtype=np.uint32), st[2], st[3], st[4]))


def _py_state():
    return random.getstate()


def _tuplify(x):
    return tuple(_tuplify(v) for v in x) if isinstance(x, list) else x


def _append_metrics(path: Path, row: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'a') as fh:
        fh.write(json.dumps(row) + '\n')


def _truncate_metrics(path: Path, step: int) -> None:
    """Drop log rows past ``step`` (written after the checkpoint a resume starts from)."""
    if not path.exists():
        return
    keep = []
    for ln in path.read_text().splitlines():
        try:
            row = json.loads(ln)
        except json.JSONDecodeError:      # a line cut short by the kill
            continue
        if row.get('step', 0) <= step:
            keep.append(ln)
    atomic_write_text(path, ''.join(k + '\n' for k in keep))
