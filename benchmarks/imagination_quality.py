"""Imagination quality on held-out houses (TEST seeds, never used for training or tuning).

For every partial map and every category that is present in the house but has no
observed cell, each method proposes a waypoint (argmax of its target channel; no
waypoint when not confident) and scores the unobserved cells. Reported per category and
overall: the median distance from the waypoint to the nearest true cell of the target
(over confident proposals), hit rates within 1 m and 2 m (over all pairs; no waypoint
counts as a miss), the confident rate, the same for the plain argmax whatever its
value ("argmax", i.e. without the confidence threshold) and the AUROC of the target channel over the
unobserved cells of the house. Methods: GOAL, GOAL w/o LLM, independent coupling (the
shipped checkpoints that exist) and the prior field alone; plus the yardstick
``random_in_house`` (a random unobserved cell of the *true* house: it knows the house's
extent, so it is a reference for "somewhere in the house", not a method).

    .venv/bin/python benchmarks/imagination_quality.py --houses 20 --n-steps 32
    .venv/bin/python benchmarks/imagination_quality.py --steps-sweep 1,2,4,8,16,32,96 --methods goal
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from goal_core.maps import FIRST_CATEGORY_CHANNEL, SemanticMap  # noqa: E402

REFERENCE = 'random_in_house'   # yardstick: a random unobserved cell of the true house
REFERENCE_SEED = 20261213
MODELS = {'goal': 'models/imagination_goal.pt',
          'goal_no_llm': 'models/imagination_goal_no_llm.pt',
          'independent_coupling': 'models/imagination_independent.pt'}


def build_test_set(out_dir: str, houses: int, samples: int):
    from goal_core.seeds import split_seeds
    from goal_core.world.dataset import build_dataset, open_dataset
    build_dataset(out_dir, split_seeds('test', houses), samples, ['square', 'egocentric'],
                  split='test')
    return open_dataset(out_dir)


def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve (ties count half); nan when one class is absent."""
    from scipy.stats import rankdata
    pos = labels.sum()
    neg = labels.size - pos
    if pos == 0 or neg == 0:
        return float('nan')
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * neg))


def nearest_distance_m(cell, target_mask: np.ndarray, res: float) -> float:
    rows, cols = np.nonzero(target_mask)
    return float(np.sqrt(((rows - cell[0]) ** 2 + (cols - cell[1]) ** 2).min()) * res)


def load_methods(names, n_steps: int, extra=None, smoothing_m=None, overrides=None):
    """``extra``: {name: checkpoint path} of further models (e.g. a run's best.pt);
    ``smoothing_m``: {name or '*': waypoint_smoothing_m} of learned methods (else the file's);
    ``overrides``: {name: {ImaginationConfig field or 'draws': value as text}}."""
    from goal_core.imagination.imagine import Imaginer, PriorOnlyImaginer
    from goal_core.assets import find_asset
    out = {}
    for name in names:
        if extra and name in extra:
            out[name] = Imaginer.from_checkpoint(extra[name])
            out[name].cfg.n_steps = n_steps
            continue
        if name == 'prior_only':
            out[name] = PriorOnlyImaginer()
            continue
        if name == REFERENCE:
            out[name] = None
            continue
        try:
            path = find_asset(MODELS[name])
        except FileNotFoundError:
            print(f'(skipping {name}: {MODELS[name]} not found)', file=sys.stderr)
            continue
        out[name] = Imaginer.from_checkpoint(path)    # keeps the file's calibrated threshold
        out[name].cfg.n_steps = n_steps
    for name, m in out.items():
        sigma = smoothing_m.get(name, smoothing_m.get('*')) if smoothing_m else None
        if sigma is not None and m is not None and hasattr(m, 'cfg'):
            m.cfg.waypoint_smoothing_m = sigma
    for name, fields in (overrides or {}).items():
        m = out.get(name)
        if m is None or not hasattr(m, 'cfg'):
            raise SystemExit(f'--cfg {name}: not a learned method in --methods')
        for field, value in fields.items():
            if field == 'draws':
                m.card_samples_per_call = int(value)
            elif not hasattr(m.cfg, field):
                raise SystemExit(f'--cfg {name}: ImaginationConfig has no field {field!r}')
            else:
                setattr(m.cfg, field, type(getattr(m.cfg, field))(value))
    return out


