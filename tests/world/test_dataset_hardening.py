"""Dataset builds resume safely: shards are verified against the checksums in the manifest
(a corrupt member is rebuilt, not found at a random training step), and a build never
deletes the files of a concurrent build in the same directory."""

import hashlib
import json
import subprocess
import sys
import zipfile

import pytest

from goal_core.world.config import DatasetConfig
from goal_core.world.dataset import DatasetError, build_dataset, open_dataset

SEEDS = [0, 1]
KW = dict(samples_per_house=1, mask_kinds=('square',), cfg=DatasetConfig(houses_per_shard=1))


def _corrupt_member(path, member='full_0.npy'):
    """Flip bytes inside one compressed member (the zip CRC no longer matches)."""
    with zipfile.ZipFile(path) as z:
        info = z.getinfo(member)
    data = bytearray(path.read_bytes())
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for k in range(start + 10, start + 10 + min(64, info.compress_size - 20)):
        data[k] ^= 0xFF
    path.write_bytes(bytes(data))


def _read_all(out):
    ds = open_dataset(out)
    return [ds[i].full.sum() for i in range(len(ds))]


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp('ref')
    build_dataset(out, SEEDS, **KW)
    return out, _read_all(out)


def test_manifest_records_shard_checksums(reference):
    out, _ = reference
    manifest = json.loads((out / 'manifest.json').read_text())
    for entry in manifest['shards']:
        digest = hashlib.sha256((out / entry['file']).read_bytes()).hexdigest()
        assert entry['sha256'] == digest


def test_resume_rebuilds_a_shard_with_a_corrupt_member(reference, tmp_path):
    ref_out, ref_sums = reference
    out = tmp_path / 'd'
    build_dataset(out, SEEDS, **KW)
    _corrupt_member(out / 'shard_00001.npz')
    again = build_dataset(out, SEEDS, **KW)
    assert again['complete']
    assert _read_all(out) == ref_sums                # no CRC error at "training" time
    digest = hashlib.sha256((out / 'shard_00001.npz').read_bytes()).hexdigest()
    assert again['shards'][1]['sha256'] == digest


def test_a_shard_written_after_the_last_manifest_is_verified_too(reference, tmp_path):
    _, ref_sums = reference
    out = tmp_path / 'd'
    build_dataset(out, SEEDS, **KW)
    manifest = json.loads((out / 'manifest.json').read_text())
    manifest['shards'] = manifest['shards'][:1]       # killed before recording shard 1
    manifest['complete'] = False
    (out / 'manifest.json').write_text(json.dumps(manifest))
    _corrupt_member(out / 'shard_00001.npz')
    build_dataset(out, SEEDS, **KW)
    assert _read_all(out) == ref_sums


def test_a_concurrent_build_keeps_its_files(tmp_path):
    out = tmp_path / 'd'
    out.mkdir()
    code = ('import sys; from goal_core.training_io import claim_run_dir; '
            f'claim_run_dir({str(out)!r}); print("held", flush=True); sys.stdin.read()')
    other = subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert other.stdout.readline().strip() == 'held'
        theirs = out / '.shard_00000.npz.abcd1234.npz'     # the other build's shard in flight
        theirs.write_bytes(b'in progress')
        with pytest.raises(DatasetError, match='in use by another process'):
            build_dataset(out, SEEDS, **KW)
        assert theirs.exists()
    finally:
        other.kill()
        other.wait()
    build_dataset(out, SEEDS, **KW)                     # its owner is gone: temp files go
    assert not theirs.exists() and open_dataset(out)
