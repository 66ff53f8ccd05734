"""ObjectNav benchmark: SR / SPL / DTS of every waypoint policy on the same held-out episodes.

    nice -n 10 .venv/bin/python benchmarks/objectnav.py --episodes 200 --mode gt --workers 2

Episodes come from the 'test' seed split (held out; never tune on them: use --split val).
The run is resumable (one JSON per finished episode under --out) and interleaved: episodes
are scheduled in rounds of --chunk per policy, so a run cut short by --budget-min still
compares every policy on the same episodes. The table is computed on the episodes that
every listed policy has finished. Policies whose weights are not shipped are skipped (and
say so). Prints the markdown tables and writes them to benchmarks/results/objectnav_<mode>.md.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from goal_core.agent.config import ObjectNavConfig, PolicyConfig  # noqa: E402
from goal_core.agent.factory import POLICY_MODELS  # noqa: E402
from goal_core.atomic import atomic_write_text  # noqa: E402
from goal_core.eval.config import EvalConfig  # noqa: E402
from goal_core.eval.episodes_io import episode_jobs  # noqa: E402
from goal_core.eval.records import load_records  # noqa: E402
from goal_core.eval.report import difficulty_table, results_table, speed_table  # noqa: E402
from goal_core.eval.runner import EpisodeJob, run_episodes  # noqa: E402

DEFAULT_POLICIES = 'random,frontier,prior_only,goal_no_llm,independent_coupling,goal,oracle'


def available(policy: str) -> bool:
    if policy not in POLICY_MODELS:
        return True
    return (ROOT / POLICY_MODELS[policy]).exists()


def pin_weights(run_dir: Path, policies) -> dict:
    """Copy the shipped imagination weights into the run folder once and use those copies, so
    a model re-exported during a long (resumed) run never mixes into it."""
    import shutil
    pinned = {}
    for q in policies:
        if q not in POLICY_MODELS:
            continue
        src = ROOT / POLICY_MODELS[q]
        dst = run_dir / 'weights' / src.name
        if not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst.with_suffix('.tmp'))
            dst.with_suffix('.tmp').replace(dst)
        pinned[q] = str(dst)
    return pinned


def interleave(per_policy, chunk: int):
    """Round-robin chunks: ep 0..chunk-1 of every policy, then the next chunk, ..."""
    n = max(len(v) for v in per_policy.values())
    out = []
    for start in range(0, n, chunk):
        for jobs in per_policy.values():
            out.extend(jobs[start:start + chunk])
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--episodes', type=int, default=200)
    p.add_argument('--mode', default='gt', choices=('gt', 'learned', 'gt2d'))
    p.add_argument('--policies', default=DEFAULT_POLICIES)
    p.add_argument('--split', default='test', choices=('test', 'val'))
    p.add_argument('--workers', type=int, default=2)
    p.add_argument('--chunk', type=int, default=10, help='episodes per policy per round')
    p.add_argument('--budget-min', type=float, default=None,
                   help='start no new episode after this many minutes')
    p.add_argument('--max-steps', type=int, default=500)
    p.add_argument('--out', type=Path, default=ROOT / 'runs' / 'objectnav',
                   help='per-episode records (resumable); the tables go to benchmarks/results/')
    p.add_argument('--n-steps', type=int, default=16,
                   help='Euler steps per imagination (CPU budget; the paper uses 96)')
    p.add_argument('--confidence-threshold', type=float, default=None,
                   help="imagination counts as confident when the chosen cell's probability is "
                        "at least this (default: the imaginer's own flag); tune on --split val")
    p.add_argument('--figures', type=int, default=2,
                   help='trajectory figures per policy (plus per-category SR) in the run folder')
    p.add_argument('--report-only', action='store_true', help='only tabulate finished episodes')
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format='%(levelname)s %(name)s: %(message)s')

    run_dir = args.out / f'{args.split}_{args.mode}'
    policies = [q for q in args.policies.split(',') if q]
    skipped = [q for q in policies if not available(q)]
    policies = [q for q in policies if q not in skipped]
    for q in skipped:
        print(f'note: {q} skipped: {POLICY_MODELS[q]} is not shipped', file=sys.stderr)
    per_policy = {}
    for q in policies:
        jobs = episode_jobs(run_dir, q, args.episodes, split=args.split, save_maps=3,
                            set_path=run_dir / 'episode_set.json')
        per_policy[q] = [EpisodeJob(j.spec, j.episode, q, j.save_maps, str(run_dir / q))
                         for j in jobs]
    if not args.report_only:
        cfg = EvalConfig(mode=args.mode, max_steps=args.max_steps)
        deadline = time.time() + 60 * args.budget_min if args.budget_min else None
        all_jobs = interleave(per_policy, args.chunk)
        t0 = time.time()
        agent_cfg = ObjectNavConfig(policy=PolicyConfig(
            n_steps=args.n_steps, confidence_threshold=args.confidence_threshold))
        done = run_episodes(all_jobs, run_dir, cfg, agent_cfg, workers=args.workers,
                            deadline=deadline, checkpoints=pin_weights(run_dir, policies),
                            on_record=lambda r: print(
                                f'[{time.time() - t0:7.0f}s] {r.policy:>20} {r.episode_id:>12} '
                                f'{r.target:>16} success={int(r.success)} steps={r.steps}',
                                file=sys.stderr, flush=True))
        print(f'{len(done)} episodes run in {time.time() - t0:.0f} s', file=sys.stderr)
    text = report(run_dir, policies, args, skipped)
    print(text)
    return 0


def report(run_dir: Path, policies, args, skipped) -> str:
    records = {q: {r.episode_id: r for r in load_records(run_dir / q)} for q in policies}
    common = set.intersection(*(set(v) for v in records.values())) if records else set()
    by_policy = {q: [records[q][e] for e in sorted(common)] for q in policies}
    counts = ', '.join(f'{q} {len(records[q])}' for q in policies)
    head = (f'# ObjectNav benchmark ({args.mode} observations, {args.split} seeds)\n\n'
            f'Machine: CPU (2 cores, shared). Episodes compared: {len(common)} common to all '
            f'policies (finished per policy: {counts}). Max {args.max_steps} steps; success = '
            f'stop inside the 1.0 m success region; SPL against the FMM geodesic shortest path; '
            f'95% bootstrap CIs; {args.n_steps} Euler steps per imagination; imagination '
            f'confidence threshold {args.confidence_threshold} (None = the imaginer\'s flag).\n')
    if skipped:
        head += f'\nSkipped (weights not shipped): {", ".join(skipped)}.\n'
    head += weights_line(run_dir)
    text = head + '\n' + results_table(by_policy) + '\n## SR by shortest-path length\n\n' + \
        difficulty_table(by_policy) + '\n## Loop speed (ms per agent step)\n\n' + \
        speed_table(by_policy)
    text += '\n' + verdict(by_policy)
    if args.figures > 0 and common:
        from goal_core.eval.report import _figures
        _figures(run_dir, by_policy, args.figures)
        text += f'\nFigures: {run_dir}/category_sr.png, {run_dir}/trajectories/\n'

    out = ROOT / 'benchmarks' / 'results' / f'objectnav_{args.split}_{args.mode}.md'
    atomic_write_text(out, text)
    atomic_write_text(run_dir / 'summary.md', text)
    return text + f'\n(written to {out})\n'


def weights_line(run_dir: Path) -> str:
    """The imagination weights this run used (its pinned copies), by SHA-256 prefix."""
    import hashlib
    files = sorted((run_dir / 'weights').glob('*.pt'))
    if not files:
        return ''
    items = [f'`{f.name}` {hashlib.sha256(f.read_bytes()).hexdigest()[:12]}' for f in files]
    return '\nImagination weights (pinned copies, SHA-256 prefix): ' + ', '.join(items) + '.\n'


def verdict(by_policy) -> str:
    from goal_core.eval.metrics import spl, success_rate
    need = ('goal', 'frontier', 'goal_no_llm')
    if not all(q in by_policy and by_policy[q] for q in need):
        return 'Issue target (goal SR >= 1.3x frontier, SPL not lower, above goal_no_llm): ' \
               'not evaluated (missing policies).\n'
    g, f, n = (by_policy[q] for q in need)
    sr_ok = success_rate(g) >= 1.3 * success_rate(f)
    spl_ok = spl(g) >= spl(f)
    llm_ok = success_rate(g) > success_rate(n)
    return (f'Issue target: goal SR {100 * success_rate(g):.1f} vs 1.3 x frontier '
            f'{130 * success_rate(f):.1f}: {"met" if sr_ok else "MISSED"}; SPL '
            f'{100 * spl(g):.1f} vs frontier {100 * spl(f):.1f}: {"met" if spl_ok else "MISSED"}; '
            f'goal vs goal_no_llm SR {100 * success_rate(n):.1f}: '
            f'{"met" if llm_ok else "MISSED"}.\n')


if __name__ == '__main__':
    sys.exit(main())