def evaluate(dataset, methods, n_steps: int, max_samples: int = None):
    """rows: dicts(method, category, dist_m or None, hit1, hit2, auroc)."""
    from goal_core.imagination.imagine import _waypoint
    rows, timing = [], defaultdict(list)
    cats = dataset.categories
    n = len(dataset) if max_samples is None else min(max_samples, len(dataset))
    for i in range(n):
        pair = dataset[i]
        partial = SemanticMap(pair.partial.astype(np.float32), pair.geometry, cats)
        full = pair.full
        unknown = ~pair.partial.any(axis=0)
        house = full.any(axis=0) & unknown
        res = pair.geometry.resolution_m
        targets = [k for k in range(len(cats))
                   if full[FIRST_CATEGORY_CHANNEL + k].any()
                   and not pair.partial[FIRST_CATEGORY_CHANNEL + k].any()]
        if not targets or not pair.partial.any():
            continue
        for name, m in methods.items():
            imagined = None
            if name == REFERENCE:
                rows.extend(_reference_rows(i, targets, cats, full, house, res))
                continue
            for k in targets:
                ch = FIRST_CATEGORY_CHANNEL + k
                t0 = time.monotonic()
                if name == 'prior_only' or imagined is None:
                    r = m.imagine(partial, cats.names[k], n_steps=n_steps)
                    timing[name].append(time.monotonic() - t0)
                    if name != 'prior_only':
                        imagined = r
                        base_thr = m.cfg.waypoint_threshold
                if name != 'prior_only':
                    prob = np.clip(imagined.imagined.data[ch], 0, 1)
                    thr = base_thr
                else:
                    prob, thr = r.target_prob, m.threshold
                sigma_m = getattr(getattr(m, 'cfg', None), 'waypoint_smoothing_m', 0.0)
                if sigma_m > 0:   # the Imaginer's own waypoint rule (imagine._waypoint)
                    cell, _ = _waypoint(prob, 0.0, sigma_m / res, unknown)
                    cell = cell or divmod(int(np.argmax(prob)), prob.shape[1])
                else:
                    cell = divmod(int(np.argmax(prob)), prob.shape[1])
                top = float(prob[cell])
                ok = top >= thr and top > 0
                d_forced = nearest_distance_m(cell, full[ch], res) if top > 0 else None
                d = d_forced if ok else None
                rows.append({'method': name, 'sample': i, 'category': cats.names[k], 'dist_m': d,
                             'top': top,
                             'dist_forced_m': d_forced,
                             'hit1': bool(ok and d <= 1.0), 'hit2': bool(ok and d <= 2.0),
                             'auroc': auroc(prob[house], full[ch][house])})
    return rows, {k: float(np.mean(v)) for k, v in timing.items()}


def _reference_rows(i, targets, cats, full, house, res):
    """A uniformly random unobserved cell of the TRUE house (seeded by the sample index).

    Not a method (it knows the house's extent): a yardstick for how much better than
    'somewhere in the house' a proposal is. Its target channel is flat, so AUROC = 0.5."""
    rng = np.random.default_rng([REFERENCE_SEED, i])
    cells = np.argwhere(house)
    out = []
    for k in targets:
        ch = FIRST_CATEGORY_CHANNEL + k
        cell = tuple(cells[rng.integers(len(cells))])
        d = nearest_distance_m(cell, full[ch], res)
        out.append({'method': REFERENCE, 'sample': i, 'category': cats.names[k], 'dist_m': d,
                    'top': 1.0,
                    'dist_forced_m': d, 'hit1': d <= 1.0, 'hit2': d <= 2.0, 'auroc': 0.5})
    return out


def _forced_hit(r, metres) -> bool:
    """The argmax waypoint (whatever its value) lies within ``metres`` of the target."""
    return r['dist_forced_m'] is not None and r['dist_forced_m'] <= metres


def summarise(rows, key=None):
    groups = defaultdict(list)
    for r in rows:
        groups[(r['method'], r[key] if key else 'all')].append(r)
    out = {}
    for g, rs in groups.items():
        ds = [r['dist_m'] for r in rs if r['dist_m'] is not None]
        au = [r['auroc'] for r in rs if not np.isnan(r['auroc'])]
        df = [r['dist_forced_m'] for r in rs if r['dist_forced_m'] is not None]
        out[g] = {'n': len(rs), 'median_dist_m': float(np.median(ds)) if ds else float('nan'),
                  'median_forced_m': float(np.median(df)) if df else float('nan'),
                  'hit1_forced': float(np.mean([_forced_hit(r, 1.0) for r in rs])),
                  'hit2_forced': float(np.mean([_forced_hit(r, 2.0) for r in rs])),
                  'hit1': float(np.mean([r['hit1'] for r in rs])),
                  'hit2': float(np.mean([r['hit2'] for r in rs])),
                  'confident': len(ds) / len(rs),
                  'auroc': float(np.mean(au)) if au else float('nan')}
    return out


