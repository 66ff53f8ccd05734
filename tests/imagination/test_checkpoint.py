"""The loader: four layouts, prefixes, shape checks with clear messages, corrupt files."""

import pytest
import torch

from goal_core.imagination.checkpoint import (CheckpointError, infer_dit_config, load_into,
                                              save_weights)
from goal_core.imagination.dit import DiT, model_config
from goal_core.imagination.models import build_model
from goal_core.imagination.imagine import Imaginer


def _model(seed=0):
    torch.manual_seed(seed)
    m = DiT(model_config('DiT-tiny/8-32'))
    with torch.no_grad():
        for p in m.parameters():
            p.add_(torch.randn_like(p))
    return m


@pytest.mark.parametrize('layout', ['flat', 'state_dict', 'model', 'ema_model', 'backbone'])
def test_accepts_layouts(tmp_path, layout):
    src, other = _model(1), _model(2)
    sd = src.state_dict()
    obj = {'flat': sd, 'state_dict': {'state_dict': sd},
           'model': {'model': {'module.' + k: v for k, v in sd.items()}, 'epoch': 3},
           'ema_model': {'ema_model': sd, 'model': other.state_dict()},   # EMA preferred
           'backbone': {'state_dict': {'module.backbone.' + k: v for k, v in sd.items()}}}[layout]
    path = tmp_path / 'ck.pth'
    torch.save(obj, path)
    dst = _model(3)
    loaded = load_into(dst, path)
    assert all(torch.equal(a, b) for a, b in zip(dst.state_dict().values(), sd.values()))
    assert loaded.source_key == {'flat': '', 'backbone': 'state_dict'}.get(layout, layout)


def test_rejects_corrupt_file(tmp_path):
    path = tmp_path / 'bad.pth'
    torch.save(_model().state_dict(), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match='cannot read checkpoint'):
        load_into(_model(), path)
    with pytest.raises(CheckpointError, match='no such checkpoint'):
        load_into(_model(), tmp_path / 'missing.pth')


def test_reports_every_mismatch(tmp_path):
    sd = _model().state_dict()
    sd.pop('blocks.1.mlp.fc2.bias')
    sd['extra.weight'] = torch.zeros(3)
    sd['final_layer.linear.weight'] = torch.zeros(5, 32)
    path = tmp_path / 'mis.pth'
    torch.save({'state_dict': sd}, path)
    with pytest.raises(CheckpointError) as info:
        load_into(_model(), path)
    msg = str(info.value)
    assert 'missing keys (1): blocks.1.mlp.fc2.bias' in msg
    assert 'unexpected keys (1): extra.weight' in msg
    assert 'final_layer.linear.weight: checkpoint (5, 32) vs model (1472, 32)' in msg


def test_infer_config_and_shipped_file_roundtrip(tmp_path):
    src = _model(4)
    assert infer_dit_config(src.state_dict()) == model_config('DiT-tiny/8-32', num_heads=1)
    path = tmp_path / 'official.pth'
    torch.save({'state_dict': {'module.' + k: v for k, v in src.state_dict().items()}}, path)
    im = Imaginer.from_checkpoint(path)     # no config: architecture from shapes
    assert im.size == 32 and im.coupling_kind == 'dependent'
    save_weights(tmp_path / 'w.pt', src.state_dict(), config={}, half=True,
                 meta={'name': 'x', 'waypoint_threshold': 0.12})
    obj = torch.load(tmp_path / 'w.pt', weights_only=True)
    assert obj['ema_model']['blocks.0.attn.qkv.weight'].dtype == torch.float16
    im = Imaginer.from_checkpoint(tmp_path / 'w.pt')
    assert im.cfg.waypoint_threshold == 0.12 and im.name == 'x'
    w = im.model.state_dict()['blocks.0.attn.qkv.weight']
    assert torch.allclose(w, src.state_dict()['blocks.0.attn.qkv.weight'].half().float())


def test_shipped_file_carries_its_crop_and_threshold(tmp_path):
    from goal_core.config import to_dict
    from goal_core.imagination.config import ImaginationConfig, ImaginationTrainConfig
    cfg = ImaginationTrainConfig()
    cfg.model.name = 'DiT-tiny/8-32'
    cfg.coupling.crop_expand = 3.0
    src = build_model(cfg.model.dit_config('dependent'))
    save_weights(tmp_path / 'w.pt', src.state_dict(), config=to_dict(cfg), half=True,
                 meta={'waypoint_threshold': 0.2})
    im = Imaginer.from_checkpoint(tmp_path / 'w.pt')
    assert im.cfg.crop_expand == 3.0 and im.cfg.waypoint_threshold == 0.2
    im = Imaginer.from_checkpoint(tmp_path / 'w.pt', ImaginationConfig())   # explicit wins
    assert im.cfg.crop_expand == 1.4 and im.cfg.waypoint_threshold == 0.3
