"""Placing box objects inside one room without collisions or blocked doors.

Object frame convention: ``size = (w, d, h)`` is the extent along the object's own x
(width), y (depth) and z; the object's *front* is its local +y. Placed against a wall,
its back touches the wall's inner face and its front faces into the room.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import numpy as np

from goal_core.world.scene import Door, ObjectInstance, Room

SIDES = ('S', 'N', 'W', 'E')
_SIDE_YAW = {'S': 0.0, 'N': math.pi, 'W': -math.pi / 2, 'E': math.pi / 2}


@dataclass
class _Solid:
    corners: np.ndarray     # (4, 2) footprint
    z0: float
    z1: float
    obj_id: int             # -1 for keep-out zones


def footprint(center_xy, size_wd, yaw: float) -> np.ndarray:
    """(4, 2) counter-clockwise corners of a ``size_wd = (w, d)`` rectangle."""
    c, s = math.cos(yaw), math.sin(yaw)
    hx, hy = size_wd[0] / 2.0, size_wd[1] / 2.0
    local = np.array([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.asarray(center_xy, dtype=float)


def _overlap_2d(a: np.ndarray, b: np.ndarray, pad: float) -> bool:
    """Separating-axis test for two convex quads, ``pad`` metres of required gap."""
    amin, amax, bmin, bmax = a.min(axis=0), a.max(axis=0), b.min(axis=0), b.max(axis=0)
    if (amax + pad <= bmin).any() or (bmax + pad <= amin).any():
        return False
    for poly in (a, b):
        for k in range(4):
            edge = poly[(k + 1) % 4] - poly[k]
            axis = np.array([-edge[1], edge[0]])
            axis /= np.linalg.norm(axis) + 1e-12
            pa, pb = a @ axis, b @ axis
            if pa.max() + pad <= pb.min() or pb.max() + pad <= pa.min():
                return False
    return True


def local_to_world(center_xy, yaw: float, u: float, v: float) -> Tuple[float, float]:
    c, s = math.cos(yaw), math.sin(yaw)
    return center_xy[0] + c * u - s * v, center_xy[1] + s * u + c * v


class RoomPlacer:
    """Collision-checked placement of objects in one room; appends to ``objects``.

    ``interior`` is the room rectangle shrunk by half a wall thickness (the free floor).
    Door keep-out zones (door width + 0.3 m, ``keepout_depth_m`` deep) block every object.
    """

    def __init__(self, room: Room, doors: Sequence[Door], wall_thickness_m: float,
                 keepout_depth_m: float, rng: np.random.Generator, next_id: int,
                 wall_height_m: float = 2.5):
        t = wall_thickness_m / 2.0
        self.room = room
        self.interior = (room.x0 + t, room.y0 + t, room.x1 - t, room.y1 - t)
        self.rng = rng
        self.next_id = next_id
        self.wall_height_m = wall_height_m
        self.objects: List[ObjectInstance] = []
        self.solids: List[_Solid] = []
        self.doors = [d for d in doors if room.id in d.rooms]
        for d in self.doors:
            size = (d.width_m + 0.3, 2 * keepout_depth_m) if d.axis == 'x' else \
                (2 * keepout_depth_m, d.width_m + 0.3)
            self.solids.append(_Solid(footprint(d.center, size, 0.0), -1.0, 10.0, -1))

    # --- checks -------------------------------------------------------------------------
    def fits(self, corners: np.ndarray, z0: float, z1: float, ignore: Sequence[int] = (),
             pad: float = 0.02) -> bool:
        x0, y0, x1, y1 = self.interior
        if corners[:, 0].min() < x0 - 1e-6 or corners[:, 0].max() > x1 + 1e-6 or \
                corners[:, 1].min() < y0 - 1e-6 or corners[:, 1].max() > y1 + 1e-6:
            return False
        if z1 > self.wall_height_m:
            return False
        for s in self.solids:
            if s.obj_id in ignore or z1 <= s.z0 or z0 >= s.z1:
                continue
            if _overlap_2d(corners, s.corners, pad):
                return False
        return True

    def add(self, category: str, center_xy, size, yaw: float, z0: float = 0.0,
            ignore: Sequence[int] = (), pad: float = 0.02) -> Optional[ObjectInstance]:
        """Place if it fits; returns the object or ``None``."""
        corners = footprint(center_xy, size[:2], yaw)
        if not self.fits(corners, z0, z0 + size[2], ignore, pad):
            return None
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        obj = ObjectInstance(self.next_id, category,
                             (round(float(center_xy[0]), 4), round(float(center_xy[1]), 4),
                              round(z0 + size[2] / 2.0, 4)),
                             tuple(round(float(v), 4) for v in size), round(yaw, 6), self.room.id)
        self.next_id += 1
        self.objects.append(obj)
        self.solids.append(_Solid(corners, z0, z0 + size[2], obj.id))
        return obj

    def remove(self, obj: ObjectInstance) -> None:
        self.objects = [o for o in self.objects if o.id != obj.id]
        self.solids = [s for s in self.solids if s.obj_id != obj.id]

    # --- placement primitives -------------------------------------------------------------
    def wall_pose(self, side: str, along: float, depth: float):
        """Centre and yaw of an object with its back on wall ``side`` at fraction ``along``."""
        x0, y0, x1, y1 = self.interior
        if side in ('S', 'N'):
            x = x0 + along * (x1 - x0)
            y = y0 + depth / 2 if side == 'S' else y1 - depth / 2
        else:
            y = y0 + along * (y1 - y0)
            x = x0 + depth / 2 if side == 'W' else x1 - depth / 2
        return (x, y), _SIDE_YAW[side]

    def wall_length(self, side: str) -> float:
        x0, y0, x1, y1 = self.interior
        return (x1 - x0) if side in ('S', 'N') else (y1 - y0)

    def against_wall(self, category: str, size, z0: float = 0.0, sides: Sequence[str] = SIDES,
                     tries: int = 16, corner: bool = False, ignore: Sequence[int] = (),
                     pad: float = 0.02) -> Optional[ObjectInstance]:
        """Back to a random wall (optionally pushed into a corner)."""
        for _ in range(tries):
            side = sides[self.rng.integers(len(sides))]
            length = self.wall_length(side)
            half = size[0] / 2.0 / max(length, 1e-6)
            if half >= 0.5:
                continue
            along = (half if self.rng.random() < 0.5 else 1 - half) if corner else \
                self.rng.uniform(half, 1 - half)
            center, yaw = self.wall_pose(side, along, size[1])
            obj = self.add(category, center, size, yaw, z0, ignore, pad)
            if obj is not None:
                return obj
        return None

    def mounted(self, category: str, width: float, height: float, z_center: float,
                depth: float = 0.04, sides: Sequence[str] = SIDES, tries: int = 12):
        """A thin box on a wall (picture, wall tv, hanging towel)."""
        return self.against_wall(category, (width, depth, height), z_center - height / 2.0,
                                 sides, tries, pad=0.05)

    def free_standing(self, category: str, size, z0: float = 0.0, tries: int = 16,
                      yaw: Optional[float] = None, margin: float = 0.0):
        """Anywhere in the room (random yaw unless given)."""
        x0, y0, x1, y1 = self.interior
        r = math.hypot(size[0], size[1]) / 2.0 + margin
        if x1 - x0 <= 2 * r or y1 - y0 <= 2 * r:
            return None
        for _ in range(tries):
            c = (self.rng.uniform(x0 + r, x1 - r), self.rng.uniform(y0 + r, y1 - r))
            th = self.rng.uniform(-math.pi, math.pi) if yaw is None else yaw
            obj = self.add(category, c, size, th, z0)
            if obj is not None:
                return obj
        return None

    def on_top(self, support: ObjectInstance, category: str, size, u: float = 0.0,
               v: float = 0.0, yaw_offset: float = 0.0) -> Optional[ObjectInstance]:
        """On ``support``'s top at local offset (u, v) metres; collides with others only."""
        top = support.center[2] + support.size[2] / 2.0
        center = local_to_world(support.center[:2], support.yaw, u, v)
        return self.add(category, center, size, support.yaw + yaw_offset, top,
                        ignore=(support.id,), pad=0.0)

    def beside(self, anchor: ObjectInstance, category: str, size, side: int,
               gap: float = 0.05, z0: float = 0.0, align_back: bool = True):
        """Next to ``anchor`` along its width axis (``side`` -1 left, +1 right), same facing."""
        u = side * (anchor.size[0] / 2.0 + gap + size[0] / 2.0)
        v = -(anchor.size[1] - size[1]) / 2.0 if align_back else 0.0
        center = local_to_world(anchor.center[:2], anchor.yaw, u, v)
        return self.add(category, center, size, anchor.yaw, z0)

    def in_front(self, anchor: ObjectInstance, category: str, size, distance: float,
                 facing_back: bool = False, ignore_anchor: bool = False):
        """At ``distance`` metres (gap) in front of ``anchor``'s front face."""
        v = anchor.size[1] / 2.0 + distance + size[1] / 2.0
        center = local_to_world(anchor.center[:2], anchor.yaw, 0.0, v)
        yaw = anchor.yaw + (math.pi if facing_back else 0.0)
        return self.add(category, center, size, yaw,
                        ignore=(anchor.id,) if ignore_anchor else ())

    def around(self, table: ObjectInstance, category: str, size, max_count: int,
               tuck: float = 0.1) -> List[ObjectInstance]:
        """Chairs (or stools) facing ``table`` on its sides, long sides first."""
        slots = []
        w, d = table.size[0], table.size[1]
        for sgn in (-1, 1):                    # long sides (local y)
            n = max(1, int(w // (size[0] + 0.15)))
            for k in range(n):
                u = -w / 2 + (k + 0.5) * w / n
                slots.append((u, sgn * (d / 2 + size[1] / 2 - tuck), 0.0 if sgn < 0 else math.pi))
        for sgn in (-1, 1):                    # short ends
            slots.append((sgn * (w / 2 + size[1] / 2 - tuck), 0.0, sgn * math.pi / 2))
        placed = []
        for u, v, face in slots:
            if len(placed) >= max_count:
                break
            center = local_to_world(table.center[:2], table.yaw, u, v)
            obj = self.add(category, center, size, table.yaw + face, ignore=(table.id,), pad=0.02)
            if obj is not None:
                placed.append(obj)
        return placed
