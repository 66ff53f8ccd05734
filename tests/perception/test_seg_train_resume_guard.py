"""Resuming the segmenter trainer: past a torn metrics line, not with another config unless
forced, and without the temporary files of a killed save."""

import json

import numpy as np
import pytest
import torch

from goal_core.perception.config import SegTrainConfig, UNetConfig
from goal_core.perception.seg_data import synthetic_room
from goal_core.perception.seg_train import SegTrainer
from goal_core.training_io import ResumeConfigError, release_run_dir

TINY = UNetConfig(base_channels=8, channel_mults=(1, 2, 2), blocks_per_level=(1, 1, 1))


def _cfg(**kw):
    base = dict(steps=3, batch_size=1, lr=0.1, crop_points=10 ** 9, eval_every=1000,
                checkpoint_every=1000, model=TINY)
    base.update(kw)
    return SegTrainConfig(**base)


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.fixture
def stopped(tmp_path):
    room = synthetic_room(np.random.default_rng(2), size_m=2.0, n_objects=2)
    first = SegTrainer(_cfg(), [room], [], tmp_path)
    first.run(stop_after_s=0.0)                      # one step, saved
    yield room, tmp_path
    release_run_dir(tmp_path)


def test_resume_past_a_torn_metrics_line(stopped):
    room, work = stopped
    with open(work / 'metrics.jsonl', 'a') as fh:
        fh.write('{"step": 2, "loss": 0.')           # the kill cut this write short
    (work / '.last.pt.abcd1234.tmp').write_bytes(b'half')   # and this save
    again = SegTrainer(_cfg(), [room], [], work)
    assert again.resume() and again.step == 1
    assert not (work / '.last.pt.abcd1234.tmp').exists()
    again.run()
    steps = [json.loads(x)['step'] for x in (work / 'metrics.jsonl').read_text().splitlines()]
    assert steps == [1, 2, 3]


def test_resume_refuses_another_config_unless_forced(stopped):
    room, work = stopped
    other = SegTrainer(_cfg(lr=0.05), [room], [], work)
    with pytest.raises(ResumeConfigError, match=r'lr: 0.1 -> 0.05.*--force'):
        other.resume()
    assert other.resume(force=True) and other.step == 1
