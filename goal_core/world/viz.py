"""Pictures of semantic maps (PNG with a legend), for people rather than programs."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from goal_core.atomic import atomic_save_with
from goal_core.maps import FIRST_CATEGORY_CHANNEL, SemanticMap

FREE_RGB = (0.93, 0.93, 0.93)
OBSTACLE_RGB = (0.35, 0.35, 0.35)
UNKNOWN_RGB = (1.0, 1.0, 1.0)


def category_colours(n: int) -> np.ndarray:
    """(n, 3) distinct RGB colours in [0, 1] (tab20 then tab20b)."""
    import matplotlib
    cmaps = [matplotlib.colormaps['tab20'], matplotlib.colormaps['tab20b']]
    cols = [cmaps[k // 20](k % 20)[:3] for k in range(n)]
    return np.array(cols, dtype=np.float32)


def semantic_to_rgb(sem: SemanticMap, threshold: float = 0.5) -> np.ndarray:
    """(H, W, 3) float image in map orientation (row 0 = lowest y; flip to display).

    Category colours are drawn over obstacle over free; where categories overlap the one
    covering fewer cells wins (a cushion shows on its sofa).
    """
    h, w = sem.geometry.shape
    img = np.ones((h, w, 3), np.float32) * np.array(UNKNOWN_RGB, np.float32)
    img[sem.free > threshold] = FREE_RGB
    img[sem.obstacle > threshold] = OBSTACLE_RGB
    cols = category_colours(len(sem.categories))
    layers = sem.objects > threshold
    for k in np.argsort(-layers.reshape(len(layers), -1).sum(axis=1), kind='stable'):
        img[layers[k]] = cols[k]
    return img


def save_semantic_png(sem: SemanticMap, path, title: str = '',
                      overlay: Optional[np.ndarray] = None,
                      points_xy: Sequence = ()) -> Path:
    """Write a PNG of ``sem`` (rows flipped so +y is up) with a legend of present categories.

    ``overlay``: optional (H, W) bool drawn as a translucent blue layer (e.g. a mask).
    ``points_xy``: optional world points drawn as red dots.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    img = semantic_to_rgb(sem)
    if overlay is not None:
        img = np.where(overlay[..., None], 0.6 * img + 0.4 * np.array([0.2, 0.4, 1.0]), img)
        img = np.clip(img, 0.0, 1.0)
    x0, x1, y0, y1 = sem.geometry.extent_m
    fig, ax = plt.subplots(figsize=(10, 10 * (y1 - y0) / max(x1 - x0, 1e-6) + 0.5), dpi=100)
    ax.imshow(np.flipud(img), extent=(x0, x1, y0, y1), interpolation='nearest')
    for x, y in points_xy:
        ax.plot(x, y, 'r.', markersize=4)
    cols = category_colours(len(sem.categories))
    present = [k for k in range(len(sem.categories))
               if (sem.data[FIRST_CATEGORY_CHANNEL + k] > 0.5).any()]
    handles = [Patch(color=FREE_RGB, label='free'), Patch(color=OBSTACLE_RGB, label='obstacle')]
    handles += [Patch(color=cols[k], label=sem.categories.names[k]) for k in present]
    ax.legend(handles=handles, loc='upper left', bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path = Path(path)
    atomic_save_with(path, lambda p: fig.savefig(p, format='png'), suffix='.png')
    plt.close(fig)
    return path


_ROOM_ABBREV = {'living_room': 'LIV', 'kitchen': 'KIT', 'dining_room': 'DIN', 'bedroom': 'BED',
                'bathroom': 'BATH', 'office': 'OFF', 'hallway': 'HALL', 'gym': 'GYM',
                'closet': 'CL'}


def save_houses_png(houses: Sequence, path, ncols: int = 3, label_rooms: bool = True) -> Path:
    """Write a PNG of several houses side by side.

    ``houses``: ``(title, Scene, GroundTruthMap)`` triples; each panel shows the semantic map
    (rows flipped so +y is up), door centres as small dark-red ticks and, with
    ``label_rooms``, each room's kind abbreviated at its centre.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    n = len(houses)
    if n == 0:
        raise ValueError('save_houses_png needs at least one house')
    ncols = max(1, min(ncols, n))
    nrows = (n + ncols - 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(6 * ncols, 6 * nrows), dpi=100,
                             squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.axis('off')
    for ax, (title, scene, gt) in zip(axes.ravel(), houses):
        sem = gt.semantic
        x0, x1, y0, y1 = sem.geometry.extent_m
        ax.imshow(np.flipud(semantic_to_rgb(sem)), extent=(x0, x1, y0, y1),
                  interpolation='nearest')
        for d in scene.doors:
            ax.plot(*d.center, marker='|' if d.axis == 'x' else '_', color='darkred',
                    markersize=5)
        if label_rooms:
            for r in scene.rooms:
                ax.text(*r.center, _ROOM_ABBREV.get(r.kind, r.kind[:4]), fontsize=6,
                        ha='center', va='center', color='navy')
        ax.set_title(title, fontsize=9)
        ax.set_xlabel('x (m)', fontsize=7)
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    path = Path(path)
    atomic_save_with(path, lambda p: fig.savefig(p, format='png'), suffix='.png')
    plt.close(fig)
    return path
