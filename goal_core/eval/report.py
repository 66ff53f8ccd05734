"""Evaluation outputs: records.json, a markdown table with 95% CIs, PNG figures."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Dict, List, Sequence

from goal_core.atomic import atomic_write_json, atomic_write_text
from goal_core.eval.metrics import (first_sighting, paired_vs, success_within, summarize,
                                    timing_breakdown)
from goal_core.eval.records import EpisodeRecord

logger = logging.getLogger(__name__)

STAGES = ('render', 'visibility', 'mapping', 'segmentation', 'imagination', 'planning')


def results_table(by_policy: Dict[str, Sequence[EpisodeRecord]], n_boot: int = 2000) -> str:
    """Markdown table: policy, episodes, SR %, SPL %, DTS m (95% bootstrap CIs), failures."""
    lines = ['| policy | episodes | SR % [95% CI] | SPL % [95% CI] | DTS m [95% CI] | '
             'stopped % | crashed |',
             '|---|---:|---|---|---|---:|---:|']
    for policy, recs in by_policy.items():
        s = summarize(recs, n_boot)
        stopped = 100.0 * sum(r.called_stop for r in recs) / max(len(recs), 1)
        crashed = sum(r.error is not None for r in recs)
        lines.append(f'| {policy} | {s.n} | {s.sr.fmt(100)} | {s.spl.fmt(100)} | '
                     f'{s.dts.fmt(1, 2)} | {stopped:.0f} | {crashed} |')
    return '\n'.join(lines) + '\n'


def speed_table(by_policy: Dict[str, Sequence[EpisodeRecord]]) -> str:
    """Markdown table: agent steps per wall second and per CPU second, and milliseconds per
    step in each stage. On a shared machine wall time is inflated by the load: the stage
    columns are wall milliseconds scaled by each episode's CPU/wall ratio (an estimate of
    the CPU each stage used), and steps/s (CPU) is steps over process CPU seconds."""
    head = ('| policy | steps | steps/s (wall) | steps/s (CPU) | ' +
            ' | '.join(f'{s} ms' for s in STAGES) + ' |')
    lines = [head, '|---|---:|---:|---:|' + '---:|' * len(STAGES)]
    for policy, recs in by_policy.items():
        steps = sum(r.steps for r in recs)
        wall = timing_breakdown(recs)
        total = sum(wall.values())
        rate = f'{1.0 / total:.1f}' if total > 0 else 'n/a'
        timed = [r for r in recs if r.cpu_s and r.wall_s]
        cpu = sum(r.cpu_s for r in timed)
        cpu_rate = f'{sum(r.steps for r in timed) / cpu:.1f}' if cpu > 0 else 'n/a'
        per = _cpu_scaled_stages(timed) if timed else wall
        cells = ' | '.join(f'{1000 * per[s]:.1f}' if s in per else '-' for s in STAGES)
        lines.append(f'| {policy} | {steps} | {rate} | {cpu_rate} | {cells} |')
    return '\n'.join(lines) + '\n'


def _cpu_scaled_stages(records: Sequence[EpisodeRecord]) -> Dict[str, float]:
    """Seconds per step per stage, each episode's stage times scaled by its CPU/wall."""
    steps = sum(max(r.steps, 0) for r in records)
    total: Dict[str, float] = {}
    for r in records:
        scale = min(1.0, r.cpu_s / r.wall_s)
        for k, v in r.timings_s.items():
            total[k] = total.get(k, 0.0) + v * scale
    return {k: v / steps for k, v in sorted(total.items())} if steps else {}


K_STEPS = (100, 200, 300, 500)
DISTANCE_BINS_M = (1.0, 3.0, 5.0, 10.0, 20.0, 30.0)


def headline_table(by_policy: Dict[str, Sequence[EpisodeRecord]], n_boot: int = 2000,
                   k_steps=K_STEPS) -> str:
    """Markdown: SR, SPL, DTS (95% CIs), success within k steps, first sighting."""
    ks = ' | '.join(f'SR@{k} %' for k in k_steps)
    lines = [f'| policy | episodes | SR % [95% CI] | SPL % [95% CI] | DTS m [95% CI] | {ks} | '
             'first sighting (median step, seen %) | stopped % | crashed |',
             '|---|---:|---|---|---|' + '---:|' * len(k_steps) + '---|---:|---:|']
    for policy, recs in by_policy.items():
        s = summarize(recs, n_boot)
        within = ' | '.join(f'{100 * success_within(recs, k):.1f}' for k in k_steps)
        med, frac = first_sighting(recs)
        seen = f'{med:.0f}, {100 * frac:.0f}' if med == med else f'-, {100 * frac:.0f}'
        stopped = 100.0 * sum(r.called_stop for r in recs) / max(len(recs), 1)
        crashed = sum(r.error is not None for r in recs)
        lines.append(f'| {policy} | {s.n} | {s.sr.fmt(100)} | {s.spl.fmt(100)} | '
                     f'{s.dts.fmt(1, 2)} | {within} | {seen} | {stopped:.0f} | {crashed} |')
    return '\n'.join(lines) + '\n'


