"""Object shapes made of parts: what an object looks like inside its bounding box.

Every object of a scene is a yawed box (``ObjectInstance``: centre, size, yaw); its footprint
is what the maps, the planner and the 2-D visibility use. With the ``'box'`` style (the
default, every world until now) the renderer draws that box as one solid. With ``'parts'``
six categories that a solid box makes indistinguishable from other furniture (a
free-standing sink is a chest-of-drawers-sized box, a shower a tall cabinet;
``models/segmentation_spunet16.md``, session 25) are drawn as several solid parts, all
inside the same bounding box, so footprints and maps do not change:

=============  ==================================================================
sink           a bowl (floor slab and four rim walls); free-standing ones (>= 0.45 m
               tall) sit on a pedestal against the back
shower         a low tray, panels on the back and both sides, a half-width front
               panel (the entrance beside it)
counter        a worktop slab overhanging a body that is recessed at the front, on a
               plinth with a toe-kick recess
stool          a seat slab on four legs
fireplace      a hearth, two pillars, a mantel and a lintel around a firebox opening
               with a back wall
gym_equipment  a deck, two uprights at the back and a handlebar between them
=============  ==================================================================

Local frame: x along the object's width (``size[0]``), y along its depth (``size[1]``;
``-y`` is the back, against the wall for objects placed ``against_wall``), z up from the
object's bottom. Numpy-free, lengths in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Tuple

#: Object styles ``build_scene_mesh`` accepts (``HouseConfig.object_style``).
OBJECT_STYLES = ('box', 'parts')

#: The categories the ``'parts'`` style draws in parts (all others stay one box).
PART_CATEGORIES = ('sink', 'shower', 'counter', 'stool', 'fireplace', 'gym_equipment')

# (x0, x1, y0, y1, z0, z1) in the local frame, z from the object's bottom, and optionally a
# 7th value: the part's tint (see ``PartBox.tint``).
Part = Tuple[float, ...]

#: Tint of a fireplace's firebox (soot): its colour is the material's times this.
SOOT_TINT = 0.25


@dataclass(frozen=True)
class PartBox:
    """One solid part in the world frame: ``center`` (x, y, z) and ``size`` (x, y, z) metres,
    the object's yaw; ``tint`` multiplies the object's colour on this part (1 = unchanged)."""

    center: Tuple[float, float, float]
    size: Tuple[float, float, float]
    tint: float = 1.0


def _sink(X, Y, Z) -> List[Part]:
    rim = min(0.05, X / 6, Y / 6)
    if Z >= 0.45:                                   # free-standing: pedestal + bowl
        bowl = min(0.2, Z / 3)
        top = Z - bowl
        px = min(0.12, X / 4)
        parts = [(-px, px, -Y / 2, -Y / 2 + min(0.25, Y / 2), 0.0, top)]
    else:                                           # a basin on a counter
        bowl, top, parts = Z, 0.0, []
    floor = min(0.04, bowl / 4)
    parts.append((-X / 2, X / 2, -Y / 2, Y / 2, top, top + floor))
    parts += _rim(X, Y, top, Z, rim)
    return parts


def _rim(X, Y, z0, z1, w) -> List[Part]:
    """Four walls of thickness ``w`` around the footprint's edge."""
    return [(-X / 2, X / 2, -Y / 2, -Y / 2 + w, z0, z1), (-X / 2, X / 2, Y / 2 - w, Y / 2, z0, z1),
            (-X / 2, -X / 2 + w, -Y / 2 + w, Y / 2 - w, z0, z1),
            (X / 2 - w, X / 2, -Y / 2 + w, Y / 2 - w, z0, z1)]


def _shower(X, Y, Z) -> List[Part]:
    tray = min(0.1, Z / 10)
    w = min(0.04, X / 10, Y / 10)
    return [(-X / 2, X / 2, -Y / 2, Y / 2, 0.0, tray),
            (-X / 2, X / 2, -Y / 2, -Y / 2 + w, tray, Z),                 # back
            (-X / 2, -X / 2 + w, -Y / 2 + w, Y / 2, tray, Z),             # sides
            (X / 2 - w, X / 2, -Y / 2 + w, Y / 2, tray, Z),
            (0.0, X / 2 - w, Y / 2 - w, Y / 2, tray, 0.95 * Z)]           # half front


