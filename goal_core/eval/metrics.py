"""ObjectNav metrics as pure functions of episode records: SR, SPL, DTS and their CIs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, Iterable, List, Sequence, Tuple

import numpy as np

from goal_core.eval.records import EpisodeRecord


def spl_term(success: bool, shortest_m: float, taken_m: float) -> float:
    """S * l* / max(l, l*) for one episode (0 when failed; 1 when l* = 0 and success)."""
    if not success:
        return 0.0
    denom = max(taken_m, shortest_m)
    return 1.0 if denom <= 0 else float(shortest_m / denom)


def success_rate(records: Sequence[EpisodeRecord]) -> float:
    return float(np.mean([r.success for r in records])) if records else math.nan


def spl(records: Sequence[EpisodeRecord]) -> float:
    """Mean SPL, recomputed from each record's success, l* and l."""
    if not records:
        return math.nan
    return float(np.mean([spl_term(r.success, r.geodesic_m, r.path_length_m) for r in records]))


def dts(records: Sequence[EpisodeRecord]) -> float:
    """Mean final distance to the success region (unreachable ends count as l*)."""
    if not records:
        return math.nan
    return float(np.mean([_finite_dts(r) for r in records]))


def _finite_dts(r: EpisodeRecord) -> float:
    if math.isfinite(r.dts_m):
        return r.dts_m
    return r.geodesic_m if math.isfinite(r.geodesic_m) else 0.0


@dataclass(frozen=True)
class Estimate:
    """A mean with a 95% confidence interval."""

    value: float
    low: float
    high: float

    def fmt(self, scale: float = 1.0, digits: int = 1) -> str:
        if not math.isfinite(self.value):
            return 'n/a'
        return (f'{self.value * scale:.{digits}f} '
                f'[{self.low * scale:.{digits}f}, {self.high * scale:.{digits}f}]')


def bootstrap_ci(values: Iterable[float], n_boot: int = 2000, seed: int = 0,
                 level: float = 0.95) -> Estimate:
    """Mean and percentile-bootstrap CI of per-episode values (deterministic for a seed)."""
    v = np.asarray(list(values), dtype=np.float64)
    if v.size == 0:
        return Estimate(math.nan, math.nan, math.nan)
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    alpha = (1.0 - level) / 2.0
    return Estimate(float(v.mean()), float(np.quantile(means, alpha)),
                    float(np.quantile(means, 1.0 - alpha)))


@dataclass(frozen=True)
class Summary:
    """SR, SPL, DTS with 95% bootstrap CIs over ``n`` episodes."""

    n: int
    sr: Estimate
    spl: Estimate
    dts: Estimate


def summarize(records: Sequence[EpisodeRecord], n_boot: int = 2000) -> Summary:
    return Summary(
        n=len(records),
        sr=bootstrap_ci([float(r.success) for r in records], n_boot),
        spl=bootstrap_ci([spl_term(r.success, r.geodesic_m, r.path_length_m) for r in records],
                         n_boot),
        dts=bootstrap_ci([_finite_dts(r) for r in records], n_boot))


def per_category_sr(records: Sequence[EpisodeRecord]) -> Dict[str, Tuple[float, int]]:
    """{target: (SR, episodes)} sorted by name."""
    groups: Dict[str, List[bool]] = {}
    for r in records:
        groups.setdefault(r.target, []).append(r.success)
    return {k: (float(np.mean(v)), len(v)) for k, v in sorted(groups.items())}


def timing_breakdown(records: Sequence[EpisodeRecord]) -> Dict[str, float]:
    """Seconds per agent step for each stage, over all records."""
    steps = sum(max(r.steps, 0) for r in records)
    total: Dict[str, float] = {}
    for r in records:
        for k, v in r.timings_s.items():
            total[k] = total.get(k, 0.0) + v
    return {k: v / steps for k, v in sorted(total.items())} if steps else {}


def success_within(records: Sequence[EpisodeRecord], k: int) -> float:
    """Fraction of episodes that succeeded using at most ``k`` actions (the stop included)."""
    if not records:
        return math.nan
    return float(np.mean([r.success and r.steps <= k for r in records]))


def first_sighting(records: Sequence[EpisodeRecord]) -> Tuple[float, float]:
    """(median step of the first target sighting over episodes where it happened, fraction
    of episodes where the target was ever seen)."""
    if not records:
        return math.nan, math.nan
    seen = [r.first_seen_step for r in records if r.first_seen_step is not None]
    med = float(np.median(seen)) if seen else math.nan
    return med, len(seen) / len(records)


def paired_difference(a: Sequence[float], b: Sequence[float], n_boot: int = 2000,
                      seed: int = 0, level: float = 0.95) -> Estimate:
    """Mean of ``a - b`` over paired episodes with a paired percentile-bootstrap CI
    (episodes are resampled together, so the pairing's correlation is kept)."""
    a = np.asarray(list(a), dtype=np.float64)
    b = np.asarray(list(b), dtype=np.float64)
    if a.shape != b.shape:
        raise ValueError(f'paired samples differ in length: {a.size} vs {b.size}')
    return bootstrap_ci(a - b, n_boot, seed, level)


def per_episode(records: Sequence[EpisodeRecord], metric: str) -> List[float]:
    """One value per record: 'sr', 'spl', 'dts' or 'sr@K' (success within K steps)."""
    if metric == 'sr':
        return [float(r.success) for r in records]
    if metric == 'spl':
        return [spl_term(r.success, r.geodesic_m, r.path_length_m) for r in records]
    if metric == 'dts':
        return [_finite_dts(r) for r in records]
    if metric.startswith('sr@'):
        k = int(metric[3:])
        return [float(r.success and r.steps <= k) for r in records]
    raise ValueError(f'unknown metric {metric!r}')


def paired_vs(records: Sequence[EpisodeRecord], baseline: Sequence[EpisodeRecord],
              metric: str, n_boot: int = 2000) -> Estimate:
    """``metric`` of ``records`` minus ``baseline`` on the episodes both have (by id)."""
    base = {r.episode_id: r for r in baseline}
    pairs = [(r, base[r.episode_id]) for r in records if r.episode_id in base]
    if not pairs:
        return Estimate(math.nan, math.nan, math.nan)
    a = per_episode([p[0] for p in pairs], metric)
    b = per_episode([p[1] for p in pairs], metric)
    return paired_difference(a, b, n_boot)
