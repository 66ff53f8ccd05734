"""Run-directory helpers: one owner per directory, stale temporaries of killed writes
removed, configs compared on resume, metrics logs read past a torn line."""

import json
import subprocess
import sys
import time

import pytest

from goal_core.atomic import atomic_path
from goal_core.training_io import (LOCK_NAME, ResumeConfigError, RunDirBusy, atomic_temp_files,
                                   check_resume_config, claim_run_dir, config_diff,
                                   read_metrics, release_run_dir, run_dir_lock, trim_metrics)


def _killed_write(target, suffix=''):
    """What a kill between mkstemp and os.replace leaves behind."""
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target, suffix=suffix) as tmp:
            tmp.write_bytes(b'half')
            name = tmp.name
            tmp.rename(tmp.with_name(name + '.keep'))   # survive atomic_path's own cleanup
            raise KeyboardInterrupt
    kept = target.parent / (name + '.keep')
    kept.rename(target.parent / name)
    return target.parent / name


def _holder(directory):
    """Another process that owns ``directory`` until its stdin closes."""
    code = ('import sys; from goal_core.training_io import claim_run_dir; '
            f'claim_run_dir({str(directory)!r}); print("held", flush=True); sys.stdin.read()')
    p = subprocess.Popen([sys.executable, '-c', code], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == 'held'
    return p


def test_atomic_temporaries_are_recognised(tmp_path):
    a = _killed_write(tmp_path / 'checkpoint.pt')
    b = _killed_write(tmp_path / 'shard_00001.npz', suffix='.npz')
    (tmp_path / '.gitignore').write_text('x')
    (tmp_path / 'checkpoint.pt').write_bytes(b'real')
    assert atomic_temp_files(tmp_path) == sorted([a, b])


def test_claim_removes_stale_temporaries_and_is_reentrant(tmp_path):
    stale = _killed_write(tmp_path / 'metrics.jsonl')
    try:
        assert claim_run_dir(tmp_path) == [stale] and not stale.exists()
        assert claim_run_dir(tmp_path) == []               # same process: fine
        assert (tmp_path / LOCK_NAME).exists()
    finally:
        release_run_dir(tmp_path)


def test_a_live_owner_keeps_its_files_and_a_dead_one_does_not_block(tmp_path):
    p = _holder(tmp_path)
    try:
        theirs = _killed_write(tmp_path / 'shard_00000.npz', suffix='.npz')
        with pytest.raises(RunDirBusy, match='in use by another process'):
            claim_run_dir(tmp_path)
        assert theirs.exists()                 # a concurrent writer's file is never deleted
    finally:
        p.kill()
        p.wait()
    with run_dir_lock(tmp_path) as removed:   # the OS dropped the dead holder's lock
        assert removed == [theirs]
    p = _holder(tmp_path)                     # and run_dir_lock released it again
    p.kill()
    p.wait()


def test_config_diff_and_resume_check():
    saved = {'model': {'name': 'a', 'dims': [1, 2]}, 'train': {'lr': 0.1, 'out_dir': 'x'}}
    same = json.loads(json.dumps(saved))
    same['model']['dims'] = (1, 2)
    assert config_diff(saved, same) == []
    cur = {'model': {'name': 'b', 'dims': [1, 2]}, 'train': {'lr': 0.1, 'out_dir': 'y',
                                                             'new': 1}}
    assert config_diff(saved, cur) == ["model.name: 'a' -> 'b'", "train.new: '<absent>' -> 1",
                                       "train.out_dir: 'x' -> 'y'"]
    assert config_diff(saved, cur, ignore=('train',)) == ["model.name: 'a' -> 'b'"]
    with pytest.raises(ResumeConfigError, match=r"ck.pt was made with another config "
                                                r"\(model.name: 'a' -> 'b'.*--force"):
        check_resume_config(saved, cur, 'ck.pt')
    assert len(check_resume_config(saved, cur, 'ck.pt', force=True)) == 3
    assert check_resume_config(saved, same, 'ck.pt') == []
    with pytest.raises(ResumeConfigError, match='stores no config'):
        check_resume_config(None, cur, 'ck.pt')


def test_metrics_log_survives_a_torn_line(tmp_path):
    path = tmp_path / 'metrics.jsonl'
    path.write_bytes(b'{"step": 1, "loss": 2.0}\n{"step": 2, "loss": 1.5}\n\n[1]\n'
                     b'{"step": 3, "loss": 1.2}\n{"step": 4, "lo\xff')
    assert [r['step'] for r in read_metrics(path)] == [1, 2, 3]
    kept = trim_metrics(path, 2)
    assert [r['step'] for r in kept] == [1, 2]
    assert [json.loads(x)['step'] for x in path.read_text().splitlines()] == [1, 2]
    assert trim_metrics(tmp_path / 'absent.jsonl', 5) == []
    assert read_metrics(tmp_path / 'absent.jsonl') == []
