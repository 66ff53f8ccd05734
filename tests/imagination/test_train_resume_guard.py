"""Resuming the flow-model trainer: a different config is refused unless forced, and the
temporary file of a killed checkpoint save is removed."""

import pytest
import torch

from goal_core.imagination.config import (CouplingConfig, ImaginationTrainConfig, ModelSection,
                                          TrainSection)
from goal_core.imagination.synthetic import SyntheticDataset
from goal_core.imagination.train import Trainer
from goal_core.training_io import ResumeConfigError, release_run_dir


def _cfg(out, lr=1e-3, steps=2):
    return ImaginationTrainConfig(ModelSection(name='DiT-tiny/8-32'),
                                  CouplingConfig(kind='dependent', prior_lambda=1500.0),
                                  TrainSection(steps=steps, batch_size=2, lr=lr, warmup_frac=0.0,
                                               plateau_frac=0.0, log_every=1, ckpt_every=1,
                                               seed=7, out_dir=str(out)))


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_resume_refuses_another_config_unless_forced(tmp_path):
    ds = SyntheticDataset(4, 32)
    Trainer(_cfg(tmp_path), ds).run()
    other = Trainer(_cfg(tmp_path, lr=5e-4), ds)
    with pytest.raises(ResumeConfigError, match=r'train.lr: 0.001 -> 0.0005'):
        other.load()
    assert other.step == 0
    other.load(force=True)
    assert other.step == 2
    moved = Trainer(_cfg(tmp_path / 'elsewhere'), ds)      # out_dir alone may change
    moved.load(tmp_path / 'checkpoint.pt')
    assert moved.step == 2
    release_run_dir(tmp_path)


def test_a_killed_save_leaves_no_temporary_behind(tmp_path):
    stale = tmp_path / '.checkpoint.pt.k1ll3d00.tmp'      # what a kill mid-save leaves
    tmp_path.mkdir(exist_ok=True)
    stale.write_bytes(b'half a checkpoint')
    Trainer(_cfg(tmp_path, steps=1), SyntheticDataset(4, 32)).run()
    assert not stale.exists() and (tmp_path / 'checkpoint.pt').exists()
    release_run_dir(tmp_path)