def paired_table(by_policy: Dict[str, Sequence[EpisodeRecord]], baseline: str = 'frontier',
                 metrics=('sr', 'spl', 'sr@200'), n_boot: int = 2000) -> str:
    """Markdown: each policy minus ``baseline`` on the same episodes, paired bootstrap 95%
    CIs (percentage points; DTS in metres)."""
    if baseline not in by_policy:
        return f'(no {baseline} records: no paired differences)\n'
    head = ' | '.join(f'{m.upper()} diff [95% CI]' for m in metrics)
    lines = [f'| policy - {baseline} | pairs | {head} |', '|---|---:|' + '---|' * len(metrics)]
    base = by_policy[baseline]
    ids = {r.episode_id for r in base}
    for policy, recs in by_policy.items():
        if policy == baseline:
            continue
        n = sum(r.episode_id in ids for r in recs)
        cells = []
        for m in metrics:
            est = paired_vs(recs, base, m, n_boot)
            cells.append(est.fmt(1, 2) if m == 'dts' else est.fmt(100))
        lines.append(f'| {policy} | {n} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def episode_table(episodes, edges=DISTANCE_BINS_M) -> str:
    """Markdown: the episode set by geodesic-distance bin (count, median geodesic/euclidean
    ratio, target in view after a turn)."""
    import numpy as np
    lines = ['| geodesic bin | episodes | median geodesic/euclidean | in view after turn |',
             '|---|---:|---:|---:|']
    for a, b in zip(edges[:-1], edges[1:]):
        sel = [e for e in episodes if a <= e.geodesic_m < b or (b == edges[-1] and
                                                                  e.geodesic_m == b)]
        ratios = [e.geodesic_m / e.euclidean_m for e in sel
                  if e.euclidean_m == e.euclidean_m and e.euclidean_m > 0]
        med = f'{np.median(ratios):.2f}' if ratios else '-'
        turn = sum(bool(e.visible_after_turn) for e in sel)
        lines.append(f'| {a:g}-{b:g} m | {len(sel)} | {med} | {turn} |')
    geo = [e.geodesic_m for e in episodes]
    lines.append(f'| all | {len(episodes)} | median geodesic {np.median(geo):.1f} m | '
                 f'{sum(bool(e.visible_after_turn) for e in episodes)} |' if geo else
                 '| all | 0 | - | - |')
    return '\n'.join(lines) + '\n'


def subset_table(by_policy: Dict[str, Sequence[EpisodeRecord]]) -> str:
    """Markdown: SR / SPL on episodes whose target is / is not in view after a 360 deg turn
    at the start (Habitat does not exclude those; they are reported apart)."""
    from goal_core.eval.metrics import spl, success_rate
    lines = ['| policy | SR % in view after turn (n) | SPL % | SR % not in view (n) | SPL % |',
             '|---|---:|---:|---:|---:|']
    for policy, recs in by_policy.items():
        cells = []
        for flag in (True, False):
            sel = [r for r in recs if r.visible_after_turn is flag]
            cells.append(f'{100 * success_rate(sel):.1f} ({len(sel)}) | {100 * spl(sel):.1f}'
                         if sel else '- (0) | -')
        lines.append(f'| {policy} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def difficulty_table(by_policy: Dict[str, Sequence[EpisodeRecord]],
                     edges=DISTANCE_BINS_M) -> str:
    """Markdown table: SR % per shortest-path-length bin (episode difficulty)."""
    names = [f'{a:g}-{b:g} m' if b != float('inf') else f'>= {a:g} m'
             for a, b in zip(edges[:-1], edges[1:])]
    lines = ['| policy | ' + ' | '.join(f'SR {n}' for n in names) + ' |',
             '|---|' + '---:|' * len(names)]
    for policy, recs in by_policy.items():
        cells = []
        for a, b in zip(edges[:-1], edges[1:]):
            sel = [r for r in recs if a <= r.geodesic_m < b]
            sr = 100.0 * sum(r.success for r in sel) / len(sel) if sel else float('nan')
            cells.append(f'{sr:.0f} (n={len(sel)})' if sel else '-')
        lines.append(f'| {policy} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def write_report(out_dir, records: List[EpisodeRecord], title: str = 'ObjectNav evaluation',
                 figures: int = 4, note: str = '') -> Path:
    """Write ``records.json``, ``summary.md`` and figures into ``out_dir``; returns summary.md."""
    out = Path(out_dir)
    by_policy: Dict[str, List[EpisodeRecord]] = {}
    for r in records:
        by_policy.setdefault(r.policy, []).append(r)
    atomic_write_json(out / 'records.json', [r.to_dict() for r in records], indent=None)
    text = f'# {title}\n\n{note}\n\n' if note else f'# {title}\n\n'
    text += results_table(by_policy) + '\n## By shortest-path length\n\n' + \
        difficulty_table(by_policy) + '\n## Loop speed\n\n' + speed_table(by_policy)
    md = out / 'summary.md'
    atomic_write_text(md, text)
    if figures >= 0 and records:
        _figures(out, by_policy, figures)
    return md


def _figures(out: Path, by_policy, n_traj: int) -> None:
    from goal_core.eval.figures import load_maps, plot_category_sr, plot_trajectory
    from goal_core.eval.world import load_world
    plot_category_sr(by_policy, out / 'category_sr.png')
    for policy, recs in by_policy.items():
        shown = 0
        for r in recs:
            if shown >= n_traj:
                break
            maps = load_maps(out / policy, r.episode_id) or load_maps(out, r.episode_id)
            if maps is None and shown >= 1:
                continue
            try:
                truth = load_world(r.scene).gt.semantic
            except Exception as exc:  # a figure is never worth failing the report
                logger.warning('no trajectory figure for %s: %s', r.episode_id, exc)
                continue
            plot_trajectory(r, truth, out / 'trajectories' / f'{policy}_{r.episode_id}.png', maps)
            shown += 1
