"""ObjectNav benchmark: every waypoint policy on the same held-out episodes (docs/benchmark.md).

    nice -n 19 .venv/bin/python benchmarks/objectnav.py --episodes 300 --mode gt2d --workers 1
    nice -n 19 .venv/bin/python benchmarks/objectnav.py --episodes 300 --limit 150 --mode gt \
        --policies random,frontier,goal,oracle --workers 1

Episodes come from the 'test' seed split (held out; never tune on them: use --split val)
under the Habitat rules (geodesic 1-30 m, ratio rejection, target not in view from the
start); the set is sampled once into ``--out/<split>_episodes_<n>.json`` and shared by every
mode, so ``--limit`` runs the first episodes of the same set. The run is resumable (one JSON
per finished episode under --out; rerun the same command after a kill) and interleaved in
rounds of --chunk episodes per policy, so a run cut short still compares every policy on
the same episodes: the tables use the episodes every listed policy has finished. Prints the
markdown tables and writes them to benchmarks/results/objectnav_<split>_<mode>.md.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from goal_core.agent.config import ObjectNavConfig, PolicyConfig  # noqa: E402
from goal_core.agent.factory import POLICY_MODELS  # noqa: E402
from goal_core.atomic import atomic_write_text  # noqa: E402
from goal_core.eval.config import EvalConfig, exploration_for  # noqa: E402
from goal_core.eval.episodes_io import episode_jobs  # noqa: E402
from goal_core.eval.records import load_records  # noqa: E402
from goal_core.eval.report import difficulty_table, headline_table, speed_table  # noqa: E402
from goal_core.eval.runner import (EpisodeJob, config_key, episode_key,  # noqa: E402
                                  run_episodes)
from goal_core.eval.world import styled_spec  # noqa: E402
from goal_core.world.shapes import OBJECT_STYLES  # noqa: E402

DEFAULT_POLICIES = 'random,frontier,prior_only,goal_no_llm,independent_coupling,goal,oracle'


def available(policy: str) -> bool:
    if policy not in POLICY_MODELS:
        return True
    return (ROOT / POLICY_MODELS[policy]).exists()


def pin_weights(run_dir: Path, policies, overrides=None) -> dict:
    """Copy the shipped imagination weights (or ``overrides[policy]``, a weights file) into the
    run folder once and use those copies, so a model re-exported during a long (resumed) run
    never mixes into it. ``weights/pins.json`` names each policy's copy; a resumed run keeps
    its records, so a policy pinned to other weights is refused."""
    import filecmp
    import json
    import shutil
    overrides = overrides or {}
    manifest = run_dir / 'weights' / 'pins.json'
    pins = json.loads(manifest.read_text()) if manifest.exists() else {}
    pinned = {}
    for q in policies:
        if q not in POLICY_MODELS:
            continue
        src = Path(overrides[q]) if q in overrides else ROOT / POLICY_MODELS[q]
        dst = run_dir / 'weights' / (f'{q}_{src.name}' if q in overrides else src.name)
        before = pins.get(q)
        if before is None and any((run_dir / q / 'episodes').glob('*.json')):
            before = Path(POLICY_MODELS[q]).name      # records from before pins.json: shipped
        if before is not None and before != dst.name:
            other = before
        elif q in overrides and dst.exists() and not filecmp.cmp(src, dst, shallow=False):
            other = f'{dst.name}, other content'
        else:
            other = None
        if other:
            raise SystemExit(f'{run_dir}: {q} was run with other weights ({other}); '
                             f'use another --out')
        if not dst.exists():
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst.with_suffix('.tmp'))
            dst.with_suffix('.tmp').replace(dst)
        pins[q] = dst.name
        pinned[q] = str(dst)
    if pinned:
        atomic_write_text(manifest, json.dumps(pins, indent=1, sort_keys=True) + '\n')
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
    p.add_argument('--episodes', type=int, default=300, help='size of the episode set')
    p.add_argument('--limit', type=int, default=None,
                   help='run only the first LIMIT episodes of the set (e.g. gt mode)')
    p.add_argument('--mode', default='gt2d', choices=('gt', 'learned', 'gt2d'))
    p.add_argument('--object-style', default='box', choices=OBJECT_STYLES,
                   help="how the houses' objects are drawn (HouseConfig.object_style): the "
                        "same episodes, rendered with the six shaped categories in parts "
                        "(the scene spec becomes SEED:parts, so records are kept apart)")
    p.add_argument('--policies', default=DEFAULT_POLICIES)
    p.add_argument('--split', default='test', choices=('test', 'val'))
    p.add_argument('--workers', type=int, default=1)
    p.add_argument('--chunk', type=int, default=5, help='episodes per policy per round')
    p.add_argument('--budget-min', type=float, default=None,
                   help='start no new episode after this many minutes')
    p.add_argument('--max-steps', type=int, default=500)
    p.add_argument('--map-size-m', type=float, default=48.0,
                   help="side of the agent's map, centred on the start")
    p.add_argument('--out', type=Path, default=ROOT / 'runs' / 'objectnav',
                   help='per-episode records (resumable); the tables go to benchmarks/results/')
    p.add_argument('--results', type=Path, default=ROOT / 'benchmarks' / 'results',
                   help='folder of the markdown tables')
    p.add_argument('--n-steps', type=int, default=None,
                   help="Euler steps per imagination (default: the imaginer's own, chosen on val "
                        "and stated in its model card; the paper uses 96)")
    p.add_argument('--confidence-threshold', type=float, default=None,
                   help="imagination counts as confident when the chosen cell's probability is "
                        "at least this (default: the imaginer's calibrated threshold); tune on "
                        "--split val")
    p.add_argument('--waypoint-smoothing-m', type=float, default=None,
                   help="goal policies: argmax of the imagined target after a Gaussian of this "
                        "sigma in metres (default: the imaginer's own, 0 = plain argmax); tune "
                        "on --split val")
    p.add_argument('--frontier-prob-weight', type=float, default=None,
                   help='goal_frontier: frontier utility per unit of imagined target '
                        'probability beyond a segment (default: PolicyConfig\'s; tune on '
                        '--split val)')
    p.add_argument('--frontier-prob-reach-m', type=float, default=None,
                   help='goal_frontier: how far beyond a segment the imagined probability is '
                        'read (default: PolicyConfig\'s; tune on --split val)')
    p.add_argument('--cost-per-m', type=float, default=None,
                   help='frontier utility: cost per metre of distance (tune on --split val)')
    p.add_argument('--pocket-max-m2', type=float, default=None,
                   help='frontiers: enclosed unknown pockets smaller than this are not explored '
                        '(tune on --split val)')
    p.add_argument('--weights', action='append', default=[], metavar='POLICY=PT',
                   help='score POLICY with this imagination weights file instead of the shipped '
                        'one (a screen; give it its own --out)')
    p.add_argument('--figures', type=int, default=2,
                   help='trajectory figures per policy (plus per-category SR) in the run folder')
    p.add_argument('--report-only', action='store_true', help='only tabulate finished episodes')
    p.add_argument('--table-suffix', default='',
                   help='appended to the table file name (e.g. a table of fewer policies)')
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format='%(levelname)s %(name)s: %(message)s')

    run_dir = args.out / f'{args.split}_{args.mode}'
    overrides = {}
    for item in args.weights:
        name, sep, path = item.partition('=')
        if not sep or name not in POLICY_MODELS or not Path(path).is_file():
            p.error(f'--weights {item!r}: expected POLICY=PT with POLICY one of '
                    f'{", ".join(POLICY_MODELS)} and PT an existing file')
        overrides[name] = path
    policies = [q for q in args.policies.split(',') if q]
    skipped = [q for q in policies if not available(q)]
    policies = [q for q in policies if q not in skipped]
    for q in skipped:
        print(f'note: {q} skipped: {POLICY_MODELS[q]} is not shipped', file=sys.stderr)
    set_path = args.out / f'{args.split}_episodes_{args.episodes}_{args.map_size_m:g}m.json'
    per_policy = {}
    for q in policies:
        jobs = episode_jobs(run_dir, q, args.episodes, split=args.split, save_maps=3,
                            set_path=set_path, map_size_m=args.map_size_m)
        jobs = jobs[:args.limit] if args.limit else jobs
        per_policy[q] = [EpisodeJob(styled_spec(j.spec, args.object_style), j.episode, q,
                                    j.save_maps, str(run_dir / q)) for j in jobs]
    episode_ids = {j.episode.episode_id for jobs in per_policy.values() for j in jobs}
    unique = {j.episode.episode_id: j for jobs in per_policy.values() for j in jobs}
    args.episode_list = [j.episode for j in unique.values()]
    args.episode_keys = [episode_key(j.spec, j.episode) for j in unique.values()]
    cfg = EvalConfig(mode=args.mode, max_steps=args.max_steps, map_size_m=args.map_size_m)
    explore = exploration_for(args.mode)
    if args.cost_per_m is not None:
        explore = replace(explore, cost_per_m=args.cost_per_m)
    if args.pocket_max_m2 is not None:
        explore = replace(explore, pocket_max_m2=args.pocket_max_m2)
    policy_cfg = PolicyConfig(n_steps=args.n_steps,
                              confidence_threshold=args.confidence_threshold,
                              waypoint_smoothing_m=args.waypoint_smoothing_m,
                              **_goal_frontier_settings(args))
    agent_cfg = ObjectNavConfig(policy=policy_cfg, exploration=explore)
    # records made under other settings are not tabulated (the key depends on the policy:
    # a setting of the imagination policies leaves random's and frontier's records valid)
    args.config_keys = {q: config_key(cfg, agent_cfg, q) for q in policies}
    args.explore_changes = {k: v for k, v in vars(explore).items()
                            if v != getattr(exploration_for(args.mode), k)}
    if not args.report_only:
        deadline = time.time() + 60 * args.budget_min if args.budget_min else None
        all_jobs = interleave(per_policy, args.chunk)
        t0 = time.time()
        pinned = pin_weights(run_dir, policies, overrides)
        done = run_episodes(all_jobs, run_dir, cfg, agent_cfg, workers=args.workers,
                            deadline=deadline, checkpoints=pinned,
                            on_record=lambda r: print(
                                f'[{time.time() - t0:7.0f}s] {r.policy:>20} {r.episode_id:>12} '
                                f'{r.target:>16} success={int(r.success)} steps={r.steps}',
                                file=sys.stderr, flush=True))
        print(f'{len(done)} episodes run in {time.time() - t0:.0f} s', file=sys.stderr)
    text = report(run_dir, policies, args, skipped, episode_ids)
    print(text)
    return 0


def completion(run_dir: Path, policies, episode_ids) -> str:
    """Episodes finished per policy and the run's rate (episodes/min, from file times)."""
    times, counts = [], {}
    for q in policies:
        files = [f for f in (run_dir / q / 'episodes').glob('*.json')
                 if f.stem in episode_ids] if (run_dir / q / 'episodes').is_dir() else []
        counts[q] = len(files)
        times += [f.stat().st_mtime for f in files]
    rate = ''
    if len(times) > 1:
        span = (max(times) - min(times)) / 60.0
        rate = f'; {len(times) / max(span, 1e-9):.2f} episodes/min over the run so far'
    return ', '.join(f'{q} {counts[q]}' for q in policies) + rate


