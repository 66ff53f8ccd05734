"""Scene specs of the evaluation: a seed, a seed with an object style, or a scene file."""

import pytest

from goal_core.eval.runner import episode_key
from goal_core.eval.world import load_scene_spec, scene_rng_seed, seed_spec
from goal_core.geometry import Pose2D
from goal_core.world.episodes import Episode
from goal_core.world.scene import Room, Scene
from goal_core.world.scene_io import SceneFormatError, save_scene


def test_seed_specs_carry_an_object_style():
    assert seed_spec('2000001') == (2000001, 'box')
    assert seed_spec('2000001:parts') == (2000001, 'parts')
    assert seed_spec('2000001:box') == (2000001, 'box')
    assert seed_spec('2000001:blobs') is None          # not a seed spec: read as a file
    assert seed_spec('houses/a.json') is None
    assert scene_rng_seed('2000001:parts') == scene_rng_seed('2000001') == 2000001
    boxes, parts = load_scene_spec('1000003'), load_scene_spec('1000003:parts')
    assert 'object_style' not in boxes.metadata and parts.metadata['object_style'] == 'parts'
    assert boxes.objects == parts.objects           # the same house, drawn otherwise
    ep = Episode('e0', 1000003, Pose2D(1.0, 2.0, 0.0), 'sink', 5.0)
    assert episode_key('1000003', ep) != episode_key('1000003:parts', ep)   # records apart


def test_a_scene_file_is_still_a_file(tmp_path):
    path = save_scene(Scene(4.0, 3.0, [Room(0, 'living_room', 0.0, 0.0, 4.0, 3.0)], [], []),
                      tmp_path / 'room.json')
    assert seed_spec(str(path)) is None
    assert load_scene_spec(str(path)).width_m == 4.0
    with pytest.raises(SceneFormatError, match='no such scene file'):
        load_scene_spec(str(tmp_path / 'missing.json'))


def test_styled_spec_names_the_style_of_generated_houses_only(tmp_path):
    from goal_core.eval.world import styled_spec
    assert styled_spec('2000001', 'parts') == '2000001:parts'
    assert styled_spec('2000001:parts', 'box') == '2000001'      # the box world's own key
    assert styled_spec('2000001', 'box') == '2000001'
    assert styled_spec('houses/a.json', 'parts') == 'houses/a.json'
    with pytest.raises(ValueError, match='object style'):
        styled_spec('2000001', 'blobs')
