"""Scenes as JSON documents: save, load, validate (schema: ``docs/scene.schema.json``).

A bad document raises ``SceneFormatError`` naming the field, e.g.
``objects[3].size: expected 3 positive numbers``. ``scene_from_seed_or_file`` lets every
tool that takes a seed also take a scene file.

Scene files are not trusted: before anything is built (a map allocates C x H x W cells for
the footprint), ``load_scene`` checks the documented upper bounds below (sides at most
``MAX_SIDE_M`` = 200 m, object extents, wall sizes, object/room/door counts, object and
door centres inside the footprint), the file size and the nesting depth; each failure is a
``SceneFormatError`` naming the field.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Dict, List, Union

from goal_core.atomic import atomic_write_json
from goal_core.categories import UnknownCategoryError, get_category_set
from goal_core.world.scene import Door, ObjectInstance, Room, Scene

FORMAT_NAME = 'goal-scene'
FORMAT_VERSION = 1

# Upper bounds (docs/world.md, docs/scene.schema.json).
MAX_SIDE_M = 200.0            # width_m, depth_m
MAX_OBJECT_SIZE_M = 50.0      # each extent of an object box, a door width
MAX_WALL_HEIGHT_M = 20.0      # wall_height_m; object centres z in [0, this]
MAX_WALL_THICKNESS_M = 2.0
MAX_ABS_YAW_RAD = 1000.0
MAX_ROOMS = 1000
MAX_DOORS = 5000
MAX_OBJECTS = 20000
MAX_DEPTH = 32                # nesting of the document (metadata included)
MAX_SCENE_BYTES = 16 << 20
_EPS = 1e-6


class SceneFormatError(ValueError):
    """A scene document that does not follow the format; the message names the field."""


def scene_to_dict(scene: Scene) -> Dict[str, Any]:
    return {
        'format': FORMAT_NAME, 'version': FORMAT_VERSION, 'name': scene.name, 'seed': scene.seed,
        'category_set': scene.category_set, 'width_m': scene.width_m, 'depth_m': scene.depth_m,
        'wall_height_m': scene.wall_height_m, 'wall_thickness_m': scene.wall_thickness_m,
        'rooms': [{'id': r.id, 'kind': r.kind, 'x0': r.x0, 'y0': r.y0, 'x1': r.x1, 'y1': r.y1}
                  for r in scene.rooms],
        'doors': [{'rooms': list(d.rooms), 'center': list(d.center), 'width_m': d.width_m,
                   'axis': d.axis} for d in scene.doors],
        'objects': [{'id': o.id, 'category': o.category, 'center': list(o.center),
                     'size': list(o.size), 'yaw': o.yaw, 'room': o.room} for o in scene.objects],
        'metadata': scene.metadata,
    }


def save_scene(scene: Scene, path) -> Path:
    """Write ``scene`` as JSON (atomically)."""
    path = Path(path)
    atomic_write_json(path, scene_to_dict(scene))
    return path


def load_scene(path) -> Scene:
    """Read and validate a scene JSON file."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_SCENE_BYTES:
            raise SceneFormatError(f'{path}: {size} bytes, more than {MAX_SCENE_BYTES}')
        doc = json.loads(path.read_bytes().decode('utf-8'))
    except FileNotFoundError:
        raise SceneFormatError(f'{path}: no such scene file') from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneFormatError(f'{path}: not valid JSON: {exc}') from None
    except RecursionError:
        raise SceneFormatError(f'{path}: not valid JSON: nested too deeply') from None
    try:
        return scene_from_dict(doc)
    except SceneFormatError as exc:
        raise SceneFormatError(f'{path}: {exc}') from None


def scene_from_seed_or_file(spec: Union[str, int]) -> Scene:
    """An integer seed (``'42'``) generates a house; anything else is a scene file path."""
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().lstrip('-').isdigit()):
        from goal_core.world.house import generate_house
        return generate_house(int(spec))
    if not Path(spec).exists():
        raise SceneFormatError(f'{spec!r} is neither an integer seed nor an existing scene file')
    return load_scene(spec)


# --- validation -----------------------------------------------------------------------------
def _get(doc: Dict, key: str, where: str):
    if key not in doc:
        raise SceneFormatError(f'{where}{key}: missing')
    return doc[key]


