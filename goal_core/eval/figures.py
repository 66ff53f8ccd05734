"""PNG figures of an evaluation: per-category SR and trajectories over true/imagined maps."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from goal_core.atomic import atomic_save_with
from goal_core.eval.metrics import per_category_sr
from goal_core.eval.records import EpisodeRecord
from goal_core.maps import FIRST_CATEGORY_CHANNEL, FREE_CHANNEL, OBSTACLE_CHANNEL, SemanticMap


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def map_image(data: np.ndarray, target_channel: Optional[int] = None) -> np.ndarray:
    """(H, W, 3) float RGB of a (C, H, W) map: unknown white, free light grey, obstacle dark,
    objects in a fixed palette, the target channel in magenta. Rows are NOT flipped."""
    import matplotlib
    c, h, w = data.shape
    img = np.ones((h, w, 3))
    img[data[FREE_CHANNEL] > 0.5] = (0.88, 0.88, 0.88)
    img[data[OBSTACLE_CHANNEL] > 0.5] = (0.35, 0.35, 0.35)
    colors = matplotlib.colormaps['tab20'].resampled(max(c - FIRST_CATEGORY_CHANNEL, 1))
    for k in range(FIRST_CATEGORY_CHANNEL, c):
        img[data[k] > 0.5] = colors(k - FIRST_CATEGORY_CHANNEL)[:3]
    if target_channel is not None:
        img[data[target_channel] > 0.5] = (1.0, 0.0, 1.0)
    return img


def plot_category_sr(records_by_policy: Dict[str, Sequence[EpisodeRecord]], path) -> None:
    """Grouped bars: SR per target category for each policy."""
    plt = _plt()
    cats = sorted({r.target for recs in records_by_policy.values() for r in recs})
    fig, ax = plt.subplots(figsize=(max(6, 0.6 * len(cats) * max(1, len(records_by_policy))), 4))
    width = 0.8 / max(1, len(records_by_policy))
    for i, (pol, recs) in enumerate(records_by_policy.items()):
        sr = per_category_sr(recs)
        vals = [100 * sr.get(c, (np.nan, 0))[0] for c in cats]
        ax.bar(np.arange(len(cats)) + i * width, vals, width, label=pol)
    ax.set_xticks(np.arange(len(cats)) + 0.4 - width / 2)
    ax.set_xticklabels(cats, rotation=45, ha='right')
    ax.set_ylabel('SR (%)')
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8)
    ax.set_title('Success rate per target category')
    fig.tight_layout()
    atomic_save_with(path, lambda p: fig.savefig(p, dpi=110), suffix='.png')
    plt.close(fig)


def plot_trajectory(record: EpisodeRecord, truth: SemanticMap, path,
                    maps: Optional[dict] = None) -> None:
    """Trajectory over the true map, and over the agent's final and imagined maps if given."""
    plt = _plt()
    geo = truth.geometry
    ch = truth.categories.channel(record.target)
    panels = [('true map', truth.data)]
    if maps is not None and 'partial' in maps:
        panels.append(('agent map (end)', maps['partial']))
    if maps is not None and 'imagined' in maps:
        panels.append(('last imagination', maps['imagined']))
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 5), squeeze=False)
    res = geo.resolution_m
    win_origin = tuple(maps['origin_xy_m']) if maps is not None and 'origin_xy_m' in maps \
        else geo.origin_xy_m
    if maps is not None and 'full_origin_xy_m' in maps:
        full_origin = tuple(maps['full_origin_xy_m'])
    elif record.map_origin_xy_m is not None:
        full_origin = tuple(record.map_origin_xy_m)
    else:   # an old record: where its waypoints lie is unknown
        full_origin = None
    traj = np.asarray(record.trajectory) if record.trajectory else np.zeros((0, 2))
    for k, (ax, (title, data)) in enumerate(zip(axes[0], panels)):
        ox, oy = geo.origin_xy_m if k == 0 else win_origin
        h, w = np.asarray(data).shape[-2:]
        ax.imshow(map_image(np.asarray(data, np.float32), ch), origin='lower',
                  extent=(ox, ox + w * res, oy, oy + h * res), interpolation='nearest')
        if len(traj):
            ax.plot(traj[:, 0], traj[:, 1], '-', color='tab:blue', lw=1.2)
            ax.plot(traj[0, 0], traj[0, 1], 'o', color='tab:green', ms=6)
            ax.plot(traj[-1, 0], traj[-1, 1], 'x', color='k', ms=8)
        wp = waypoint_xy_m(record, res, full_origin)
        if len(wp):
            ax.plot(wp[:, 0], wp[:, 1], '+', color='tab:orange', ms=7)
        ax.set_title(title)
        ax.set_axis_off()
    status = 'success' if record.success else 'failure'
    fig.suptitle(f'{record.policy}: {record.episode_id} -> {record.target} ({status}, '
                 f'SPL {record.spl:.2f}, {record.steps} steps)')
    fig.tight_layout()
    atomic_save_with(path, lambda p: fig.savefig(p, dpi=90), suffix='.png')
    plt.close(fig)


def waypoint_xy_m(record: EpisodeRecord, resolution_m: float,
                  origin_xy_m: Optional[Tuple[float, float]] = None) -> np.ndarray:
    """(N, 2) world metres of the record's waypoints (cell centres of the agent's map whose
    corner is ``origin_xy_m``, by default the record's own); empty when it is unknown."""
    origin = origin_xy_m if origin_xy_m is not None else record.map_origin_xy_m
    if origin is None or not record.waypoints:
        return np.zeros((0, 2))
    rc = np.asarray([[row, col] for _, row, col, _src in record.waypoints], np.float64)
    return np.stack([origin[0] + (rc[:, 1] + 0.5) * resolution_m,
                     origin[1] + (rc[:, 0] + 0.5) * resolution_m], axis=1)


def load_maps(out_dir, episode_id: str) -> Optional[dict]:
    p = Path(out_dir) / 'maps' / f'{episode_id}.npz'
    if not p.exists():
        return None
    with np.load(p) as z:
        return {k: z[k] for k in z.files}