def calibration(rows, thresholds=(0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)):
    """Per method and threshold: share of pairs that would be confident, and hit@2m
    among those (tune on VAL seeds only)."""
    lines = ['| method | threshold | confident | hit@2m among confident |', '|---|---|---|---|']
    for m in sorted({r['method'] for r in rows}):
        if m == REFERENCE:
            continue
        rs = [r for r in rows if r['method'] == m and r['dist_forced_m'] is not None]
        for t in thresholds:
            conf = [r for r in rs if r['top'] >= t]
            prec = np.mean([r['dist_forced_m'] <= 2.0 for r in conf]) if conf else float('nan')
            lines.append(f'| {m} | {t} | {len(conf) / max(1, len(rs)):.2f} | {prec:.3f} |')
    return '\n'.join(lines)


PAIRED_METRICS = {
    'argmax hit@1m': lambda r: float(_forced_hit(r, 1.0)),
    'argmax hit@2m': lambda r: float(_forced_hit(r, 2.0)),
    'hit@2m (thresholded)': lambda r: float(r['hit2']),
    'AUROC': lambda r: r['auroc'],
}


def paired_differences(rows, methods, baseline='prior_only', reps=2000, seed=0):
    """Method minus baseline on the same (map, category) pairs, with a 95% bootstrap CI that
    resamples whole maps (pairs of one map are not independent)."""
    by = defaultdict(dict)
    for r in rows:
        by[r['method']][(r['sample'], r['category'])] = r
    lines = [f'| method | metric | method | {baseline} | difference [95% CI] |',
             '|---|---|---|---|---|']
    rng = np.random.default_rng(seed)
    for m in methods:
        if m not in by or baseline not in by:
            continue
        keys = sorted(set(by[m]) & set(by[baseline]))
        samples = np.array([k[0] for k in keys])
        maps = np.unique(samples)
        for name, fn in PAIRED_METRICS.items():
            a = np.array([fn(by[m][k]) for k in keys], float)
            b = np.array([fn(by[baseline][k]) for k in keys], float)
            ok = ~(np.isnan(a) | np.isnan(b))
            a, b, smp = a[ok], b[ok], samples[ok]
            per_map = {s: np.flatnonzero(smp == s) for s in maps}
            diffs = []
            for _ in range(reps):
                idx = np.concatenate([per_map[s] for s in rng.choice(maps, len(maps))])
                diffs.append(a[idx].mean() - b[idx].mean())
            lo, hi = np.percentile(diffs, [2.5, 97.5])
            lines.append(f'| {m} | {name} | {a.mean():.3f} | {b.mean():.3f} | '
                         f'{a.mean() - b.mean():+.3f} [{lo:+.3f}, {hi:+.3f}] |')
    return '\n'.join(lines)


