"""Scene files are untrusted: documented upper bounds are checked before anything is
allocated, and hostile JSON (deep nesting, huge files) is a SceneFormatError."""

import copy
import json

import pytest

from goal_core.world import scene_io
from goal_core.world.scene_io import SceneFormatError, load_scene, scene_from_dict

EXAMPLE = 'docs/examples/two_room_house.json'


@pytest.fixture
def doc(repo_root):
    return json.loads((repo_root / EXAMPLE).read_text())


@pytest.mark.parametrize('edit, message', [
    (lambda d: d.__setitem__('width_m', 1e9), 'width_m: at most 200'),
    (lambda d: d.__setitem__('depth_m', 201.0), 'depth_m: at most 200'),
    (lambda d: d.__setitem__('wall_height_m', 1e6), 'wall_height_m: at most'),
    (lambda d: d.__setitem__('wall_thickness_m', 50.0), 'wall_thickness_m: at most'),
    (lambda d: d['objects'][1].__setitem__('size', [1.0, 1e12, 1.0]),
     r'objects\[1\].size: at most'),
    (lambda d: d['objects'][0].__setitem__('center', [1e15, 1.0, 0.5]),
     r'objects\[0\].center: outside'),
    (lambda d: d['objects'][0].__setitem__('center', [1.0, 1.0, -50.0]),
     r'objects\[0\].center: outside'),
    (lambda d: d['objects'][0].__setitem__('yaw', 1e300), r'objects\[0\].yaw: at most'),
    (lambda d: d['doors'][0].__setitem__('width_m', 1e9), r'doors\[0\].width_m: at most'),
    (lambda d: d['doors'][0].__setitem__('center', [-1e9, 0.0]), r'doors\[0\].center: outside'),
])
def test_upper_bounds_name_the_field(doc, edit, message):
    bad = copy.deepcopy(doc)
    edit(bad)
    with pytest.raises(SceneFormatError, match=message):
        scene_from_dict(bad)


def test_too_many_objects_is_refused_before_building_them(doc, monkeypatch):
    monkeypatch.setattr(scene_io, 'MAX_OBJECTS', 5)
    with pytest.raises(SceneFormatError, match='objects: at most 5'):
        scene_from_dict(doc)


def test_deeply_nested_json_is_a_format_error(tmp_path, doc):
    (tmp_path / 'deep.json').write_text('[' * 200_000 + ']' * 200_000)
    with pytest.raises(SceneFormatError, match='deep.json: not valid JSON'):
        load_scene(tmp_path / 'deep.json')
    nested = copy.deepcopy(doc)
    meta = nested['metadata'] = {}
    for _ in range(scene_io.MAX_DEPTH + 5):
        meta['x'] = {}
        meta = meta['x']
    (tmp_path / 'meta.json').write_text(json.dumps(nested))
    with pytest.raises(SceneFormatError, match='nested more than'):
        load_scene(tmp_path / 'meta.json')


def test_huge_files_are_not_read(tmp_path, monkeypatch):
    monkeypatch.setattr(scene_io, 'MAX_SCENE_BYTES', 1000)
    (tmp_path / 'big.json').write_text(' ' * 2000 + '{}')
    with pytest.raises(SceneFormatError, match='big.json: .* bytes, more than 1000'):
        load_scene(tmp_path / 'big.json')
    (tmp_path / 'bin.json').write_bytes(b'\xff\xfe\x00garbage')
    with pytest.raises(SceneFormatError, match='bin.json: not valid'):
        load_scene(tmp_path / 'bin.json')


def test_generated_houses_are_within_the_bounds(houses):
    for scene, _ in houses.values():
        assert scene_from_dict(scene_io.scene_to_dict(scene)) == scene
