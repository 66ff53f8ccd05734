"""The segmentation label set, defined once.

Label ids match the procedural world's renderer (``goal_core.world.render``): ids
``0..20`` are the ``mp3d21`` object categories in ``MP3D21`` order, ``21`` is wall,
``22`` is floor. ``23`` = other: every surface of no known class. The renderer's id 23
(ceiling) lands there unchanged, and a consumer may also send low-confidence voxels
there (GOAL's ``process_segment``). ``IGNORE_LABEL`` (-1) marks points without a label: the
renderer's "no hit" value, skipped by losses and metrics.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from goal_core.categories import MP3D21

NUM_CATEGORIES = len(MP3D21)      # 21 object categories, ids 0..20
WALL_LABEL = NUM_CATEGORIES       # 21
FLOOR_LABEL = NUM_CATEGORIES + 1  # 22
OTHER_LABEL = NUM_CATEGORIES + 2  # 23
NUM_CLASSES = NUM_CATEGORIES + 3  # 24 network outputs
IGNORE_LABEL = -1

LABEL_NAMES: Tuple[str, ...] = MP3D21 + ('wall', 'floor', 'other')


def sanitize_labels(labels: np.ndarray) -> np.ndarray:
    """Map arbitrary integer labels to ``[-1, NUM_CLASSES)``: out-of-range ids become ``IGNORE_LABEL``."""
    out = np.asarray(labels).astype(np.int16, copy=True)
    out[(out < 0) | (out >= NUM_CLASSES)] = IGNORE_LABEL
    return out


def is_category(labels: np.ndarray) -> np.ndarray:
    """Bool mask of labels that are one of the 21 object categories."""
    labels = np.asarray(labels)
    return (labels >= 0) & (labels < NUM_CATEGORIES)