def markdown(summary, title):
    lines = [f'### {title}', '',
             '| method | group | pairs | median dist (m) | hit@1m | hit@2m | confident | '
             'AUROC | argmax median (m) | argmax hit@1m | argmax hit@2m |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for (m, g), s in sorted(summary.items(), key=lambda kv: (kv[0][1] != 'all', kv[0][1], kv[0][0])):
        lines.append(f"| {m} | {g} | {s['n']} | {s['median_dist_m']:.2f} | {s['hit1']:.3f} | "
                     f"{s['hit2']:.3f} | {s['confident']:.2f} | {s['auroc']:.3f} | "
                     f"{s['median_forced_m']:.2f} | {s['hit1_forced']:.3f} | "
                     f"{s['hit2_forced']:.3f} |")
    return '\n'.join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--data', default='data/imagination/test_bench',
                    help='test-split dataset dir (built from TEST seeds if missing)')
    ap.add_argument('--houses', type=int, default=20)
    ap.add_argument('--samples-per-house', type=int, default=2)
    ap.add_argument('--max-samples', type=int, default=None)
    ap.add_argument('--methods',
                    default='goal,goal_no_llm,independent_coupling,prior_only,' + REFERENCE)
    ap.add_argument('--n-steps', type=int, default=32)
    ap.add_argument('--steps-sweep', default='', help='e.g. 1,2,4,8,16,32,96 (overall only)')
    ap.add_argument('--json', help='write all numbers here')
    ap.add_argument('--calibrate', action='store_true',
                    help='also print confident share / precision per threshold (use --data on val)')
    ap.add_argument('--threads', type=int, default=1)
    ap.add_argument('--checkpoint', action='append', default=[], metavar='NAME=PT',
                    help='also score this weights file under NAME (add NAME to --methods)')
    ap.add_argument('--smoothing-m', action='append', default=[], metavar='[NAME=]SIGMA',
                    help="the waypoint rule's Gaussian sigma in m (ImaginationConfig."
                         "waypoint_smoothing_m) for method NAME, or for every learned method; "
                         "default: each file's own")
    ap.add_argument('--cfg', action='append', default=[], metavar='NAME:FIELD=VALUE',
                    help='set an ImaginationConfig field of method NAME (e.g. goal_tta:'
                         'test_time_transforms=8); FIELD draws = noise draws averaged per call')
    ap.add_argument('--baselines', default='prior_only',
                    help='comma list: paired differences of every method against each')
    args = ap.parse_args(argv)
    extra = dict(c.split('=', 1) for c in args.checkpoint)
    smoothing = {}
    for item in args.smoothing_m:
        name, _, sigma = item.rpartition('=')
        smoothing[name or '*'] = float(sigma)
    args.smoothing_m = smoothing
    overrides = defaultdict(dict)
    for item in args.cfg:
        name, _, setting = item.partition(':')
        field, _, value = setting.partition('=')
        if not (name and field and value):
            raise SystemExit(f'--cfg wants NAME:FIELD=VALUE, not {item!r}')
        overrides[name][field] = value
    args.overrides = overrides
    from goal_core.threads import limit_threads
    limit_threads(args.threads)
    if Path(args.data, 'manifest.json').exists():
        from goal_core.world.dataset import open_dataset
        ds = open_dataset(args.data)
        if ds.manifest.get('split') not in ('test', 'val'):
            raise SystemExit(f'{args.data} is neither a test- nor a val-split dataset '
                             f'(training houses must not be benchmarked)')
    else:
        ds = build_test_set(args.data, args.houses, args.samples_per_house)
    names = [m for m in args.methods.split(',') if m]
    result = {'machine': 'CPU (2 cores, shared)', 'samples': len(ds)}
    if args.steps_sweep:
        print('| method | n steps | pairs | argmax median (m) | argmax hit@2m | confident | '
              'hit@2m (thresholded) | AUROC | s / imagination |')
        print('|---|---|---|---|---|---|---|---|---|')
        for n in [int(x) for x in args.steps_sweep.split(',')]:
            methods = load_methods(names, n, extra, args.smoothing_m, args.overrides)
            rows, timing = evaluate(ds, methods, n, args.max_samples)
            for (m, _), s in summarise(rows).items():
                print(f"| {m} | {n} | {s['n']} | {s['median_forced_m']:.2f} | {s['hit2_forced']:.3f} | "
                      f"{s['confident']:.2f} | {s['hit2']:.3f} | {s['auroc']:.3f} | "
                      f"{timing.get(m, float('nan')):.2f} |")
                result[f'{m}@{n}'] = {**s, 's_per_imagination': timing.get(m)}
            sys.stdout.flush()
    else:
        methods = load_methods(names, args.n_steps, extra, args.smoothing_m, args.overrides)
        rows, timing = evaluate(ds, methods, args.n_steps, args.max_samples)
        overall, per_cat = summarise(rows), summarise(rows, 'category')
        split = getattr(ds, 'manifest', {}).get('split', 'test')
        print(f'Imagination quality: {len(ds)} {split}-seed partial maps, n_steps={args.n_steps}, '
              f'CPU (2 cores, shared)\n')
        print(markdown(overall, 'overall'))
        print()
        print(markdown(per_cat, 'per category'))
        for base in args.baselines.split(','):
            if base in names:
                print(f'\n### against {base} (paired bootstrap over maps)\n')
                print(paired_differences(rows, [m for m in names if m != base], base))
        if args.calibrate:
            print('\n### threshold calibration\n')
            print(calibration(rows))
        print('\nmean seconds per imagination: ' +
              ', '.join(f'{k} {v:.2f}' for k, v in timing.items()))
        result.update({'n_steps': args.n_steps, 'overall': {k[0]: v for k, v in overall.items()},
                       'per_category': {f'{k[0]}/{k[1]}': v for k, v in per_cat.items()},
                       'timing_s': timing})
    if args.json:
        from goal_core.atomic import atomic_write_json
        atomic_write_json(args.json, result)
    return 0


if __name__ == '__main__':
    sys.exit(main())
