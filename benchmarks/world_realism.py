"""Realism of the procedural houses next to the LLM spatial priors.

Over N generated houses (TEST seeds; the generator was never tuned on them) it reports

* per category: share of houses that contain it, mean instances per house;
* directed nearest-neighbour distances d(a -> b): for every instance of a, the xy distance
  between box centres to the nearest instance of b in the same house, pooled over houses,
  median. Asymmetric on purpose: chairs sit by tables (d(chair -> table) small) while a table
  need not have a chair, toilets by sinks while kitchen sinks have no toilet;
* the Spearman rank correlation, over all category pairs seen in at least 20 houses, between
  the symmetric distance (mean of both directions' medians) and each LLM's distance matrix
  in ``shared/data/llm_priors/`` (``config/priors/`` in an install).

    .venv/bin/python benchmarks/world_realism.py --houses 500 > realism.md
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from goal_core.categories import MP3D21  # noqa: E402
from goal_core.seeds import split_seeds  # noqa: E402
from goal_core.world.house import generate_house  # noqa: E402

PAIRS = (('chair', 'table'), ('toilet', 'sink'), ('cushion', 'sofa'), ('cushion', 'bed'),
         ('chest_of_drawers', 'bed'), ('towel', 'sink'), ('towel', 'bathtub'), ('towel', 'shower'),
         ('stool', 'counter'), ('sink', 'counter'), ('tv_monitor', 'sofa'), ('table', 'sofa'),
         ('bathtub', 'toilet'), ('bed', 'toilet'), ('sofa', 'bed'), ('gym_equipment', 'bed'))
PRIOR_DIRS = (Path('/work/shared/data/llm_priors'),
              Path(__file__).resolve().parent.parent / 'config' / 'priors')


def collect(seeds):
    """(presence counts, instance counts, directed distance lists, houses per pair)."""
    present = defaultdict(int)
    count = defaultdict(int)
    dist = defaultdict(list)
    pair_houses = defaultdict(int)
    for seed in seeds:
        scene = generate_house(seed)
        by = defaultdict(list)
        for o in scene.objects:
            by[o.category].append(np.array(o.center[:2]))
        for c, pts in by.items():
            present[c] += 1
            count[c] += len(pts)
        for a, pa in by.items():
            for b, pb in by.items():
                if a == b:
                    continue
                pb_arr = np.array(pb)
                for p in pa:
                    dist[a, b].append(float(np.min(np.linalg.norm(pb_arr - p, axis=1))))
                pair_houses[a, b] += 1
    return present, count, dist, pair_houses


def load_priors():
    for d in PRIOR_DIRS:
        files = sorted(d.glob('mp3d21_*.json')) if d.exists() else []
        if files:
            out = {}
            for f in files:
                doc = json.loads(f.read_text())
                if list(doc.get('categories', [])) == list(MP3D21) and 'distance_m' in doc:
                    out[doc.get('llm', f.stem)] = np.array(doc['distance_m'], dtype=float)
            return out
    return {}


def main(argv=None) -> int:
    from scipy.stats import spearmanr
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--houses', type=int, default=500)
    ap.add_argument('--split', default='test', choices=('val', 'test'))
    ap.add_argument('--min-houses', type=int, default=20, help='pairs seen in fewer are left out')
    args = ap.parse_args(argv)
    seeds = list(split_seeds(args.split, args.houses))
    present, count, dist, pair_houses = collect(seeds)
    priors = load_priors()
    n = len(seeds)
    med = {k: float(np.median(v)) for k, v in dist.items()}

    print(f'Realism over {n} generated houses ({args.split} seeds {seeds[0]}..{seeds[-1]}).\n')
    print('| category | houses with it | instances per house |')
    print('|---|---|---|')
    for c in MP3D21:
        print(f'| {c} | {100 * present[c] / n:.0f}% | {count[c] / n:.2f} |')

    names = list(priors)
    print('\nMedian nearest-neighbour distance (m, box centres in xy), both directions, '
          'next to the LLM priors (symmetric by construction):\n')
    print('| a | b | d(a -> b) | d(b -> a) | ' + ' | '.join(names) + ' |')
    print('|---|---|---|---|' + '---|' * len(names))
    for a, b in PAIRS:
        ia, ib = MP3D21.index(a), MP3D21.index(b)
        ab = f'{med[a, b]:.2f}' if (a, b) in med else 'n/a'
        ba = f'{med[b, a]:.2f}' if (b, a) in med else 'n/a'
        llm = ' | '.join(f'{priors[k][ia, ib]:.2f}' for k in names)
        print(f'| {a} | {b} | {ab} | {ba} | {llm} |')

    pairs = [(i, j) for i in range(len(MP3D21)) for j in range(i + 1, len(MP3D21))
             if pair_houses[MP3D21[i], MP3D21[j]] >= args.min_houses]
    ours = np.array([(med[MP3D21[i], MP3D21[j]] + med[MP3D21[j], MP3D21[i]]) / 2
                     for i, j in pairs])
    print(f'\nSpearman rank correlation over {len(pairs)} category pairs seen in '
          f'>= {args.min_houses} houses (symmetric distance = mean of both directions):\n')
    print('| LLM prior | Spearman rho | p-value |')
    print('|---|---|---|')
    for k in names:
        rho, p = spearmanr(ours, [priors[k][i, j] for i, j in pairs])
        print(f'| {k} | {rho:.3f} | {p:.1e} |')
    if len(names) > 1:
        a, b = priors[names[0]], priors[names[1]]
        rho, _ = spearmanr([a[i, j] for i, j in pairs], [b[i, j] for i, j in pairs])
        print(f'| (for scale: {names[0]} vs {names[1]}) | {rho:.3f} | |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