def _counter(X, Y, Z) -> List[Part]:
    top = min(0.04, Z / 10)
    plinth = min(0.1, Z / 5)
    over = min(0.05, Y / 8)
    kick = min(0.12, Y / 4)
    return [(-X / 2, X / 2, -Y / 2, Y / 2, Z - top, Z),
            (-X / 2, X / 2, -Y / 2, Y / 2 - over, plinth, Z - top),
            (-X / 2, X / 2, -Y / 2, Y / 2 - kick, 0.0, plinth)]


def _stool(X, Y, Z) -> List[Part]:
    seat = min(0.05, Z / 4)
    leg = min(0.04, X / 5, Y / 5)
    inset = min(0.03, X / 10, Y / 10)
    parts = [(-X / 2, X / 2, -Y / 2, Y / 2, Z - seat, Z)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            x = sx * (X / 2 - inset - leg / 2)
            y = sy * (Y / 2 - inset - leg / 2)
            parts.append((x - leg / 2, x + leg / 2, y - leg / 2, y + leg / 2, 0.0, Z - seat))
    return parts


def _fireplace(X, Y, Z) -> List[Part]:
    hearth = min(0.08, Z / 10)
    mantel = min(0.1, Z / 8)
    pillar = min(0.25, X / 4)
    back = min(0.12, Y / 3)
    opening_top = min(0.75, 0.7 * Z)
    inner = (-X / 2 + pillar, X / 2 - pillar)
    return [(-X / 2, X / 2, -Y / 2, Y / 2, 0.0, hearth),
            (-X / 2, inner[0], -Y / 2, Y / 2, hearth, Z - mantel),
            (inner[1], X / 2, -Y / 2, Y / 2, hearth, Z - mantel),
            (-X / 2, X / 2, -Y / 2, Y / 2, Z - mantel, Z),
            (inner[0], inner[1], -Y / 2, Y / 2, opening_top, Z - mantel),
            (inner[0], inner[1], -Y / 2, -Y / 2 + back, hearth, opening_top, SOOT_TINT)]


def _gym(X, Y, Z) -> List[Part]:
    deck = min(0.15, Z / 4)
    post = min(0.06, X / 6, Y / 6)
    bar = min(0.05, Z / 10)
    reach = min(0.3, Y / 3)
    return [(-X / 2, X / 2, -Y / 2, Y / 2, 0.0, deck),
            (-X / 2, -X / 2 + post, -Y / 2, -Y / 2 + post, deck, Z),
            (X / 2 - post, X / 2, -Y / 2, -Y / 2 + post, deck, Z),
            (-X / 2, X / 2, -Y / 2, -Y / 2 + reach, Z - bar, Z)]


_SHAPES = {'sink': _sink, 'shower': _shower, 'counter': _counter, 'stool': _stool,
           'fireplace': _fireplace, 'gym_equipment': _gym}


def object_parts(category: str, size, style: str = 'box') -> List[Part]:
    """The solid parts of an object of ``category`` and full extents ``size`` (x, y, z
    metres), as (x0, x1, y0, y1, z0, z1[, tint]) in its local frame (module doc); every part
    lies inside the bounding box and has positive extents. ``'box'`` style, or a category
    without a shape: the whole box."""
    if style not in OBJECT_STYLES:
        raise ValueError(f'object style must be one of {OBJECT_STYLES}, got {style!r}')
    X, Y, Z = (float(s) for s in size)
    if style == 'box' or category not in _SHAPES:
        return [(-X / 2, X / 2, -Y / 2, Y / 2, 0.0, Z)]
    parts = [p for p in _SHAPES[category](X, Y, Z)
             if p[1] - p[0] > 1e-6 and p[3] - p[2] > 1e-6 and p[5] - p[4] > 1e-6]
    return parts or [(-X / 2, X / 2, -Y / 2, Y / 2, 0.0, Z)]


def part_boxes(center, size, yaw: float, category: str, style: str = 'box') -> List[PartBox]:
    """Each part of an object (``object_parts``) in the world frame, with the object's yaw:
    the boxes a renderer draws for it."""
    c, s = math.cos(yaw), math.sin(yaw)
    bottom = float(center[2]) - float(size[2]) / 2.0
    out = []
    for part in object_parts(category, size, style):
        x0, x1, y0, y1, z0, z1 = part[:6]
        lx, ly = (x0 + x1) / 2.0, (y0 + y1) / 2.0
        out.append(PartBox((float(center[0]) + c * lx - s * ly,
                            float(center[1]) + s * lx + c * ly, bottom + (z0 + z1) / 2.0),
                           (x1 - x0, y1 - y0, z1 - z0),
                           float(part[6]) if len(part) > 6 else 1.0))
    return out
