"""``goal eval``: run ObjectNav episodes in held-out houses and report SR / SPL / DTS.

Examples::

    goal eval --policy frontier --episodes 50 --seeds 2000000:2000050 --out runs/frontier
    goal eval --policy goal --scenes my_houses/ --mode learned
    goal eval --policy goal --seeds 2000000:2000050 --episode-id 2000003-0 \\
        --rerun-recording ep.rrd
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _seed_range(text: str) -> range:
    try:
        a, b = (int(v) for v in text.split(':'))
    except ValueError:
        raise argparse.ArgumentTypeError(f'--seeds wants A:B (two integers), got {text!r}')
    if b <= a:
        raise argparse.ArgumentTypeError(f'--seeds {text}: B must be larger than A')
    return range(a, b)


def register(subparsers) -> None:
    p = subparsers.add_parser('eval', help='closed-loop ObjectNav evaluation (SR, SPL, DTS)',
                              description=__doc__,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--policy', required=True,
                   help='random | frontier | prior_only | goal_no_llm | independent_coupling | '
                        'goal | oracle')
    src = p.add_mutually_exclusive_group()
    src.add_argument('--seeds', type=_seed_range, help='house seeds A:B (default: the first '
                     'seeds of --split)')
    src.add_argument('--scenes', type=Path, help='a folder of scene files (*.json)')
    p.add_argument('--split', default='test', choices=('test', 'val'),
                   help='seed split the --seeds must belong to (tune on val, never on test)')
    p.add_argument('--episodes', type=int, default=50, help='number of episodes')
    p.add_argument('--episodes-per-scene', type=int, default=1)
    p.add_argument('--mode', default='gt', choices=('gt', 'learned', 'gt2d'),
                   help='gt: rendered depth + true labels; learned: RGB-D + learned '
                        'segmentation; gt2d: 2-D visibility on the true map (no rendering)')
    p.add_argument('--max-steps', type=int, default=500)
    p.add_argument('--map-size-m', type=float, default=48.0,
                   help="side of the agent's square map, centred on the start pose")
    p.add_argument('--workers', type=int, default=1, help='episodes run in parallel')
    p.add_argument('--checkpoint', help='imagination weights for a learned policy')
    p.add_argument('--confidence-threshold', type=float,
                   help="imagination is confident when the chosen cell's probability reaches "
                        "this (default: the imaginer's calibrated threshold); tune it on "
                        "--split val")
    p.add_argument('--n-steps', type=int, help="Euler steps per imagination (default: the "
                   "imaginer's own)")
    p.add_argument('--out', type=Path, help='output folder (default runs/eval/<policy>_<mode>)')
    p.add_argument('--figures', type=int, default=4, help='trajectory figures per policy')
    p.add_argument('--episode-id', help='run only this episode (in-process)')
    p.add_argument('--rerun-recording', type=Path,
                   help='with --episode-id: save a rerun recording (.rrd) of it')
    p.set_defaults(func=run)


def run(args) -> int:
    from goal_core.agent.factory import POLICIES
    from goal_core.cli.common import progress
    from goal_core.eval.config import EvalConfig
    from goal_core.eval.episodes_io import EpisodeSetError, episode_jobs
    from goal_core.eval.records import load_records
    from goal_core.eval.report import write_report
    from goal_core.eval.runner import run_episodes

    if args.policy not in POLICIES:
        print(f'unknown policy {args.policy!r}; choose one of {", ".join(POLICIES)}',
              file=sys.stderr)
        return 2
    if args.rerun_recording and not args.episode_id:
        print('--rerun-recording needs --episode-id', file=sys.stderr)
        return 2
    cfg = EvalConfig(mode=args.mode, max_steps=args.max_steps,
                     episodes_per_scene=args.episodes_per_scene, map_size_m=args.map_size_m)
    out = args.out or Path('runs') / 'eval' / f'{args.policy}_{args.mode}'
    try:
        jobs = _single_seed_job(args) or episode_jobs(out, args.policy, args.episodes, seeds=args.seeds,
                            scenes=args.scenes, split=args.split,
                            per_scene=args.episodes_per_scene, save_maps=args.figures,
                            map_size_m=args.map_size_m)
    except (EpisodeSetError, ValueError) as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    checkpoints = {args.policy: args.checkpoint} if args.checkpoint else {}
    if args.episode_id:
        return _one_episode(args, jobs, cfg, checkpoints)
    bar = progress(total=len(jobs), desc=f'{args.policy} ({args.mode})',
                   initial=len(load_records(out)))
    run_episodes(jobs, out, cfg, _agent_config(args), workers=args.workers,
                 checkpoints=checkpoints, on_record=lambda r: bar.update(1))
    bar.close()
    wanted = {j.episode.episode_id for j in jobs}
    records = [r for r in load_records(out) if r.episode_id in wanted and r.policy == args.policy]
    md = write_report(out, records, title=f'goal eval: {args.policy} ({args.mode})',
                      figures=args.figures)
    print(md.read_text())
    print(f'records: {out / "records.json"}  figures: {out}')
    return 0


def _single_seed_job(args):
    """``--episode-id SEED-K`` with a seed: sample only that house (same episode as the set)."""
    import re
    from goal_core.eval.runner import EpisodeJob
    from goal_core.eval.world import episodes_for
    from goal_core.seeds import check_split
    m = re.fullmatch(r'(\d+)-(\d+)', args.episode_id or '')
    if not m or args.scenes is not None:
        return None
    seed, k = int(m.group(1)), int(m.group(2))
    if args.seeds is not None and seed not in args.seeds:
        return None
    check_split([seed], args.split)
    eps = episodes_for(str(seed), k + 1, map_size_m=args.map_size_m)
    return [EpisodeJob(str(seed), eps[k], args.policy)] if len(eps) > k else None


def _agent_config(args):
    from dataclasses import replace
    from goal_core.eval.config import agent_config_for
    cfg = agent_config_for(args.mode)
    return replace(cfg, policy=replace(cfg.policy, n_steps=args.n_steps,
                                       confidence_threshold=args.confidence_threshold))


def _one_episode(args, jobs, cfg, checkpoints) -> int:
    from goal_core.eval.runner import _init_worker, _worker_agent, _worker_world, run_episode
    match = [j for j in jobs if j.episode.episode_id == args.episode_id]
    if not match:
        ids = ', '.join(j.episode.episode_id for j in jobs[:8])
        print(f'no episode {args.episode_id!r} in this set (first ids: {ids})', file=sys.stderr)
        return 2
    job = match[0]
    _init_worker(cfg, _agent_config(args), checkpoints, threads=2)
    world = _worker_world(job.spec)
    agent = _worker_agent(job.policy, world)
    recorder = None
    if args.rerun_recording:
        from goal_core.eval.recording import RerunRecorder
        recorder = RerunRecorder(args.rerun_recording, world.gt.semantic, job.episode.target)
    rec = run_episode(world, job.episode, agent, cfg, job.policy, on_step=recorder)
    if recorder is not None:
        recorder.close()
        print(f'rerun recording: {args.rerun_recording} (open with: rerun {args.rerun_recording})')
    print(f'{rec.episode_id}: target {rec.target}, success {rec.success}, SPL {rec.spl:.2f}, '
          f'DTS {rec.dts_m:.2f} m, {rec.steps} steps, path {rec.path_length_m:.1f} m '
          f'(shortest {rec.geodesic_m:.1f} m)')
    return 0
