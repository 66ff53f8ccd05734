"""The DiT: the paper's parameter count, the official state_dict layout, embeddings, init."""

import torch

from goal_core.imagination.dit import (DiT, MODEL_CONFIGS, count_parameters, model_config,
                                       timestep_frequencies)


def _meta_model(name):
    with torch.device('meta'):
        return DiT(MODEL_CONFIGS[name])


def test_paper_config_counts_138_756_608_parameters():
    m = _meta_model('DiT-B/16')
    assert count_parameters(m) == 138_756_608
    assert sum(p.numel() for p in m.parameters() if p.requires_grad) == 138_560_000


def test_state_dict_matches_official_keys_and_shapes():
    sd = _meta_model('DiT-B/16').state_dict()
    assert len(sd) == 131
    assert list(sd)[:7] == ['pos_embed', 'x_embedder.proj.weight', 'x_embedder.proj.bias',
                            't_embedder.mlp.0.weight', 't_embedder.mlp.0.bias',
                            't_embedder.mlp.2.weight', 't_embedder.mlp.2.bias']
    expect = {
        'pos_embed': (1, 256, 768), 'x_embedder.proj.weight': (768, 23, 16, 16),
        't_embedder.mlp.0.weight': (768, 256), 'blocks.11.attn.qkv.weight': (2304, 768),
        'blocks.0.attn.proj.bias': (768,), 'blocks.3.mlp.fc1.weight': (3072, 768),
        'blocks.3.mlp.fc2.weight': (768, 3072), 'blocks.5.adaLN_modulation.1.weight': (4608, 768),
        'final_layer.linear.weight': (5888, 768),
        'final_layer.adaLN_modulation.1.weight': (1536, 768)}
    for k, shape in expect.items():
        assert tuple(sd[k].shape) == shape, k
    per_block = {k.split('.', 2)[2] for k in sd if k.startswith('blocks.0.')}
    assert per_block == {f'{m}.{p}' for m in ('attn.qkv', 'attn.proj', 'mlp.fc1', 'mlp.fc2',
                                                'adaLN_modulation.1') for p in ('weight', 'bias')}
    assert not any(k.startswith('blocks.12.') for k in sd)


def test_timestep_embedding_is_cos_then_sin_on_raw_t():
    e = timestep_frequencies(torch.tensor([0.0, 0.5]), 256)
    assert torch.allclose(e[0, :128], torch.ones(128)) and torch.allclose(e[0, 128:], torch.zeros(128))
    assert torch.isclose(e[1, 0], torch.cos(torch.tensor(0.5)))   # frequency 1, t unscaled
    assert torch.isclose(e[1, 128], torch.sin(torch.tensor(0.5)))


def test_pos_embed_fixed_and_output_zero_at_init():
    m = DiT(model_config('DiT-tiny/8-32'))
    assert not m.pos_embed.requires_grad and 'pos_embed' in m.state_dict()
    pe = m.pos_embed[0]
    assert torch.allclose(pe[0, :8], torch.zeros(8))          # sin(0) for the column axis
    assert torch.allclose(pe[0, 8:16], torch.ones(8))          # cos(0)
    x = torch.randn(2, 23, 32, 32)
    out = m(x, torch.tensor(0.3))                             # 0-d t broadcasts
    assert out.shape == x.shape and torch.count_nonzero(out) == 0   # adaLN-Zero / zero final


def test_unpatchify_order_row_col_channel():
    m = DiT(model_config('DiT-tiny/8-32'))
    tokens = torch.zeros(1, 16, 8 * 8 * 23)
    tokens[0, 1, (2 * 8 + 3) * 23 + 5] = 1.0   # token (0,1), pixel (2,3), channel 5
    img = m.unpatchify(tokens)
    assert img[0, 5, 2, 8 + 3] == 1.0 and img.sum() == 1.0
