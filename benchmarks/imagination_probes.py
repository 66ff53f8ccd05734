"""Cheap probes of a trained imagination model on VAL maps (issue 15's diagnosis).

* t = 0 object MSE: at t = 0 the network must predict the whole velocity X1 - X0 from
  the partial map alone; its MSE on the category channels of the unknown pixels is
  compared with predicting zero there (a model that learned nothing about objects
  ties it). Uses each file's own pipeline (crop, targets, prior, lambda).
* draw agreement: two imaginations of the same map with different source noise: the
  correlation of their category channels and how often their per-category argmax
  agrees (1.0 = the noise does not matter).
* ranking (``--ranking``, metric-crop files): where the AUROC of the target channel is
  lost. The AUROC over (a) the unknown pixels of the model's window (house and outside
  alike, on the model grid), (b) the unobserved cells of the true house inside the window
  and (c) all unobserved cells of the house (the quality metric; cells outside the window
  score 0 and tie), with the share of target cells that lie inside the window.

    .venv/bin/python benchmarks/imagination_probes.py --data data/imagination/val40 \\
        --model models/imagination_goal.pt --max-samples 64
    .venv/bin/python benchmarks/imagination_probes.py --data data/imagination/val40_v3 --ranking
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--data', default='data/imagination/val40')
    ap.add_argument('--model', action='append', default=[], help='weights file (repeatable)')
    ap.add_argument('--max-samples', type=int, default=64)
    ap.add_argument('--threads', type=int, default=1)
    ap.add_argument('--n-steps', type=int, default=8, help='Euler steps of the two draws')
    ap.add_argument('--ranking', action='store_true',
                    help='only the AUROC breakdown (window pixels / house in window / house)')
    args = ap.parse_args(argv)
    import torch
    from goal_core.threads import limit_threads
    limit_threads(args.threads)
    from goal_core.config import from_dict
    from goal_core.imagination.checkpoint import extract_state_dict, read_checkpoint
    from goal_core.imagination.config import ImaginationTrainConfig
    from goal_core.imagination.coupling import make_coupling, make_grid_coupling
    from goal_core.imagination.data import prepare_grid_sample, prepare_sample
    from goal_core.imagination.imagine import Imaginer
    from goal_core.maps import FIRST_CATEGORY_CHANNEL as K0, SemanticMap
    from goal_core.priors.matrices import load_prior
    from goal_core.world.dataset import open_dataset
    ds = open_dataset(args.data)
    if ds.manifest.get('split') != 'val':
        raise SystemExit(f'{args.data}: probes run on VAL seeds only')
    if args.ranking:
        return ranking_table(ds, args.model or ['models/imagination_goal.pt'], args.max_samples)
    print('| model | t=0 object MSE (unknown) | zeros | ratio | draw corr | argmax agree |')
    print('|---|---|---|---|---|---|')
    for path in args.model or ['models/imagination_goal.pt']:
        w = extract_state_dict(read_checkpoint(path), path)
        tcfg = from_dict(ImaginationTrainConfig, w.config)
        c = tcfg.coupling
        im = Imaginer.from_checkpoint(path)
        model, size = im.model, im.size
        prior = load_prior(c.prior_file, c.category_set) if c.prior_lambda > 0 else None
        se_m, se_z, corr, agree = [], [], [], []
        for i in range(min(args.max_samples, len(ds))):
            pair = ds[i]
            if not pair.partial.any():
                continue
            rng = np.random.default_rng([7, i])
            gen = torch.Generator().manual_seed(i)
            res = pair.geometry.resolution_m
            if c.crop_mode == 'metric':
                s = prepare_grid_sample(pair.partial, pair.full, size, c.crop_m, prior, c.prior,
                                        rng, res, c.target, c.potential_sigma_m)
                t = lambda a: torch.from_numpy(np.asarray(a, np.float32))[None]  # noqa: E731
                b = make_grid_coupling(t(s.partial), t(s.target), t(s.prior),
                                       t(s.seen_any)[:, None], t(s.frozen)[:, None], c.kind,
                                       c.prior_lambda, c.noise_std, c.source_std, gen)
                unknown = torch.from_numpy(~s.seen_any)[None, None]
            else:
                s = prepare_sample(pair.partial, pair.full, size, c.crop_expand, prior, c.prior,
                                   rng, res)
                t = lambda a: torch.from_numpy(np.asarray(a, np.float32))[None]  # noqa: E731
                b = make_coupling(t(s.partial), t(s.full), t(s.prior), c.kind, c.prior_lambda,
                                  c.noise_std, c.source_std, c.dilate_cells, gen)
                unknown = b.gamma[:, :1] < 0.5
            with torch.no_grad():
                v = model(b.x0, torch.zeros(1), b.cond)
            goal = b.x1 - b.x0
            um = unknown.expand_as(goal).clone()
            um[:, :K0] = False
            if um.any():
                se_m.append(float(((v - goal)[um] ** 2).mean()))
                se_z.append(float((goal[um] ** 2).mean()))
            # two draws of the source noise
            sm = SemanticMap(pair.partial.astype(np.float32), pair.geometry, ds.categories)
            r = im.imagine(sm, ds.categories.names[0], n_steps=args.n_steps, n_samples=2)
            if r.samples:
                a_, b_ = r.samples[0][K0:], r.samples[1][K0:]
                unk = ~pair.partial.any(axis=0)
                xa, xb = a_[:, unk].ravel(), b_[:, unk].ravel()
                if xa.std() > 0 and xb.std() > 0:
                    corr.append(float(np.corrcoef(xa, xb)[0, 1]))
                else:
                    corr.append(1.0 if np.allclose(xa, xb) else 0.0)
                agree.append(float(np.mean([np.argmax(a_[k]) == np.argmax(b_[k])
                                            for k in range(a_.shape[0])])))
        print(f'| {path} | {np.mean(se_m):.5f} | {np.mean(se_z):.5f} | '
              f'{np.mean(se_m) / np.mean(se_z):.3f} | {np.mean(corr):.2f} | {np.mean(agree):.2f} |')
    return 0


def ranking_breakdown(imaginer, ds, max_samples: int) -> dict:
    """Mean AUROCs of ``imaginer``'s target channel over three cell sets (module docstring)
    and the share of target cells inside its window, over the (map, category) pairs whose
    category is in the house but unobserved."""
    from goal_core.imagination.crop import extract, metric_window, resize
    from goal_core.imagination.data import grid_side_cells
    from goal_core.imagination.evaluate import auroc
    from goal_core.maps import FIRST_CATEGORY_CHANNEL as K0, SemanticMap
    cats = ds.categories
    rows = {'pixels': [], 'house_in_window': [], 'house': [], 'targets_in_window': []}
    for i in range(min(max_samples, len(ds))):
        pair = ds[i]
        observed = pair.partial.any(axis=0)
        if not observed.any():
            continue
        targets = [k for k in range(len(cats)) if pair.full[K0 + k].any()
                   and not pair.partial[K0 + k].any()]
        if not targets:
            continue
        res = pair.geometry.resolution_m
        side = grid_side_cells(imaginer.crop_m, res, imaginer.size)
        win = metric_window(observed, side)
        inside = extract(np.ones((1,) + observed.shape, bool), win)[0]
        in_window = np.zeros_like(observed)
        r0, c0 = max(win.top, 0), max(win.left, 0)
        in_window[r0:win.top + side, c0:win.left + side] = True
        house = pair.full.any(axis=0) & ~observed
        sm = SemanticMap(pair.partial.astype(np.float32), pair.geometry, cats)
        per_target = not hasattr(imaginer, 'model')
        out = None if per_target else imaginer.imagine(sm, cats.names[targets[0]]).imagined.data
        unknown_px = ~resize(extract(observed[None], win), imaginer.size)[0] \
            & resize(inside[None], imaginer.size)[0]
        for k in targets:
            ch = K0 + k
            prob = (imaginer.imagine(sm, cats.names[k]).target_prob if per_target
                    else np.clip(out[ch], 0.0, 1.0))
            label = pair.full[ch]
            # on the model grid: one value per pixel (the maximum over its bin)
            prob_px = resize(extract(prob[None], win), imaginer.size)[0]
            label_px = resize(extract(label[None], win), imaginer.size)[0]
            rows['pixels'].append(auroc(prob_px[unknown_px], label_px[unknown_px]))
            sel = house & in_window
            rows['house_in_window'].append(auroc(prob[sel], label[sel]))
            rows['house'].append(auroc(prob[house], label[house]))
            rows['targets_in_window'].append(label[sel].sum() / max(1, label[house].sum()))
    return {k: float(np.nanmean(v)) if v else float('nan') for k, v in rows.items()} | \
        {'pairs': len(rows['house'])}


class FarFromSeen:
    """A yardstick scorer: an unobserved cell scores ``1 - exp(-d / 3 m)``, d = metres to
    the nearest observed free cell (farther from what was seen = likelier)."""

    def __init__(self, crop_m: float, size: int):
        self.crop_m, self.size = crop_m, size
        self._last = (None, None)        # the same map for every target: computed once

    def imagine(self, partial, target):
        from types import SimpleNamespace
        from scipy import ndimage
        from goal_core.maps import FREE_CHANNEL
        if self._last[0] is not partial:
            free = partial.data[FREE_CHANNEL] > 0
            d = ndimage.distance_transform_edt(~free) * partial.geometry.resolution_m
            prob = (1.0 - np.exp(-d / 3.0)) * ~(partial.data.max(axis=0) > 0)
            self._last = (partial, SimpleNamespace(target_prob=prob.astype(np.float32)))
        return self._last[1]


def ranking_table(ds, paths, max_samples: int) -> int:
    from goal_core.imagination.imagine import Imaginer, PriorOnlyImaginer
    print('| method | pairs | AUROC window pixels | AUROC house in window | AUROC house '
          '(metric) | targets in window |')
    print('|---|---|---|---|---|---|')
    methods = [(p, Imaginer.from_checkpoint(p)) for p in paths]
    if methods:
        prior = PriorOnlyImaginer()
        prior.crop_m, prior.size = methods[0][1].crop_m, methods[0][1].size
        methods.append(('prior field (lambda x p_LLM)', prior))
        methods.append(('far from observed free space (yardstick)',
                        FarFromSeen(prior.crop_m, prior.size)))
    for name, im in methods:
        r = ranking_breakdown(im, ds, max_samples)
        print(f"| {name} | {r['pairs']} | {r['pixels']:.3f} | {r['house_in_window']:.3f} | "
              f"{r['house']:.3f} | {r['targets_in_window']:.3f} |")
    return 0


if __name__ == '__main__':
    sys.exit(main())
