"""Screen a learned-mode detection setting (or segmentation model) on VAL episodes first.

``benchmarks/objectnav.py`` reads the learned detection rule from
``goal_core.agent.detection.LEARNED_DETECTION``; this wrapper replaces fields of it for one
run (the config key follows, so records of different settings never mix), ``--segmentation``
the weights learned mode loads (their digest is in the key too), and forwards every other
argument. One process (``--workers 1``), so the replacement reaches the episodes.

    .venv/bin/python benchmarks/screen_learned_rule.py --rule tentative_confidence=0.6 -- \\
        --split val --mode learned --policies frontier --limit 40 --out runs/val_tent06
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import fields, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rule', action='append', default=[], metavar='FIELD=VALUE',
                    help='a DetectionConfig field of the learned rule (repeatable)')
    ap.add_argument('--segmentation', default=None, metavar='PT',
                    help='segmentation weights learned mode loads instead of the shipped '
                         'file (its digest enters the records\' config key)')
    ap.add_argument('rest', nargs=argparse.REMAINDER, help='-- objectnav.py arguments')
    args = ap.parse_args(argv)
    from goal_core.agent import detection
    kinds = {f.name: f.type for f in fields(detection.DetectionConfig)}
    changes = {}
    for item in args.rule:
        name, _, value = item.partition('=')
        if name not in kinds:
            ap.error(f'unknown DetectionConfig field {name!r} (have {", ".join(kinds)})')
        changes[name] = int(value) if kinds[name] in ('int', int) else float(value)
    detection.LEARNED_DETECTION = replace(detection.LEARNED_DETECTION, **changes)
    if args.segmentation:
        from goal_core.perception import segmenter
        if not Path(args.segmentation).is_file():
            ap.error(f'--segmentation: {args.segmentation} is not a file')
        segmenter.DEFAULT_CHECKPOINT = str(Path(args.segmentation).resolve())
        print(f'segmentation weights: {segmenter.DEFAULT_CHECKPOINT}', file=sys.stderr)
    rest = [a for a in args.rest if a != '--']
    if '--workers' not in rest:
        rest += ['--workers', '1']
    import objectnav
    print(f'learned rule: {detection.LEARNED_DETECTION}', file=sys.stderr)
    return objectnav.main(rest)


if __name__ == '__main__':
    sys.exit(main())
