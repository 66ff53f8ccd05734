"""Distance / confidence matrices from an LLM, for one ordered category list.

File format (JSON): ``{"categories": [...], "llm": str, "distance_m": [[...]],
"confidence": [[...]], "source": str}``; ``distance_m`` in metres, ``confidence`` in
[0, 1], both square in ``categories`` order. Shipped files live in ``config/priors/``.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence, Tuple

import numpy as np

from goal_core.atomic import atomic_write_json
from goal_core.categories import MP3D21, CategorySet, get_category_set

logger = logging.getLogger(__name__)

SHIPPED_LLMS = ('chatgpt', 'deepseek', 'chatglm')


class PriorFormatError(ValueError):
    """A prior file or matrix that is malformed (names the file and the field)."""


@dataclass(frozen=True)
class PriorMatrices:
    """Symmetric LLM prior for ``categories``.

    Attributes:
        categories: category names, the row/column order.
        distance_m: (K, K) float64 typical distances in metres (0 on the diagonal).
        confidence: (K, K) float64 in [0, 1] (1 on the diagonal).
        llm: which model produced them.
        source: provenance / licence text.
    """

    categories: Tuple[str, ...]
    distance_m: np.ndarray
    confidence: np.ndarray
    llm: str = ''
    source: str = ''

    def __post_init__(self):
        k = len(self.categories)
        for name in ('distance_m', 'confidence'):
            m = np.asarray(getattr(self, name), dtype=np.float64)
            if m.shape != (k, k):
                raise PriorFormatError(f'{name} has shape {m.shape}, expected ({k}, {k})')
            if not np.all(np.isfinite(m)):
                raise PriorFormatError(f'{name} has non-finite values')
            object.__setattr__(self, name, m)
        if np.any(self.distance_m < 0):
            raise PriorFormatError('distance_m has negative values')
        if np.any((self.confidence < 0) | (self.confidence > 1)):
            raise PriorFormatError('confidence has values outside [0, 1]')

    def index(self, name: str) -> int:
        return self.categories.index(name)

    def subset(self, names: Sequence[str]) -> 'PriorMatrices':
        """The matrices restricted (and re-ordered) to ``names``."""
        missing = [n for n in names if n not in self.categories]
        if missing:
            raise PriorFormatError(f'categories {missing} are not in this prior '
                                   f'({", ".join(self.categories)})')
        idx = [self.categories.index(n) for n in names]
        return PriorMatrices(tuple(names), self.distance_m[np.ix_(idx, idx)],
                             self.confidence[np.ix_(idx, idx)], self.llm,
                             self.source + f' (sub-indexed to {len(names)} categories)')

    def to_json(self) -> dict:
        return {'categories': list(self.categories), 'llm': self.llm,
                'distance_m': np.round(self.distance_m, 4).tolist(),
                'confidence': np.round(self.confidence, 4).tolist(), 'source': self.source}


def load_prior_file(path) -> PriorMatrices:
    """Read a prior JSON file; ``PriorFormatError`` names the file and what is wrong."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise PriorFormatError(f'{path}: no such prior file') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PriorFormatError(f'{path}: not valid JSON: {exc}') from exc
    for key in ('categories', 'distance_m', 'confidence'):
        if key not in data:
            raise PriorFormatError(f'{path}: missing field {key!r}')
    try:
        return PriorMatrices(tuple(data['categories']), np.asarray(data['distance_m'], float),
                             np.asarray(data['confidence'], float), data.get('llm', ''),
                             data.get('source', ''))
    except (PriorFormatError, ValueError, TypeError) as exc:
        raise PriorFormatError(f'{path}: {exc}') from exc


def save_prior(prior: PriorMatrices, path) -> None:
    atomic_write_json(path, prior.to_json(), indent=1)


def load_prior(llm_or_path: str = 'chatgpt', category_set='mp3d21') -> PriorMatrices:
    """Prior for a category set: a shipped LLM name or a JSON path.

    A set that is not stored (``hm3d6``, ``gibson15``) is derived from the MP3D
    matrices by sub-indexing through ``CategorySet.to_mp3d21``; categories without an
    MP3D counterpart raise ``PriorFormatError``.
    """
    cats: CategorySet = (category_set if isinstance(category_set, CategorySet)
                         else get_category_set(category_set))
    if llm_or_path in SHIPPED_LLMS:
        from goal_core.assets import find_asset
        try:
            path = find_asset(f'config/priors/{cats.name}_{llm_or_path}.json')
        except FileNotFoundError:
            path = find_asset(f'config/priors/mp3d21_{llm_or_path}.json')
    else:
        path = Path(llm_or_path)
    prior = load_prior_file(path)
    if prior.categories == cats.names:
        return prior
    if prior.categories == MP3D21:
        missing = [n for n, m in zip(cats.names, cats.to_mp3d21) if m is None]
        if missing:
            raise PriorFormatError(f'{path}: categories {missing} of {cats.name} have no MP3D '
                                   f'counterpart; query a prior for them (goal prior query)')
        sub = prior.subset([MP3D21[m] for m in cats.to_mp3d21])
        return PriorMatrices(cats.names, sub.distance_m, sub.confidence, sub.llm, sub.source)
    raise PriorFormatError(f'{path}: its categories {prior.categories} do not match '
                           f'category set {cats.name} {cats.names}')