def _number(v, where: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise SceneFormatError(f'{where}: expected a number, got {v!r}')
    if positive and v <= 0:
        raise SceneFormatError(f'{where}: expected a positive number, got {v!r}')
    return float(v)


def _at_most(v: float, limit: float, where: str) -> float:
    if v > limit:
        raise SceneFormatError(f'{where}: at most {limit:g}, got {v!r}')
    return v


def _depth(doc) -> int:
    """Nesting depth of a parsed JSON value (iterative: no recursion on hostile input)."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            deepest = max(deepest, d)
            if d > MAX_DEPTH:
                return d
            stack.extend((x, d + 1) for x in (v.values() if isinstance(v, dict) else v))
    return deepest


def _count(items: List, limit: int, where: str) -> List:
    if len(items) > limit:
        raise SceneFormatError(f'{where}: at most {limit} entries, got {len(items)}')
    return items


def _inside(v: tuple, width: float, depth: float, where: str, z_max: float = None) -> tuple:
    ok = -_EPS <= v[0] <= width + _EPS and -_EPS <= v[1] <= depth + _EPS
    if z_max is not None:
        ok = ok and -_EPS <= v[2] <= z_max + _EPS
    if not ok:
        box = f'[0, {width}] x [0, {depth}]' + (f' x [0, {z_max}]' if z_max is not None else '')
        raise SceneFormatError(f'{where}: outside the footprint {box}, got {list(v)}')
    return v


def _int(v, where: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise SceneFormatError(f'{where}: expected an integer, got {v!r}')
    return v


def _vector(v, n: int, where: str, positive: bool = False) -> tuple:
    ok = isinstance(v, list) and len(v) == n and all(
        not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
        and (x > 0 or not positive) for x in v)
    if not ok:
        raise SceneFormatError(f'{where}: expected {n} {"positive " if positive else ""}'
                               f'numbers, got {v!r}')
    return tuple(float(x) for x in v)


def _mapping(v, where: str) -> Dict:
    if not isinstance(v, dict):
        raise SceneFormatError(f'{where}: expected an object, got {type(v).__name__}')
    return v


def _list(v, where: str) -> List:
    if not isinstance(v, list):
        raise SceneFormatError(f'{where}: expected a list, got {type(v).__name__}')
    return v


def scene_from_dict(doc: Any) -> Scene:
    """Validate a parsed JSON document and build the ``Scene``."""
    doc = _mapping(doc, 'document')
    if _depth(doc) > MAX_DEPTH:
        raise SceneFormatError(f'document: nested more than {MAX_DEPTH} levels')
    if doc.get('format', FORMAT_NAME) != FORMAT_NAME:
        raise SceneFormatError(f'format: expected {FORMAT_NAME!r}, got {doc.get("format")!r}')
    if doc.get('version', FORMAT_VERSION) != FORMAT_VERSION:
        raise SceneFormatError(f'version: expected {FORMAT_VERSION}, got {doc.get("version")!r}')
    cat_set = doc.get('category_set', 'mp3d21')
    try:
        cats = get_category_set(cat_set)
    except UnknownCategoryError as exc:
        raise SceneFormatError(f'category_set: {exc}') from None
    width = _at_most(_number(_get(doc, 'width_m', ''), 'width_m', positive=True), MAX_SIDE_M,
                     'width_m')
    depth = _at_most(_number(_get(doc, 'depth_m', ''), 'depth_m', positive=True), MAX_SIDE_M,
                     'depth_m')
    wall_h = _at_most(_number(doc.get('wall_height_m', 2.5), 'wall_height_m', True),
                      MAX_WALL_HEIGHT_M, 'wall_height_m')
    wall_t = _at_most(_number(doc.get('wall_thickness_m', 0.1), 'wall_thickness_m', True),
                      MAX_WALL_THICKNESS_M, 'wall_thickness_m')
    room_docs = _count(_list(_get(doc, 'rooms', ''), 'rooms'), MAX_ROOMS, 'rooms')
    door_docs = _count(_list(doc.get('doors', []), 'doors'), MAX_DOORS, 'doors')
    object_docs = _count(_list(doc.get('objects', []), 'objects'), MAX_OBJECTS, 'objects')
    rooms = [_room(r, f'rooms[{i}]', width, depth) for i, r in enumerate(room_docs)]
    if not rooms:
        raise SceneFormatError('rooms: expected at least one room')
    room_ids = [r.id for r in rooms]
    _unique(room_ids, 'rooms', 'id')
    doors = [_door(d, f'doors[{i}]', set(room_ids), width, depth)
             for i, d in enumerate(door_docs)]
    objects = [_object(o, f'objects[{i}]', cats, set(room_ids), width, depth)
               for i, o in enumerate(object_docs)]
    _unique([o.id for o in objects], 'objects', 'id')
    seed = doc.get('seed')
    if seed is not None:
        _int(seed, 'seed')
    name = doc.get('name', '')
    if not isinstance(name, str):
        raise SceneFormatError(f'name: expected a string, got {name!r}')
    return Scene(width, depth, rooms, doors, objects, wall_height_m=wall_h,
                 wall_thickness_m=wall_t, seed=seed, category_set=cats.name, name=name,
                 metadata=_mapping(doc.get('metadata', {}), 'metadata'))


def _unique(ids: List[int], where: str, key: str) -> None:
    seen = set()
    for i, v in enumerate(ids):
        if v in seen:
            raise SceneFormatError(f'{where}[{i}].{key}: duplicate id {v}')
        seen.add(v)


def _room(d, where: str, width: float, depth: float) -> Room:
    d = _mapping(d, where)
    w = where + '.'
    kind = _get(d, 'kind', w)
    if not isinstance(kind, str) or not kind:
        raise SceneFormatError(f'{w}kind: expected a non-empty string, got {kind!r}')
    x0, y0, x1, y1 = (_number(_get(d, k, w), w + k) for k in ('x0', 'y0', 'x1', 'y1'))
    if not x1 > x0:
        raise SceneFormatError(f'{w}x1: expected x1 > x0 ({x1} <= {x0})')
    if not y1 > y0:
        raise SceneFormatError(f'{w}y1: expected y1 > y0 ({y1} <= {y0})')
    eps = 1e-6
    if x0 < -eps or y0 < -eps or x1 > width + eps or y1 > depth + eps:
        raise SceneFormatError(f'{where}: rectangle [{x0}, {x1}] x [{y0}, {y1}] leaves the '
                               f'footprint [0, {width}] x [0, {depth}]')
    return Room(_int(_get(d, 'id', w), w + 'id'), kind, x0, y0, x1, y1)


def _door(d, where: str, room_ids: set, width: float, depth: float) -> Door:
    d = _mapping(d, where)
    w = where + '.'
    rooms = _get(d, 'rooms', w)
    if not (isinstance(rooms, list) and len(rooms) == 2 and
            all(isinstance(r, int) and not isinstance(r, bool) for r in rooms)):
        raise SceneFormatError(f'{w}rooms: expected 2 room ids, got {rooms!r}')
    for r in rooms:
        if r not in room_ids:
            raise SceneFormatError(f'{w}rooms: no room with id {r}')
    axis = _get(d, 'axis', w)
    if axis not in ('x', 'y'):
        raise SceneFormatError(f"{w}axis: expected 'x' (wall along x) or 'y', got {axis!r}")
    center = _inside(_vector(_get(d, 'center', w), 2, w + 'center'), width, depth, w + 'center')
    door_w = _at_most(_number(_get(d, 'width_m', w), w + 'width_m', positive=True),
                      MAX_OBJECT_SIZE_M, w + 'width_m')
    return Door((rooms[0], rooms[1]), center, door_w, axis)


def _object(d, where: str, cats, room_ids: set, width: float, depth: float) -> ObjectInstance:
    d = _mapping(d, where)
    w = where + '.'
    cat = _get(d, 'category', w)
    if not isinstance(cat, str):
        raise SceneFormatError(f'{w}category: expected a string, got {cat!r}')
    try:
        cats.index(cat)
    except UnknownCategoryError as exc:
        raise SceneFormatError(f'{w}category: {exc}') from None
    room = d.get('room')
    if room is not None and room not in room_ids:
        raise SceneFormatError(f'{w}room: no room with id {room!r}')
    center = _inside(_vector(_get(d, 'center', w), 3, w + 'center'), width, depth, w + 'center',
                     MAX_WALL_HEIGHT_M)
    size = _vector(_get(d, 'size', w), 3, w + 'size', positive=True)
    _at_most(max(size), MAX_OBJECT_SIZE_M, w + 'size')
    yaw = _number(d.get('yaw', 0.0), w + 'yaw')
    _at_most(abs(yaw), MAX_ABS_YAW_RAD, w + 'yaw')
    return ObjectInstance(_int(_get(d, 'id', w), w + 'id'), cat, center, size, yaw, room)
