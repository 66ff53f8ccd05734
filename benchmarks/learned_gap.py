"""Where learned mode loses episodes that gt mode wins: per target category, from records.

Reads two folders of ObjectNav episode records (``goal eval`` and ``benchmarks/objectnav.py``
write one JSON per episode under ``<out>/<policy>/episodes``; ``goal_core.eval.records``),
pairs the episodes both hold, and prints the paired SR and SPL difference (learned minus gt,
paired bootstrap) and, per target category: episodes, successes in each mode, episodes in
which the target was ever detected (``first_seen_step``), and the episodes gt mode won and
learned mode lost, by how they ended (out of steps without a detection, out of steps after
one, a stop elsewhere). Any two runs of the same episodes can be compared this way
(``--labels`` names them).

    .venv/bin/python benchmarks/learned_gap.py \\
        --gt benchmarks/results/objectnav_v6/test_gt/frontier \\
        --learned benchmarks/results/objectnav_v6/test_learned/frontier
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

KINDS = ('steps, never detected', 'steps, detected', 'stop elsewhere')


def records_by_id(folder: str) -> dict:
    """{episode_id: EpisodeRecord} of ``folder`` (a policy's output, holding ``episodes/``)."""
    from goal_core.eval.records import load_records
    out = {r.episode_id: r for r in load_records(folder)}
    if not out:
        raise SystemExit(f'no episode records under {folder}/episodes')
    return out


def lost_how(rec) -> str:
    if rec.called_stop:
        return KINDS[2]
    return KINDS[1] if rec.first_seen_step is not None else KINDS[0]


def gap_table(gt: dict, learned: dict):
    """(rows per category, totals): dicts of counts over the paired episodes."""
    rows = defaultdict(lambda: defaultdict(int))
    for eid in sorted(set(gt) & set(learned)):
        g, lr = gt[eid], learned[eid]
        r = rows[g.target]
        r['n'] += 1
        r['gt_sr'] += bool(g.success)
        r['learned_sr'] += bool(lr.success)
        r['gt_seen'] += g.first_seen_step is not None
        r['learned_seen'] += lr.first_seen_step is not None
        if g.success and not lr.success:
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
    p.add_argument('--labels', default='gt,learned', help='names of the two runs in the tables')
    args = p.parse_args()
    from goal_core.eval.metrics import paired_difference
    a, b = args.labels.split(',')
    gt, learned = records_by_id(args.gt), records_by_id(args.learned)
    rows, total = gap_table(gt, learned)
    ids = sorted(set(gt) & set(learned))
    n = total['n']
    print(f"{n} paired episodes: {a} SR {100 * total['gt_sr'] / n:.1f} %, "
          f"{b} SR {100 * total['learned_sr'] / n:.1f} %")
    for metric in ('success', 'spl'):
        d = paired_difference([float(getattr(learned[i], metric)) for i in ids],
                              [float(getattr(gt[i], metric)) for i in ids])
        name = 'SR' if metric == 'success' else 'SPL'
        print(f'{name} {b} - {a}: {d.fmt(100)} points (paired bootstrap 95 % CI)')
    print(f'\n| target | episodes | {a} wins | {b} wins | {a} detected | {b} detected | '
          f'{a} won, {b} lost: ' + ' / '.join(KINDS) + ' |')
    print('|---|---:|---:|---:|---:|---:|---|')
    order = sorted(rows, key=lambda c: (rows[c]['learned_sr'] - rows[c]['gt_sr'], c))
    for c in order + ['all']:
        r = total if c == 'all' else rows[c]
        name = '**all**' if c == 'all' else c
        print(f"| {name} | {r['n']} | {r['gt_sr']} | {r['learned_sr']} | {r['gt_seen']} | "
              f"{r['learned_seen']} | " + ' / '.join(str(r[k]) for k in KINDS) + ' |')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
