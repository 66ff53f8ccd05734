"""Sharded builds of the segmentation clouds: disjoint seed ranges give the whole build."""

import json

import numpy as np

from goal_core.perception.config import MappingConfig, SegDataConfig
from goal_core.perception.seg_data import build_rendered_clouds, load_cloud

TINY = dict(trajectories_per_house=1, steps_per_trajectory=2, image_width=32, image_height=24)


def test_two_seed_ranges_make_the_same_shards_as_one_build(tmp_path):
    mapping = MappingConfig(pixel_stride=2)
    whole = build_rendered_clouds(tmp_path / 'whole', SegDataConfig('train', 2, **TINY), mapping)
    shard_dir = tmp_path / 'sharded'
    second = build_rendered_clouds(shard_dir, SegDataConfig('train', 1, seed_offset=1, **TINY),
                                   mapping)
    first = build_rendered_clouds(shard_dir, SegDataConfig('train', 1, **TINY), mapping)
    assert [p.name for p in first + second] == [p.name for p in whole]
    assert [p.name for p in first] != [p.name for p in second]
    for a, b in zip(first + second, whole):
        ca, cb = load_cloud(a), load_cloud(b)
        assert ca.seed == cb.seed and len(ca) > 0
        np.testing.assert_array_equal(ca.points, cb.points)
        np.testing.assert_array_equal(ca.labels, cb.labels)
    # the later range keeps its own manifest; the first build's manifest is not overwritten
    assert json.loads((shard_dir / 'manifest.json').read_text())['shards'] == [first[0].name]
    assert json.loads((shard_dir / 'manifest_1-2.json').read_text())['shards'] == \
        [second[0].name]


def test_a_seed_range_is_for_build_only_runs(tmp_path):
    import argparse

    import pytest

    from goal_core.perception.cli import register_train
    parser = argparse.ArgumentParser()
    register_train(parser.add_subparsers(dest='cmd'))
    base = ['segmentation', '--data-dir', str(tmp_path), '--train-houses', '1']
    for extra, message in ((['--first-house', '5'], 'sharded --build-only'),
                           (['--first-house', '-1', '--build-only'], '>= 0')):
        args = parser.parse_args(base + extra)
        with pytest.raises(SystemExit, match=message):
            args.func(args)
    assert not any(tmp_path.iterdir())          # refused before anything was rendered


def test_a_folder_holds_one_object_style(tmp_path):
    """Clouds of boxes and of objects in parts are not mixed in one folder (a folder built
    before the option existed holds boxes), and the parts are what is rendered."""
    import pytest
    mapping = MappingConfig(pixel_stride=2)
    boxes = build_rendered_clouds(tmp_path / 'a', SegDataConfig('train', 1, **TINY), mapping)
    legacy = json.loads((tmp_path / 'a' / 'config.json').read_text())
    del legacy['data']['object_style']
    (tmp_path / 'a' / 'config.json').write_text(json.dumps(legacy))
    with pytest.raises(ValueError, match="object style 'box'"):
        build_rendered_clouds(tmp_path / 'a', SegDataConfig('train', 1, seed_offset=1,
                                                            object_style='parts', **TINY), mapping)
    assert [p.name for p in (tmp_path / 'a').glob('cloud_*')] == [boxes[0].name]
    parts = build_rendered_clouds(tmp_path / 'b', SegDataConfig('train', 1, object_style='parts',
                                                                **TINY), mapping)
    assert json.loads((tmp_path / 'b' / 'config.json').read_text())['data']['object_style'] \
        == 'parts'
    assert len(load_cloud(parts[0])) > 0
