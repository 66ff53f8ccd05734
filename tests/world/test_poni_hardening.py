"""PONI files from elsewhere are untrusted: no code runs, no bomb is decompressed or read in
full, and every malformed value is a PoniFormatError."""

import bz2
import pickle

import numpy as np
import pytest

from goal_core.world import poni
from goal_core.world.poni import (PoniFormatError, read_poni_h5, read_poni_sample,
                                  write_poni_h5, write_poni_sample)


class _Evil:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):          # unpickling this would create the marker file
        return (open, (self.marker, 'w'))


def _doc(**extra):
    maps = np.zeros((23, 8, 8), bool)
    return dict({'in_semmap': maps, 'semmap': maps, 'scene_name': 's',
                 'world_xyz': np.zeros(3), 'world_heading': np.float64(0.5)}, **extra)


def _write(path, obj, protocol=4):
    path.write_bytes(bz2.compress(pickle.dumps(obj, protocol=protocol)))
    return path


@pytest.mark.parametrize('protocol', [2, 4, 5])
def test_plain_samples_still_load_with_every_protocol(tmp_path, protocol):
    s = read_poni_sample(_write(tmp_path / 'ok.pbz2', _doc(fmm_dists=np.ones((8, 8), np.int32)),
                                protocol))
    assert s.full.data.shape == (23, 8, 8) and s.world_heading == pytest.approx(0.5)


def test_a_pickle_cannot_run_code(tmp_path):
    marker = tmp_path / 'pwned'
    path = _write(tmp_path / 'evil.pbz2', _doc(extra=_Evil(str(marker))))
    with pytest.raises(PoniFormatError, match='not allowed'):
        read_poni_sample(path)
    assert not marker.exists()


def test_decompression_stops_at_the_size_limit(tmp_path, monkeypatch):
    monkeypatch.setattr(poni, 'MAX_SAMPLE_BYTES', 1 << 20)
    big = _doc(pad=np.zeros(4 << 20, np.uint8))     # 4 MiB of zeros: a tiny compressed file
    path = _write(tmp_path / 'bomb.pbz2', big)
    assert path.stat().st_size < 10_000
    with pytest.raises(PoniFormatError, match='more than'):
        read_poni_sample(path)


@pytest.mark.parametrize('edit, message', [
    (dict(semmap=[[[None, None]] * 2] * 23), 'semmap'),           # object array: TypeError before
    (dict(world_heading='north'), 'world_heading'),               # ValueError before
    (dict(world_xyz=['a', 'b', 'c']), 'world_xyz'),
    (dict(in_semmap=np.zeros((23, 4, 4), bool)), 'same shape'),
])
def test_malformed_values_are_format_errors(tmp_path, edit, message):
    path = _write(tmp_path / 'bad.pbz2', _doc(**edit))
    with pytest.raises(PoniFormatError, match=message):
        read_poni_sample(path)


def test_h5_shapes_are_checked_before_reading(tmp_path):
    h5py = pytest.importorskip('h5py')
    path = tmp_path / 'huge.h5'
    with h5py.File(path, 'w') as f:     # 4 TB declared, a few KB on disk
        f.create_group('0').create_dataset('map_semantic', shape=(1_000_000, 1_000_000),
                                           dtype='i4', chunks=(64, 64))
    with pytest.raises(PoniFormatError, match='too large'):
        read_poni_h5(path)
    wide = write_poni_h5(tmp_path / 'wide.h5', {'0': np.ones((4, poni.MAX_FLOOR_SIDE + 1),
                                                                np.int32)})
    with pytest.raises(PoniFormatError, match='too large'):
        read_poni_h5(wide)
    with h5py.File(tmp_path / 'float.h5', 'w') as f:
        f.create_group('0').create_dataset('map_semantic', data=np.ones((4, 4), np.float32))
    with pytest.raises(PoniFormatError, match='integer'):
        read_poni_h5(tmp_path / 'float.h5')
    (tmp_path / 'junk.h5').write_bytes(b'not hdf5 at all')
    with pytest.raises(PoniFormatError, match='not an HDF5'):
        read_poni_h5(tmp_path / 'junk.h5')


def test_h5_mismatched_side_arrays_are_refused(tmp_path):
    h5py = pytest.importorskip('h5py')
    path = tmp_path / 'mis.h5'
    with h5py.File(path, 'w') as f:
        g = f.create_group('0')
        g.create_dataset('map_semantic', data=np.ones((4, 4), np.int32))
        g.create_dataset('map_heights', shape=(100_000, 100_000), dtype='f4', chunks=(64, 64))
    with pytest.raises(PoniFormatError, match='map_heights'):
        read_poni_h5(path)


def test_writer_output_passes_the_reader_limits(tmp_path):
    maps = np.zeros((23, 480, 480), bool)
    path = write_poni_sample(tmp_path / 'a.pbz2', maps, maps, fmm_dists=np.zeros((480, 480)))
    assert read_poni_sample(path).full.data.shape == (23, 480, 480)
