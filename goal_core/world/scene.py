"""The scene model: a house as rooms, doors and objects, all axis-aligned or yawed boxes.

World frame: x east, y north, z up (REP 103), metres; the house footprint spans
``x in [0, width_m]``, ``y in [0, depth_m]``, floor at z = 0. Rooms are axis-aligned
rectangles; doors are openings in the wall between two rooms; objects are boxes with a
yaw about +z. ``Scene.boxes()`` gives every solid (walls and objects) as ``Box`` records,
the one primitive the rasteriser and the renderer consume.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional, Tuple

Vec2 = Tuple[float, float]
Vec3 = Tuple[float, float, float]

WALL_LABEL = 'wall'
FLOOR_LABEL = 'floor'


@dataclass(frozen=True)
class Room:
    """Axis-aligned room rectangle ``[x0, x1] x [y0, y1]`` (metres)."""

    id: int
    kind: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def area_m2(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)

    @property
    def center(self) -> Vec2:
        return ((self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0)


@dataclass(frozen=True)
class Door:
    """An opening of ``width_m`` centred at ``center`` in the wall between two rooms.

    ``axis`` is the wall's direction: ``'x'`` for a wall running along x (at constant y),
    ``'y'`` for a wall running along y (at constant x).
    """

    rooms: Tuple[int, int]
    center: Vec2
    width_m: float
    axis: str


@dataclass(frozen=True)
class ObjectInstance:
    """A box-shaped object: ``center`` is the box centre (z included), ``size`` its full extents
    along its own x/y/z before the yaw rotation about +z (radians)."""

    id: int
    category: str
    center: Vec3
    size: Vec3
    yaw: float = 0.0
    room: Optional[int] = None


@dataclass(frozen=True)
class Box:
    """A solid box for rasterising and rendering. ``label`` is a category name, ``'wall'``
    or ``'floor'``; ``instance`` is the object id (-1 for walls and floor)."""

    center: Vec3
    size: Vec3
    yaw: float
    label: str
    instance: int = -1

    def footprint_corners(self) -> List[Vec2]:
        """The four (x, y) corners of the box's footprint, counter-clockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.size[0] / 2.0, self.size[1] / 2.0
        out = []
        for dx, dy in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)):
            out.append((self.center[0] + c * dx - s * dy, self.center[1] + s * dx + c * dy))
        return out


@dataclass
class Scene:
    """A house. Saved and loaded as JSON by ``goal_core.world.scene_io``."""

    width_m: float
    depth_m: float
    rooms: List[Room]
    doors: List[Door]
    objects: List[ObjectInstance]
    wall_height_m: float = 2.5
    wall_thickness_m: float = 0.1
    seed: Optional[int] = None
    category_set: str = 'mp3d21'
    name: str = ''
    metadata: dict = field(default_factory=dict)

    def room(self, room_id: int) -> Room:
        for r in self.rooms:
            if r.id == room_id:
                return r
        raise KeyError(f'no room with id {room_id}')

    def wall_boxes(self) -> List[Box]:
        """Wall segments along every room edge, with the door openings cut out."""
        t, h = self.wall_thickness_m, self.wall_height_m
        segments = set()
        for r in self.rooms:
            for axis, fixed, lo, hi in (('x', r.y0, r.x0, r.x1), ('x', r.y1, r.x0, r.x1),
                                        ('y', r.x0, r.y0, r.y1), ('y', r.x1, r.y0, r.y1)):
                for a, b in _cut_doors(axis, fixed, lo, hi, self.doors):
                    # Pad by half the thickness only at room corners, so walls meet there
                    # while door openings keep their full width.
                    a -= t / 2.0 if abs(a - lo) < 1e-9 else 0.0
                    b += t / 2.0 if abs(b - hi) < 1e-9 else 0.0
                    segments.add((axis, round(fixed, 4), round(a, 4), round(b, 4)))
        boxes = []
        for axis, fixed, a, b in sorted(segments):
            length = b - a
            if length <= 1e-6:
                continue
            mid = (a + b) / 2.0
            if axis == 'x':
                boxes.append(Box((mid, fixed, h / 2), (length, t, h), 0.0, WALL_LABEL))
            else:
                boxes.append(Box((fixed, mid, h / 2), (t, length, h), 0.0, WALL_LABEL))
        return boxes

    def object_boxes(self) -> List[Box]:
        return [Box(o.center, o.size, o.yaw, o.category, o.id) for o in self.objects]

    def boxes(self) -> List[Box]:
        """Every solid: walls, then objects."""
        return self.wall_boxes() + self.object_boxes()


def _cut_doors(axis: str, fixed: float, lo: float, hi: float, doors: List[Door]):
    """Sub-intervals of ``[lo, hi]`` on a wall line that no door opening covers."""
    holes = []
    for d in doors:
        if d.axis != axis:
            continue
        along, across = (d.center[0], d.center[1]) if axis == 'x' else (d.center[1], d.center[0])
        if abs(across - fixed) > 1e-3:
            continue
        holes.append((along - d.width_m / 2.0, along + d.width_m / 2.0))
    pieces, start = [], lo
    for a, b in sorted(holes):
        if b <= start or a >= hi:
            continue
        if a > start:
            pieces.append((start, a))
        start = max(start, b)
    if start < hi:
        pieces.append((start, hi))
    return pieces
