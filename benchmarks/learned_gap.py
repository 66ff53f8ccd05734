"""Where learned mode loses episodes that gt mode wins: per target category, from records.

Reads two folders of ObjectNav episode records (``goal eval`` writes one JSON per episode
under ``<out>/<policy>/episodes``), pairs the episodes both hold, and prints per target
category: episodes, success in each mode, episodes in which the target was ever detected
(``first_seen_step``), and the episodes gt mode won and learned mode lost, by how they
ended (out of steps without a detection, out of steps after one, a stop elsewhere).

    .venv/bin/python benchmarks/learned_gap.py \\
        --gt benchmarks/results/objectnav_v6/test_gt/frontier \\
        --learned benchmarks/results/objectnav_v6/test_learned/frontier
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path


def load_records(folder: str) -> dict:
    """{episode_id: record} of every ``*.json`` under ``folder`` (or its ``episodes/``)."""
    root = Path(folder)
    if (root / 'episodes').is_dir():
        root = root / 'episodes'
    out = {}
    for path in sorted(root.glob('*.json')):
        rec = json.loads(path.read_text())
        out[rec['episode_id']] = rec
    if not out:
        raise SystemExit(f'no episode records under {folder}')
    return out


def seen(rec: dict) -> bool:
    step = rec.get('first_seen_step')
    return step is not None and step >= 0


def lost_how(rec: dict) -> str:
    if rec['called_stop']:
        return 'stop elsewhere'
    return 'steps, detected' if seen(rec) else 'steps, never detected'


def gap_table(gt: dict, learned: dict):
    """(rows per category, totals): dicts of counts over the paired episodes."""
    rows = defaultdict(lambda: defaultdict(int))
    for eid in sorted(set(gt) & set(learned)):
        g, lr = gt[eid], learned[eid]
        r = rows[g['target']]
        r['n'] += 1
        r['gt_sr'] += bool(g['success'])
        r['learned_sr'] += bool(lr['success'])
        r['gt_seen'] += seen(g)
        r['learned_seen'] += seen(lr)
        if g['success'] and not lr['success']:
            r[lost_how(lr)] += 1
    total = defaultdict(int)
    for r in rows.values():
        for k, v in r.items():
            total[k] += v
    return dict(rows), total


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--gt', required=True, help='records of the gt-mode run (one policy)')
    p.add_argument('--learned', required=True, help='records of the learned-mode run')
    args = p.parse_args()
    rows, total = gap_table(load_records(args.gt), load_records(args.learned))
    kinds = ('steps, never detected', 'steps, detected', 'stop elsewhere')
    print(f"{total['n']} paired episodes: gt SR {100 * total['gt_sr'] / total['n']:.1f} %, "
          f"learned SR {100 * total['learned_sr'] / total['n']:.1f} %\n")
    print('| target | episodes | gt wins | learned wins | gt detected | learned detected | '
          'gt won, learned lost: ' + ' / '.join(kinds) + ' |')
    print('|---|---:|---:|---:|---:|---:|---|')
    order = sorted(rows, key=lambda c: (rows[c]['learned_sr'] - rows[c]['gt_sr'], c))
    for c in order + ['all']:
        r = total if c == 'all' else rows[c]
        name = '**all**' if c == 'all' else c
        print(f"| {name} | {r['n']} | {r['gt_sr']} | {r['learned_sr']} | {r['gt_seen']} | "
              f"{r['learned_seen']} | " + ' / '.join(str(r[k]) for k in kinds) + ' |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
