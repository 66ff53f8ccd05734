"""Training reduces the loss; a resumed run is bit-identical to an uninterrupted one."""

import json

import pytest
import torch

from goal_core.imagination.config import (CouplingConfig, ImaginationTrainConfig, ModelSection,
                                          TrainSection)
from goal_core.imagination.optim import lr_factor
from goal_core.imagination.synthetic import SyntheticDataset
from goal_core.imagination.train import Trainer


def _cfg(tmp_path, steps=6, kind='dependent', lam=1500.0, **train):
    tr = dict(steps=steps, batch_size=2, lr=1e-3, warmup_frac=0.0, plateau_frac=0.0,
              log_every=1, ckpt_every=3, ema_warmup=True, seed=7, out_dir=str(tmp_path))
    tr.update(train)
    return ImaginationTrainConfig(ModelSection(name='DiT-tiny/8-32'),
                                  CouplingConfig(kind=kind, prior_lambda=lam), TrainSection(**tr))


@pytest.fixture(autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def test_a_few_steps_reduce_the_loss(tmp_path):
    cfg = _cfg(tmp_path, steps=40, batch_size=4, ckpt_every=1000)
    hist = Trainer(cfg, SyntheticDataset(8, 32)).run()
    first = sum(h.loss for h in hist[:5]) / 5
    last = sum(h.loss for h in hist[-5:]) / 5
    assert last < 0.7 * first


def _states_equal(a, b):
    if isinstance(a, torch.Tensor):
        return torch.equal(a, b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_states_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_states_equal(x, y) for x, y in zip(a, b))
    return a == b


@pytest.mark.parametrize('kind', ['dependent', 'independent'])
def test_resume_is_exact(tmp_path, kind):
    ds = SyntheticDataset(5, 32)          # 5 samples, batch 2: epochs wrap mid-run
    full = Trainer(_cfg(tmp_path / 'a', kind=kind), ds)
    full.run()
    part = Trainer(_cfg(tmp_path / 'b', kind=kind), ds)

    class Killed(Exception):
        pass

    def kill_at_4(res):
        if res.step == 4:                 # logged step 4, not checkpointed (last one: step 3)
            raise Killed

    with pytest.raises(Killed):
        part.run(on_step=kill_at_4)
    resumed = Trainer(_cfg(tmp_path / 'b', kind=kind), ds)
    resumed.load()
    assert resumed.step == 3
    resumed.run()
    for key in ('model', 'ema_model', 'optimizer', 'scheduler', 'data', 'step', 'ema_updates'):
        assert _states_equal(full.state_dict()[key], resumed.state_dict()[key]), key
    rows = [json.loads(x) for x in (tmp_path / 'b' / 'metrics.jsonl').read_text().splitlines()]
    assert [r['step'] for r in rows] == [1, 2, 3, 4, 5, 6]     # step 4 logged once, not twice
    ref = [json.loads(x) for x in (tmp_path / 'a' / 'metrics.jsonl').read_text().splitlines()]
    assert [r['loss'] for r in rows] == [r['loss'] for r in ref]


def test_bf16_and_no_llm_steps_run(tmp_path):
    h = Trainer(_cfg(tmp_path, steps=2, lam=0.0, bf16=True), SyntheticDataset(4, 32)).run()
    assert all(torch.isfinite(torch.tensor(x.loss)) for x in h)


def test_schedule_shape():
    f = [lr_factor(s, 100, 0.1, 0.1, 0.1) for s in range(101)]
    assert f[0] == pytest.approx(0.1) and f[10] == pytest.approx(1.0)
    assert f[50] < 1.0 and f[90] == pytest.approx(0.1) and f[100] == pytest.approx(0.1)
    assert all(a <= b + 1e-12 for a, b in zip(f[:10], f[1:11]))


def test_init_from_starts_model_and_ema_from_the_file_and_refuses_another_architecture(tmp_path):
    from goal_core.config import to_dict
    from goal_core.imagination.checkpoint import CheckpointError, save_weights
    ds = SyntheticDataset(4, 32)
    src = Trainer(_cfg(tmp_path / 'src', steps=3), ds)
    src.run()
    pt = tmp_path / 'init.pt'
    save_weights(pt, src.ema.model.state_dict(), to_dict(src.cfg), {'step': 3}, half=False)
    fresh = Trainer(_cfg(tmp_path / 'fresh'), ds)
    started = Trainer(_cfg(tmp_path / 'b', init_from=str(pt)), ds)
    ema = src.ema.model.state_dict()
    assert started.init_meta == {'step': 3}
    assert _states_equal(started.model.state_dict(), ema)
    assert _states_equal(started.ema.model.state_dict(), ema)
    assert not _states_equal(fresh.model.state_dict(), ema)
    assert started.step == 0 and started.sched.get_last_lr()[0] == fresh.sched.get_last_lr()[0]
    hist = started.run()                  # trains on from there
    assert len(hist) == 6 and not _states_equal(started.model.state_dict(), ema)
    # same tensor shapes, another t_scale: the stored model config is compared, not only shapes
    other = to_dict(src.cfg)
    other['model']['t_scale'] = 1000.0
    save_weights(tmp_path / 'other.pt', src.ema.model.state_dict(), other, {}, half=False)
    with pytest.raises(CheckpointError, match='made for'):
        Trainer(_cfg(tmp_path / 'c', init_from=str(tmp_path / 'other.pt')), ds)
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        Trainer(_cfg(tmp_path / 'd', init_from=str(tmp_path / 'missing.pt')), ds)


def _deeper(tmp_path, depth, **train):
    cfg = _cfg(tmp_path, **train)
    cfg.model.depth = depth
    return cfg


def test_init_grow_adds_identity_blocks_so_the_grown_model_starts_as_the_file(tmp_path):
    from goal_core.config import to_dict
    from goal_core.imagination.checkpoint import CheckpointError, save_weights
    ds = SyntheticDataset(4, 32)
    src = Trainer(_cfg(tmp_path / 'src', steps=3), ds)       # DiT-tiny: 2 blocks
    src.run()
    pt = tmp_path / 'init.pt'
    save_weights(pt, src.ema.model.state_dict(), to_dict(src.cfg), {'step': 3}, half=False)
    grown = Trainer(_deeper(tmp_path / 'g', 4, init_from=str(pt), init_grow=True), ds)
    assert len(grown.model.blocks) == 4
    x, t = torch.randn(3, 23, 32, 32), torch.tensor([0.0, 0.3, 0.9])
    src.ema.model.eval()
    grown.model.eval()
    with torch.no_grad():
        want = src.ema.model(x, t)
        assert torch.allclose(grown.model(x, t), want, atol=1e-6)
        assert torch.allclose(grown.ema.model(x, t), want, atol=1e-6)
    kept = src.ema.model.state_dict()
    assert all(torch.equal(grown.model.state_dict()[k], v) for k, v in kept.items())
    hist = grown.run()                    # the new blocks learn: their gates leave zero
    assert len(hist) == 6
    assert torch.count_nonzero(grown.model.blocks[3].adaLN_modulation[-1].weight) > 0
    assert len(grown.opt.param_groups) == 1              # grow_lr_mult 1: one group
    quick = Trainer(_deeper(tmp_path / 'q', 4, init_from=str(pt), init_grow=True,
                            grow_lr_mult=5.0), ds)
    slow_group, new_group = quick.opt.param_groups
    new_names = {n for n, p in quick.model.named_parameters()
                 if any(p is q for q in new_group['params'])}
    assert new_names and all(n.startswith(('blocks.2.', 'blocks.3.')) for n in new_names)
    assert new_group['lr'] == pytest.approx(5.0 * slow_group['lr'])
    # without init_grow the deeper run refuses the file; a shallower run refuses it always
    with pytest.raises(CheckpointError, match='init_grow'):
        Trainer(_deeper(tmp_path / 'n', 4, init_from=str(pt)), ds)
    deep = tmp_path / 'deep.pt'
    save_weights(deep, grown.ema.model.state_dict(), to_dict(grown.cfg), {}, half=False)
    with pytest.raises(CheckpointError, match='made for'):
        Trainer(_cfg(tmp_path / 's', init_from=str(deep), init_grow=True), ds)
