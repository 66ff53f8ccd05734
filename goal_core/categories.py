"""Object category sets: the single source of truth for names and their order.

``mp3d21`` is the default set: the Matterport3D ObjectNav order that the LLM prior
matrices, the semantic map channels 2.. and the segmentation labels all use.
``hm3d6`` and ``gibson15`` are subsets expressed as indices into their own order, and
``hm3d6`` also maps onto ``mp3d21`` (``to_mp3d21``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, Optional, Tuple

from goal_core.channels import FIRST_CATEGORY_CHANNEL

MP3D21: Tuple[str, ...] = (
    'chair', 'table', 'picture', 'cabinet', 'cushion', 'sofa', 'bed', 'chest_of_drawers',
    'plant', 'sink', 'toilet', 'stool', 'towel', 'tv_monitor', 'shower', 'bathtub',
    'counter', 'fireplace', 'gym_equipment', 'seating', 'clothes',
)

HM3D6: Tuple[str, ...] = ('chair', 'bed', 'plant', 'toilet', 'tv_monitor', 'sofa')

# SemExp / PONI Gibson object list (the 15 COCO classes).
GIBSON15: Tuple[str, ...] = (
    'chair', 'couch', 'potted_plant', 'bed', 'toilet', 'tv', 'dining_table', 'oven',
    'sink', 'refrigerator', 'book', 'clock', 'vase', 'cup', 'bottle',
)


class UnknownCategoryError(KeyError):
    """A category name that the active category set does not contain."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable.
        return str(self.args[0])


@dataclass(frozen=True)
class CategorySet:
    """An ordered list of object categories.

    Attributes:
        name: registry key, e.g. ``'mp3d21'``.
        names: category names; index ``k`` is semantic-map channel ``2 + k``.
        to_mp3d21: for each category, its index in ``MP3D21`` (``None`` where it has none).
    """

    name: str
    names: Tuple[str, ...]
    to_mp3d21: Tuple[Optional[int], ...]

    def __len__(self) -> int:
        return len(self.names)

    def index(self, category: str) -> int:
        """Index of ``category`` in this set; raises ``UnknownCategoryError`` with the choices."""
        try:
            return self.names.index(category)
        except ValueError:
            raise UnknownCategoryError(
                f'unknown category {category!r} for category set {self.name!r}; '
                f'known: {", ".join(self.names)}') from None

    def channel(self, category: str) -> int:
        """Semantic-map channel of ``category`` (``FIRST_CATEGORY_CHANNEL + index``)."""
        return FIRST_CATEGORY_CHANNEL + self.index(category)


def _mapping(names: Tuple[str, ...], aliases: Dict[str, str]) -> Tuple[Optional[int], ...]:
    out = []
    for n in names:
        m = aliases.get(n, n)
        out.append(MP3D21.index(m) if m in MP3D21 else None)
    return tuple(out)


_GIBSON_ALIASES = {'couch': 'sofa', 'potted_plant': 'plant', 'tv': 'tv_monitor',
                   'dining_table': 'table'}

CATEGORY_SETS: Dict[str, CategorySet] = {
    'mp3d21': CategorySet('mp3d21', MP3D21, tuple(range(len(MP3D21)))),
    'hm3d6': CategorySet('hm3d6', HM3D6, _mapping(HM3D6, {})),
    'gibson15': CategorySet('gibson15', GIBSON15, _mapping(GIBSON15, _GIBSON_ALIASES)),
}

DEFAULT_CATEGORY_SET = 'mp3d21'


def get_category_set(name: str = DEFAULT_CATEGORY_SET) -> CategorySet:
    """Look up a category set by name, with a clear error listing the known sets."""
    try:
        return CATEGORY_SETS[name]
    except KeyError:
        raise UnknownCategoryError(
            f'unknown category set {name!r}; known: {", ".join(CATEGORY_SETS)}') from None
