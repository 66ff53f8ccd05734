"""Quick waypoint metrics of an imaginer on a (val-split) dataset, for model selection.

The same quantities as ``benchmarks/imagination_quality.py`` for its ``argmax`` rows:
for every (map, category) with the category present in the house but not observed,
the waypoint is the argmax of the imagined target channel; reported are the hit rates
within 1 m and 2 m, the median distance to the nearest true cell and the AUROC of the
target channel over the house's unobserved cells. Used by training to log val metrics
per checkpoint; TEST seeds are refused.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from goal_core.maps import FIRST_CATEGORY_CHANNEL, SemanticMap


@dataclass
class WaypointMetrics:
    pairs: int
    hit1: float
    hit2: float
    median_m: float
    auroc: float

    def as_dict(self) -> dict:
        return asdict(self)


def auroc(scores: np.ndarray, labels: np.ndarray) -> float:
    """Area under the ROC curve (ties count half); nan when one class is absent."""
    from scipy.stats import rankdata
    pos = int(labels.sum())
    neg = labels.size - pos
    if pos == 0 or neg == 0:
        return float('nan')
    ranks = rankdata(scores)
    return float((ranks[labels].sum() - pos * (pos + 1) / 2) / (pos * neg))


def waypoint_metrics(imaginer, dataset, max_samples: int = 80, n_steps: int = 1,
                     with_auroc: bool = True) -> WaypointMetrics:
    """Argmax-waypoint metrics of ``imaginer`` over the first ``max_samples`` maps."""
    from scipy import ndimage
    split = getattr(dataset, 'manifest', {}).get('split')
    if split == 'test':
        raise ValueError('model selection on TEST seeds is not allowed; use a val-split dataset')
    cats = dataset.categories
    d1, d2, dist, aus = [], [], [], []
    for i in range(min(max_samples, len(dataset))):
        pair = dataset[i]
        if not pair.partial.any():
            continue
        targets = [k for k in range(len(cats)) if pair.full[FIRST_CATEGORY_CHANNEL + k].any()
                   and not pair.partial[FIRST_CATEGORY_CHANNEL + k].any()]
        if not targets:
            continue
        partial = SemanticMap(pair.partial.astype(np.float32), pair.geometry, cats)
        res = pair.geometry.resolution_m
        per_target = not hasattr(imaginer, 'model')      # the prior-only baseline: one call each
        out = imaginer.imagine(partial, cats.names[targets[0]], n_steps=n_steps).imagined.data
        house = pair.full.any(axis=0) & ~pair.partial.any(axis=0)
        for k in targets:
            ch = FIRST_CATEGORY_CHANNEL + k
            if per_target:
                out = imaginer.imagine(partial, cats.names[k]).imagined.data
            prob = np.clip(out[ch], 0.0, 1.0)
            cell = divmod(int(np.argmax(prob)), prob.shape[1])
            edt = ndimage.distance_transform_edt(~pair.full[ch]) * res
            d = float(edt[cell]) if prob[cell] > 0 else float('inf')   # a flat channel: a miss
            dist.append(d)
            d1.append(d <= 1.0)
            d2.append(d <= 2.0)
            if with_auroc:
                aus.append(auroc(prob[house], pair.full[ch][house]))
    aus = [a for a in aus if not np.isnan(a)]
    return WaypointMetrics(len(dist), float(np.mean(d1)) if d1 else float('nan'),
                           float(np.mean(d2)) if d2 else float('nan'),
                           float(np.median(dist)) if dist else float('nan'),
                           float(np.mean(aus)) if aus else float('nan'))