def _goal_frontier_settings(args) -> dict:
    """The PolicyConfig fields of goal_frontier given on the command line (others: defaults)."""
    names = ('frontier_prob_weight', 'frontier_prob_reach_m')
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def report(run_dir: Path, policies, args, skipped, episode_ids) -> str:
    from goal_core.eval.report import episode_table, paired_table, subset_table
    keys = {e.episode_id: k for e, k in zip(args.episode_list, args.episode_keys)}
    records = {q: {r.episode_id: r for r in load_records(run_dir / q)
                   if r.episode_id in keys and r.episode_key in (None, keys[r.episode_id])
                   and r.config_key in (None, args.config_keys[q])}
               for q in policies}
    common = set.intersection(*(set(v) for v in records.values())) if records else set()
    by_policy = {q: [records[q][e] for e in sorted(common)] for q in policies}
    n_set = args.limit or args.episodes
    head = (f'# ObjectNav benchmark ({args.mode} observations, {args.split} seeds)\n\n'
            f'Protocol: docs/benchmark.md (agent map {args.map_size_m:g} m centred on the start; '
            f'Habitat episode rules; success = stop within 1 m of a view point with the target '
            f'in view; one detection rule). Machine: CPU (2 cores, shared). Episodes compared: '
            f'{len(common)} of {n_set}, common to all policies (finished per policy: '
            f'{completion(run_dir, policies, episode_ids)}). Max {args.max_steps} steps; SPL '
            f'against the geodesic to the nearest view point; 95% bootstrap CIs; '
            f'{args.n_steps or STEPS_DEFAULT} Euler steps per imagination; imagination '
            f'confidence threshold '
            f"{args.confidence_threshold} (None = the imaginer's calibrated threshold).\n")
    if args.waypoint_smoothing_m is not None:
        head += (f'\nImagined waypoint: argmax after a Gaussian of sigma '
                 f'{args.waypoint_smoothing_m:g} m (confidence on the unsmoothed cell).\n')
    for name, value in _goal_frontier_settings(args).items():
        head += f'\ngoal_frontier: {name} = {value:g} (PolicyConfig).\n'
    if args.explore_changes:
        head += ('\nExploration settings other than the mode\'s defaults '
                 '(goal_core.eval.config.exploration_for): ' + ', '.join(
                     f'{k} = {v:g}' for k, v in sorted(args.explore_changes.items())) + '.\n')
    if skipped:
        head += f'\nSkipped (weights not shipped): {", ".join(skipped)}.\n'
    head += weights_line(run_dir)
    text = head + '\n' + headline_table(by_policy) + \
        '\n## Paired differences to frontier (same episodes, paired bootstrap 95% CI, points)\n\n' + \
        paired_table(by_policy, 'frontier') + \
        '\n## Episode set (all episodes of this run, Habitat rules)\n\n' + \
        episode_table(args.episode_list) + \
        '\n## SR by geodesic distance to the nearest view point\n\n' + \
        difficulty_table(by_policy) + \
        '\n## Target in view after a 360 deg turn at the start (reported apart)\n\n' + \
        subset_table(by_policy) + '\n## Loop speed (per agent step; stage ms are CPU estimates, see the note)\n\n' + \
        speed_table(by_policy) + SPEED_NOTE
    text += '\n' + sanity(by_policy) + verdict(by_policy)
    if args.figures > 0 and common:
        from goal_core.eval.report import _figures
        try:
            _figures(run_dir, by_policy, args.figures)
            text += f'\nFigures: {run_dir}/category_sr.png, {run_dir}/trajectories/\n'
        except Exception as exc:  # a figure is never worth losing the table
            logging.getLogger(__name__).warning('figures failed: %s', exc)
    suffix = (f'_{args.limit}' if args.limit else '') + args.table_suffix
    out = args.results / f'objectnav_{args.split}_{args.mode}{suffix}.md'
    atomic_write_text(out, text)
    atomic_write_text(run_dir / f'summary{suffix}.md', text)
    return text + f'\n(written to {out})\n'


STEPS_DEFAULT = "the model card's (16 where it names none)"   # --n-steps not given

SPEED_NOTE = ('\nThe machine is shared (several benchmark processes on 2 cores, see the run\'s '
              'notes for the load), so wall-clock rates are lower than the code\'s own speed. '
              'steps/s (CPU) = agent steps per process CPU second (one thread, the '
              'load-independent figure); stage columns = wall ms per step x the episode\'s '
              'CPU/wall ratio. Targets: >= 25 steps/s in gt2d, >= 12 in gt.\n')


def sanity(by_policy) -> str:
    """The benchmark's own check: random below frontier in SPL, oracle far above both."""
    from goal_core.eval.metrics import spl
    if not all(q in by_policy and by_policy[q] for q in ('random', 'frontier', 'oracle')):
        return 'Sanity check (random < frontier < oracle in SPL): not evaluated.\n'
    r, f, o = (100 * spl(by_policy[q]) for q in ('random', 'frontier', 'oracle'))
    ok = r < f and o > max(r, f) + 10
    return (f'Sanity check: SPL random {r:.1f} < frontier {f:.1f} < oracle {o:.1f} '
            f'(oracle >= 10 points above both): {"passed" if ok else "FAILED"}.\n')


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
