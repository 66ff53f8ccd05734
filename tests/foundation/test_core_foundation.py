"""Known answers for the shared foundation: map convention, categories, seeds, config, atomic IO."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from goal_core import atomic, config, seeds
from goal_core.categories import (GIBSON15, HM3D6, MP3D21, UnknownCategoryError,
                                  get_category_set)
from goal_core.geometry import (CameraIntrinsics, Pose2D, camera_pose_from_base,
                                quaternion_to_yaw, yaw_to_quaternion)
from goal_core.maps import FIRST_CATEGORY_CHANNEL, MapGeometry, SemanticMap


def test_mp3d21_order_matches_the_shipped_prior_files():
    prior = Path(__file__).resolve().parents[3] / 'shared/data/llm_priors/mp3d21_chatgpt.json'
    if not prior.exists():
        pytest.skip('shared data not present')
    assert tuple(json.loads(prior.read_text())['categories']) == MP3D21


def test_hm3d6_maps_onto_mp3d21_like_habitat():
    hm = get_category_set('hm3d6')
    assert hm.names == HM3D6
    assert hm.to_mp3d21 == (0, 6, 8, 10, 13, 5)
    gib = get_category_set('gibson15')
    assert len(gib) == 15 == len(GIBSON15)
    assert gib.to_mp3d21[gib.index('couch')] == MP3D21.index('sofa')
    assert gib.to_mp3d21[gib.index('oven')] is None


def test_unknown_category_and_set_errors_name_the_choices():
    with pytest.raises(UnknownCategoryError, match='unknown category .*bookshelf.*chair'):
        get_category_set().index('bookshelf')
    with pytest.raises(UnknownCategoryError, match='known: mp3d21'):
        get_category_set('coco')


def test_channel_of_category():
    cats = get_category_set()
    assert cats.channel('chair') == FIRST_CATEGORY_CHANNEL == 2
    assert cats.channel('clothes') == 22


def test_map_geometry_world_cell_round_trip_and_convention():
    g = MapGeometry(height=40, width=60, origin_xy_m=(-1.0, 2.0))
    # The bottom-left corner of cell (0,0) is the origin; row grows with y, col with x.
    r, c = g.world_to_cell(-1.0 + 1e-9, 2.0 + 1e-9)
    assert (r, c) == (0, 0)
    r, c = g.world_to_cell(-1.0 + 0.05 * 7 + 0.01, 2.0 + 0.05 * 3 + 0.01)
    assert (r, c) == (3, 7)
    x, y = g.cell_to_world(3, 7)
    assert x == pytest.approx(-1.0 + 0.375) and y == pytest.approx(2.0 + 0.175)
    assert g.extent_m == pytest.approx((-1.0, 2.0, 2.0, 4.0))
    assert list(g.contains([0, 39, 40, -1], [0, 59, 0, 0])) == [True, True, False, False]


def test_semantic_map_validates_shape():
    g = MapGeometry(10, 12)
    m = SemanticMap.empty(g)
    assert m.data.shape == (23, 10, 12) and m.channel_names[:3] == ('free', 'obstacle', 'chair')
    m.category('sofa')[2, 3] = 1.0
    assert m.data[7, 2, 3] == 1.0
    assert m.known_mask().sum() == 1
    with pytest.raises(ValueError, match='expected \\(23, 10, 12\\)'):
        SemanticMap(np.zeros((22, 10, 12)), g)


def test_intrinsics_from_hfov_and_bad_values():
    k = CameraIntrinsics.from_hfov(640, 480, 90.0)
    assert k.fx == pytest.approx(320.0) and k.cx == pytest.approx(319.5)
    with pytest.raises(ValueError, match='focal'):
        CameraIntrinsics(640, 480, 0.0, 1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match='focal'):
        CameraIntrinsics(640, 480, float('nan'), 1.0, 1.0, 1.0)


def test_camera_pose_maps_optical_axes_to_the_world():
    t = camera_pose_from_base(Pose2D(1.0, 2.0, np.pi / 2), camera_height_m=0.88)
    # Optical z (forward) points along the base heading (+y here); optical y (down) is -z.
    assert np.allclose(t[:3, 2], [0, 1, 0], atol=1e-12)
    assert np.allclose(t[:3, 1], [0, 0, -1], atol=1e-12)
    assert np.allclose(t[:3, 0], [1, 0, 0], atol=1e-12)  # right of +y heading is +x
    assert np.allclose(t[:3, 3], [1.0, 2.0, 0.88])
    assert quaternion_to_yaw(*yaw_to_quaternion(2.5)) == pytest.approx(2.5)


def test_seed_splits_are_disjoint_and_checked():
    ranges = sorted(seeds.SEED_RANGES.values())
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))
    assert seeds.split_of(5) == 'train' and seeds.split_of(2_000_001) == 'test'
    seeds.check_split(seeds.split_seeds('test', 3), 'test')
    with pytest.raises(ValueError, match='not in the .train. range'):
        seeds.check_split([2_000_000], 'train')


@dataclasses.dataclass
class _Inner:
    steps: int = 96
    eps: float = 1.4


@dataclasses.dataclass
class _Outer:
    name: str = 'x'
    inner: _Inner = dataclasses.field(default_factory=_Inner)
    sizes: tuple = (1, 2)


def test_config_round_trip_and_strict_errors(tmp_path):
    cfg = config.from_dict(_Outer, {'inner': {'steps': 8}})
    assert cfg.inner.steps == 8 and cfg.inner.eps == 1.4
    assert config.from_dict(_Outer, config.to_dict(cfg)) == cfg
    with pytest.raises(config.ConfigError, match='inner.stepz: unknown key'):
        config.from_dict(_Outer, {'inner': {'stepz': 8}})
    with pytest.raises(config.ConfigError, match='inner.steps: expected an integer'):
        config.from_dict(_Outer, {'inner': {'steps': 'many'}})
    p = tmp_path / 'c.yaml'
    p.write_text('inner:\n  eps: 2\n')
    loaded = config.load_config(_Outer, p, {'inner.steps': 4})
    assert loaded.inner.eps == 2.0 and loaded.inner.steps == 4
    p.write_text('inner: [\n')
    with pytest.raises(config.ConfigError, match='not valid YAML'):
        config.load_yaml(p)


def test_atomic_write_keeps_the_old_file_when_the_writer_fails(tmp_path):
    target = tmp_path / 'sub' / 'state.json'
    atomic.atomic_write_json(target, {'step': 1})

    def boom(path):
        path.write_text('half-writ')
        raise RuntimeError('killed')

    with pytest.raises(RuntimeError):
        atomic.atomic_save_with(target, boom)
    assert json.loads(target.read_text()) == {'step': 1}
    assert [p.name for p in target.parent.iterdir()] == ['state.json']


def test_goal_help_lists_every_command():
    goal = Path(sys.executable).parent / 'goal'
    out = subprocess.run([str(goal), '--help'], capture_output=True, text=True, timeout=60,
                         env=dict(os.environ))
    assert out.returncode == 0, out.stderr
    for cmd in ('world', 'dataset', 'train', 'prior', 'eval', 'record', 'replay', 'demo'):
        assert f'    {cmd}' in out.stdout
