"""Dataset shards round-trip, resume after interruption, and are deterministic by seed."""

import json

import numpy as np
import pytest

from goal_core.world.config import DatasetConfig
from goal_core.world.dataset import DatasetError, build_dataset, open_dataset
from goal_core.world.house import generate_house
from goal_core.world.maps import full_semantic_map

SEEDS = [0, 1, 2]


@pytest.fixture(scope='module')
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp('pairs')
    cfg = DatasetConfig(houses_per_shard=2)
    manifest = build_dataset(out, SEEDS, samples_per_house=1,
                             mask_kinds=('square', 'egocentric'), cfg=cfg)
    return out, manifest


def test_manifest_and_shards(built):
    out, manifest = built
    assert manifest['complete'] and manifest['num_samples'] == 6 and manifest['num_houses'] == 3
    assert [s['file'] for s in manifest['shards']] == ['shard_00000.npz', 'shard_00001.npz']
    assert [s['seeds'] for s in manifest['shards']] == [[0, 1], [2, 2]]
    on_disk = json.loads((out / 'manifest.json').read_text())
    assert on_disk == manifest and on_disk['split'] == 'train' and len(on_disk['channels']) == 23


def test_pairs_round_trip_against_the_generator(built):
    out, _ = built
    ds = open_dataset(out)
    assert len(ds) == 6
    kinds = [ds[i].mask_kind for i in range(len(ds))]
    assert kinds == ['square', 'egocentric'] * 3
    for i in (0, 5):
        pair = ds[i]
        gt = full_semantic_map(generate_house(pair.seed))
        assert pair.full.dtype == bool and pair.full.shape == (23,) + gt.geometry.shape
        np.testing.assert_array_equal(pair.full, gt.semantic.data > 0.5)
        np.testing.assert_array_equal(pair.partial, pair.full & pair.mask[None])
        assert pair.geometry == gt.geometry
        assert 0 < pair.mask.sum() < pair.mask.size
    with pytest.raises(IndexError):
        ds[6]


def test_resume_rebuilds_only_missing_shards_and_is_deterministic(built, tmp_path):
    out, manifest = built
    cfg = DatasetConfig(houses_per_shard=2)
    kw = dict(samples_per_house=1, mask_kinds=('square', 'egocentric'), cfg=cfg)
    copy = tmp_path / 'copy'
    build_dataset(copy, SEEDS, workers=2, **kw)           # fresh build in 2 processes
    first = (copy / 'shard_00000.npz').stat().st_mtime_ns
    (copy / 'shard_00001.npz').unlink()                   # "interrupted" before shard 1
    again = build_dataset(copy, SEEDS, **kw)
    assert (copy / 'shard_00000.npz').stat().st_mtime_ns == first
    assert again['complete'] and again['num_samples'] == manifest['num_samples']
    a, b = open_dataset(out), open_dataset(copy)
    for i in range(len(a)):
        np.testing.assert_array_equal(a[i].mask, b[i].mask)
        np.testing.assert_array_equal(a[i].full, b[i].full)


def test_refuses_wrong_split_and_mismatched_resume(built, tmp_path):
    out, _ = built
    with pytest.raises(ValueError, match='not in the .train. range'):
        build_dataset(tmp_path / 'x', [2_000_000], samples_per_house=1)
    with pytest.raises(DatasetError, match='different config'):
        build_dataset(out, SEEDS, samples_per_house=3, cfg=DatasetConfig(houses_per_shard=2))
    with pytest.raises(DatasetError, match='no manifest.json'):
        open_dataset(tmp_path / 'missing')
