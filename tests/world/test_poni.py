"""PONI readers: files written in PONI's layouts read back into our map convention."""

import json

import numpy as np
import pytest

from goal_core.world.poni import (PoniFormatError, labels_to_onehot, list_poni_samples,
                                  read_poni_h5, read_poni_sample, write_poni_h5,
                                  write_poni_sample)


def _poni_maps():
    full = np.zeros((23, 480, 480), bool)
    full[0, 100:300, 100:300] = True            # floor
    full[1, 99, 99:301] = True                  # a wall
    full[0, 150:160, 150:170] = False
    full[2 + 6, 150:160, 150:170] = True        # a bed (mp3d21 index 6)
    part = full.copy()
    part[:, :, 240:] = False
    return part, full


def test_pbz2_sample_round_trip(tmp_path):
    part, full = _poni_maps()
    path = write_poni_sample(tmp_path / 'train' / 'scene_0' / 'sample_00000.pbz2', part, full,
                             'scene_0', (1.0, 0.5, 2.0), 0.3)
    assert list_poni_samples(tmp_path, 'train') == [path]
    s = read_poni_sample(path)
    assert s.scene_name == 'scene_0' and s.world_heading == pytest.approx(0.3)
    assert s.full.data.shape == (23, 480, 480) and s.full.geometry.origin_xy_m == (-12.0, -12.0)
    bed = s.full.category('bed') > 0
    assert bed.sum() == 200 and bed[150, 150]
    assert (s.full.obstacle[bed] == 1).all() and (s.full.free[bed] == 0).all()
    assert s.full.obstacle[99, 200] == 1 and s.full.free[200, 200] == 1
    assert not (s.partial.data[:, :, 240:] > 0).any()
    raw = read_poni_sample(path, objects_are_obstacles=False)
    assert raw.full.obstacle[bed].sum() == 0
    np.testing.assert_array_equal(raw.full.data > 0, full)


def test_pbz2_errors(tmp_path):
    (tmp_path / 'bad.pbz2').write_bytes(b'not bz2')
    with pytest.raises(PoniFormatError, match='not a bz2-compressed pickle'):
        read_poni_sample(tmp_path / 'bad.pbz2')
    path = write_poni_sample(tmp_path / 'x.pbz2', np.zeros((21, 8, 8)), np.zeros((21, 8, 8)))
    with pytest.raises(PoniFormatError, match=r'expected a \(23, H, W\) map'):
        read_poni_sample(path)


def test_h5_floor_map_with_world_shift(tmp_path):
    labels = np.zeros((40, 60), np.int32)
    labels[5:35, 5:55] = 1                      # floor
    labels[4, 4:56] = 2                         # wall
    labels[10:14, 20:30] = 3 + 10               # toilet (mp3d21 index 10)
    path = write_poni_h5(tmp_path / 'semantic_maps' / 'scene_a.h5', {'0': labels, '1': labels * 0})
    info = {'scene_a': {'map_world_shift': [-3.0, 0.0, -1.0], 'resolution': 0.05}}
    (tmp_path / 'semantic_maps' / 'semmap_GT_info.json').write_text(json.dumps(info))
    fm = read_poni_h5(path)
    assert fm.floor == '0' and fm.scene_name == 'scene_a'
    assert fm.semantic.geometry.origin_xy_m == pytest.approx((-3.025, -1.025))
    toilet = fm.semantic.category('toilet') > 0
    assert toilet.sum() == 40 and toilet[10, 20] and fm.semantic.obstacle[10, 20] == 1
    assert fm.semantic.free[20, 10] == 1 and fm.semantic.obstacle[4, 10] == 1
    np.testing.assert_array_equal(labels_to_onehot(labels)[0], labels == 1)
    with pytest.raises(PoniFormatError, match="no floor '7'"):
        read_poni_h5(path, floor='7')


def test_poni_pairs_behave_like_our_dataset(tmp_path):
    from goal_core.world.poni import PoniPairDataset
    part, full = _poni_maps()
    for k in range(2):
        write_poni_sample(tmp_path / 'val' / 'm' / f'sample_{k:05d}.pbz2', part, full)
    ds = PoniPairDataset(tmp_path, 'val')
    pair = ds[1]
    assert len(ds) == 2 and pair.full.shape == (23, 480, 480) and pair.mask_kind == 'poni'
    assert pair.mask[200, 200] and not pair.mask[200, 300]
    with pytest.raises(PoniFormatError, match='no train'):
        PoniPairDataset(tmp_path, 'train')
