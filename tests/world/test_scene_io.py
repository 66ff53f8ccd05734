"""Scene JSON: round trip, schema, and errors that name the bad field."""

import copy
import json

import pytest

from goal_core.world.scene_io import (SceneFormatError, load_scene, save_scene, scene_from_dict,
                                      scene_from_seed_or_file, scene_to_dict)

EXAMPLE = 'docs/examples/two_room_house.json'


def test_generated_scene_round_trips(houses, tmp_path):
    scene, _ = houses[3]
    path = save_scene(scene, tmp_path / 'house.json')
    assert load_scene(path) == scene


def test_example_and_generated_documents_match_the_schema(houses, repo_root):
    jsonschema = pytest.importorskip('jsonschema')
    schema = json.loads((repo_root / 'docs/scene.schema.json').read_text())
    jsonschema.validate(json.loads((repo_root / EXAMPLE).read_text()), schema)
    jsonschema.validate(scene_to_dict(houses[1][0]), schema)


def test_example_loads_with_its_objects(repo_root):
    scene = load_scene(repo_root / EXAMPLE)
    assert [r.kind for r in scene.rooms] == ['living_room', 'bedroom']
    assert len(scene.doors) == 1 and len(scene.objects) == 9
    assert scene_from_seed_or_file(str(repo_root / EXAMPLE)) == scene


@pytest.mark.parametrize('edit, message', [
    (lambda d: d['objects'][3].__setitem__('size', [1.0, -0.1, 0.5]),
     'objects[3].size: expected 3 positive numbers'),
    (lambda d: d['objects'][2].__setitem__('category', 'sofa_bed'),
     "objects[2].category: unknown category 'sofa_bed'"),
    (lambda d: d['objects'][0].pop('center'), 'objects[0].center: missing'),
    (lambda d: d['rooms'][1].__setitem__('x1', 4.0), 'rooms[1].x1: expected x1 > x0'),
    (lambda d: d['doors'][0].__setitem__('rooms', [0, 7]), 'doors[0].rooms: no room with id 7'),
    (lambda d: d['doors'][0].__setitem__('axis', 'z'), 'doors[0].axis'),
    (lambda d: d['objects'][5].__setitem__('id', 0), 'objects[5].id: duplicate id 0'),
    (lambda d: d.__setitem__('width_m', 'wide'), 'width_m: expected a number'),
    (lambda d: d.__setitem__('category_set', 'coco'), 'category_set: unknown category set'),
])
def test_bad_documents_name_the_field(repo_root, edit, message):
    doc = json.loads((repo_root / EXAMPLE).read_text())
    bad = copy.deepcopy(doc)
    edit(bad)
    with pytest.raises(SceneFormatError, match=message.replace('[', r'\[').replace(']', r'\]')):
        scene_from_dict(bad)


def test_unreadable_files_and_specs(tmp_path):
    (tmp_path / 'broken.json').write_text('{"rooms": [')
    with pytest.raises(SceneFormatError, match='broken.json: not valid JSON'):
        load_scene(tmp_path / 'broken.json')
    with pytest.raises(SceneFormatError, match='neither an integer seed nor an existing'):
        scene_from_seed_or_file(str(tmp_path / 'nope.json'))
    assert scene_from_seed_or_file('7').seed == 7
