"""Seed ranges: training, validation and evaluation houses never overlap.

A house is generated deterministically from its integer seed. Every tool that takes
seeds checks them against the split it serves, so evaluation never sees a training
house (and nothing is tuned on evaluation seeds).
"""

from __future__ import annotations

from typing import Dict, Iterable, Tuple

SEED_RANGES: Dict[str, Tuple[int, int]] = {
    'train': (0, 1_000_000),        # dataset builds and model training
    'val': (1_000_000, 1_100_000),  # model selection, threshold tuning, benchmarks' quick checks
    'test': (2_000_000, 2_100_000),  # held-out evaluation (benchmarks, goal eval); never tuned on
}


def split_of(seed: int) -> str:
    """Name of the split that owns ``seed``; ``ValueError`` if none does."""
    for name, (lo, hi) in SEED_RANGES.items():
        if lo <= seed < hi:
            return name
    raise ValueError(f'seed {seed} is outside every split: {SEED_RANGES}')


def check_split(seeds: Iterable[int], split: str) -> None:
    """Raise ``ValueError`` if any seed does not belong to ``split``."""
    lo, hi = SEED_RANGES[split]
    bad = [s for s in seeds if not lo <= s < hi]
    if bad:
        raise ValueError(f'seeds {bad[:5]} are not in the {split!r} range [{lo}, {hi})')


def split_seeds(split: str, count: int, offset: int = 0) -> range:
    """The first ``count`` seeds of ``split`` (after ``offset``)."""
    lo, hi = SEED_RANGES[split]
    if lo + offset + count > hi:
        raise ValueError(f'{split!r} has only {hi - lo} seeds')
    return range(lo + offset, lo + offset + count)
