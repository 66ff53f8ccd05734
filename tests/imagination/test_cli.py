"""`goal train imagination` end to end (tiny config, synthetic data): train, resume, export, load."""

import argparse
import json

import numpy as np
import torch

from goal_core.cli import train as train_cli
from goal_core.imagination.imagine import Imaginer
from goal_core.imagination.synthetic import synthetic_pair
from goal_core.maps import SemanticMap


def _parse(argv):
    p = argparse.ArgumentParser()
    train_cli.register(p.add_subparsers())
    return p.parse_args(argv)


def test_train_resume_export_and_imagine(tmp_path):
    torch.set_num_threads(1)
    out, pt = tmp_path / 'run', tmp_path / 'w.pt'
    base = ['train', 'imagination', '--config', 'config/models/imagination_tiny.yaml',
            '--out', str(out), '--data', 'synthetic:16:32', '--no-progress',
            '--set', 'train.steps=6', '--set', 'train.ckpt_every=3']
    args = _parse(base + ['--steps', '3'])
    assert args.func(args) == 0
    args = _parse(base + ['--export', str(pt), '--name', 'tiny'])
    assert args.func(args) == 0                         # resumes at step 3, runs to 6
    steps = [json.loads(x)['step'] for x in (out / 'metrics.jsonl').read_text().splitlines()]
    assert steps == [3, 5, 6]                 # log_every 5, plus the last step of each run
    im = Imaginer.from_checkpoint(pt)
    assert im.name == 'tiny' and im.size == 32
    p = synthetic_pair(3, 32)
    r = im.imagine(SemanticMap(p.partial.astype(np.float32), p.geometry), 'chair', n_steps=2)
    assert r.imagined.data.shape == (23, 32, 32)


def test_segmentation_subcommand_is_registered():
    args = _parse(['train', 'segmentation'])
    assert callable(args.func)


def test_poni_maps_are_a_data_source(tmp_path):
    from goal_core.imagination.data import open_training_data, make_batch
    from goal_core.world.poni import write_poni_sample
    for i in range(2):
        p = synthetic_pair(i, 48)
        write_poni_sample(tmp_path / 'train' / 'scene' / f'sample_{i:05d}.pbz2', p.partial, p.full)
    ds = open_training_data(f'poni:{tmp_path}')
    assert len(ds) == 2 and ds[0].full.shape == (23, 48, 48)
    b = make_batch(ds, [0, 1], 32, 1.4, None, None, seed=0, step=0)
    assert b.partial.shape == (2, 23, 32, 32)


def test_init_from_is_recorded_in_the_exported_file(tmp_path):
    from goal_core.imagination.checkpoint import read_checkpoint
    torch.set_num_threads(1)
    base = ['train', 'imagination', '--config', 'config/models/imagination_tiny.yaml',
            '--data', 'synthetic:8:32', '--no-progress', '--set', 'train.steps=2']
    first, second = tmp_path / 'a.pt', tmp_path / 'b.pt'
    args = _parse(base + ['--out', str(tmp_path / 'ra'), '--export', str(first)])
    assert args.func(args) == 0
    args = _parse(base + ['--out', str(tmp_path / 'rb'), '--init-from', str(first),
                          '--steps', '0', '--export', str(second)])
    assert args.func(args) == 0                 # no step: the export is the initial weights
    a, b = read_checkpoint(first), read_checkpoint(second)
    assert b['config']['train']['init_from'] == str(first)
    assert all(torch.equal(a['ema_model'][k], b['ema_model'][k]) for k in a['ema_model'])


def test_samples_per_call_is_stored_and_used_by_default(tmp_path):
    """An independent-coupling file is scored as the mean of several draws: the exported
    file carries the count and ``imagine`` averages that many when the caller names none."""
    torch.set_num_threads(1)
    pt = tmp_path / 'w.pt'
    args = _parse(['train', 'imagination', '--config', 'config/models/imagination_tiny.yaml',
                   '--out', str(tmp_path / 'run'), '--data', 'synthetic:8:32', '--no-progress',
                   '--set', 'train.steps=1', '--export', str(pt), '--samples-per-call', '3'])
    assert args.func(args) == 0
    im = Imaginer.from_checkpoint(pt)
    assert im.card_samples_per_call == 3
    p = synthetic_pair(1, 32)
    partial = SemanticMap(p.partial.astype(np.float32), p.geometry)
    r = im.imagine(partial, 'chair', n_steps=1)
    assert len(r.samples) == 3
    assert np.allclose(r.imagined.data, np.mean(r.samples, axis=0), atol=1e-6)
    assert im.imagine(partial, 'chair', n_steps=1, n_samples=1).samples == ()
