"""ObjectNav records split by whether the point rule can detect the target at all.

The point rules (gt and learned modes, ``goal_core.agent.detection``) need
``min_points_per_cell`` (5) distinct 5 cm voxels in one map cell's column inside the
0.85 m band. An object with a shorter in-band extent (a cushion on a sofa, clothes on a
bed, a towel hung mostly above the band) is never detected from points, so its episodes
cannot be won in those modes by any policy; the 2-D mode detects it once a ray reaches it.
This script measures how many episodes of a set that concerns and tabulates SR and SPL
on both parts, per mode and policy, from the committed per-episode records.

Usage::

    .venv/bin/python benchmarks/objectnav_detectability.py \\
        --set benchmarks/results/objectnav_v5/test_episodes_300_48m.json --limit 150 \\
        --runs benchmarks/results/objectnav_v6/test_gt benchmarks/results/objectnav_v6/test_gt2d \\
        --out benchmarks/results/objectnav_test_detectability.md
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from goal_core.agent.detection import (DetectionConfig, column_levels,  # noqa: E402
                                       instance_detectable)
from goal_core.atomic import atomic_write_text  # noqa: E402
from goal_core.eval.world import load_scene_spec  # noqa: E402


def target_levels(spec: str, target: str, cfg: DetectionConfig = DetectionConfig()) -> int:
    """Most voxel levels any instance of ``target`` in the scene can put into one column."""
    scene = load_scene_spec(spec)
    best = 0
    for obj in scene.objects:
        if obj.category != target:
            continue
        bottom = obj.center[2] - obj.size[2] / 2.0
        if instance_detectable(bottom, cfg):
            best = max(best, column_levels(bottom, bottom + obj.size[2], cfg))
    return best


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--set', type=Path, required=True, help='episode set JSON')
    p.add_argument('--limit', type=int, default=None, help='first N episodes of the set')
    p.add_argument('--runs', type=Path, nargs='+', required=True,
                   help='mode folders holding <policy>/episodes/*.json')
    p.add_argument('--out', type=Path, default=None, help='also write the table here')
    args = p.parse_args(argv)
    doc = json.loads(args.set.read_text())
    episodes = doc['episodes'][:args.limit] if args.limit else doc['episodes']
    need = DetectionConfig().min_points_per_cell
    levels = {}
    for k, e in enumerate(episodes):
        ep = e['episode']
        levels[ep['episode_id']] = target_levels(e['spec'], ep['target'])
        if (k + 1) % 25 == 0:
            print(f'{k + 1}/{len(episodes)} scenes', file=sys.stderr, flush=True)
    hard = sorted(i for i, v in levels.items() if v < need)
    targets = {e['episode']['episode_id']: e['episode']['target'] for e in episodes}
    lines = [
        f'# ObjectNav episodes the point rule can never win ({args.set.name}, '
        f'{len(episodes)} episodes)', '',
        f'An episode is *point-detectable* when some instance of its target spans at least '
        f'{need} voxel levels (5 cm) inside the 0.85 m band (`goal_core.agent.detection.'
        f'column_levels`); otherwise the gt and learned modes never detect it. '
        f'{len(hard)} of {len(episodes)} episodes are not point-detectable: '
        + ', '.join(f'{i} ({targets[i]}, {levels[i]} levels)' for i in hard) + '.', '',
        '| mode | policy | SR % detectable (n) | SPL % detectable | SR % not detectable (n) '
        '| SPL % not detectable | settings key |', '|---|---|---:|---:|---:|---:|---|']
    for run in args.runs:
        for pol in sorted(d.name for d in run.iterdir() if (d / 'episodes').is_dir()):
            files = sorted((run / pol / 'episodes').glob('*.json'),
                           key=lambda f: f.stat().st_mtime)
            docs = [json.loads(f.read_text()) for f in files]
            # A folder being rerun under new settings holds two kinds of records: count only
            # those made under the settings of the newest one.
            key = docs[-1].get('config_key') if docs else None
            recs = {r['episode_id']: r for r in docs
                    if r['episode_id'] in levels and r.get('config_key') == key}
            parts = []
            for sel in ([i for i in recs if levels[i] >= need],
                        [i for i in recs if levels[i] < need]):
                n = len(sel)
                sr = 100 * sum(recs[i]['success'] for i in sel) / max(n, 1)
                spl = 100 * sum(recs[i]['spl'] for i in sel) / max(n, 1)
                parts.append((n, sr, spl))
            (n1, sr1, spl1), (n0, sr0, spl0) = parts
            lines.append(f'| {run.name} | {pol} | {sr1:.1f} ({n1}) | {spl1:.1f} | '
                         f'{sr0:.1f} ({n0}) | {spl0:.1f} | {key} |')
    text = '\n'.join(lines) + '\n'
    print(text)
    if args.out:
        atomic_write_text(args.out, text)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
