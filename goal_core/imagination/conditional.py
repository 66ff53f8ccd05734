"""The independent-coupling ablation (paper table 2): Gaussian source + cross-attention.

The partial map is no longer the source sample; it is a condition. A small
convolutional encoder turns the (C, L, L) partial map into one token per DiT patch
(same grid, plus the same fixed position embedding), and every block gets a
pre-norm cross-attention from the map tokens to the partial-map tokens between its
self-attention and its MLP. The cross-attention output projection is zero-initialised,
so the network starts as the plain DiT. (The official ``CA`` variant cannot run as
released; this is a design from the paper's description, not a port.)
"""

from __future__ import annotations

import torch
from torch import nn
import torch.nn.functional as F

from goal_core.imagination.dit import DiT, DiTBlock, DiTConfig


class CrossAttention(nn.Module):
    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.q = nn.Linear(dim, dim)
        self.kv = nn.Linear(dim, 2 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x, ctx):
        n, t, d = x.shape
        h = self.heads
        q = self.q(x).reshape(n, t, h, d // h).transpose(1, 2)
        k, v = self.kv(ctx).reshape(n, ctx.shape[1], 2, h, d // h).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, k, v)
        return self.proj(out.transpose(1, 2).reshape(n, t, d))


class CrossAttnBlock(DiTBlock):
    def __init__(self, dim: int, heads: int, mlp_ratio: float):
        super().__init__(dim, heads, mlp_ratio)
        self.norm3 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.cross_attn = CrossAttention(dim, heads)

    def cross(self, x, cond_tokens):
        return x + self.cross_attn(self.norm3(x), cond_tokens)


class MapEncoder(nn.Module):
    """(N, C, L, L) partial map -> (N, (L/p)^2, D) tokens: two stride-2 convs, then a patchify."""

    def __init__(self, cfg: DiTConfig):
        super().__init__()
        w, p = cfg.cond_width, cfg.patch_size
        if p % 4:
            raise ValueError(f'cross-attention conditioning needs a patch size divisible by 4, '
                             f'got {p}')
        self.net = nn.Sequential(
            nn.Conv2d(cfg.in_channels, w, 3, stride=2, padding=1), nn.GroupNorm(8, w), nn.SiLU(),
            nn.Conv2d(w, 2 * w, 3, stride=2, padding=1), nn.GroupNorm(8, 2 * w), nn.SiLU(),
            nn.Conv2d(2 * w, cfg.hidden_size, p // 4, stride=p // 4))

    def forward(self, m):
        return self.net(m).flatten(2).transpose(1, 2)


class ConditionalDiT(DiT):
    """u(x, t, cond): DiT whose blocks cross-attend to an encoding of the partial map."""

    block_cls = CrossAttnBlock

    def __init__(self, cfg: DiTConfig):
        super().__init__(cfg)
        self.c_encoder = MapEncoder(cfg)

    def initialize_weights(self):
        super().initialize_weights()
        for blk in self.blocks:
            nn.init.zeros_(blk.cross_attn.proj.weight)
            nn.init.zeros_(blk.cross_attn.proj.bias)

    def forward(self, x, t, cond=None):
        if cond is None:
            raise ValueError('the cross-attention model needs the partial map as cond')
        tokens, c = self.embed(x, t)
        ctx = self.c_encoder(cond.to(tokens.dtype)) + self.pos_embed
        for blk in self.blocks:
            tokens = blk(tokens, c, ctx)
        return self.unpatchify(self.final_layer(tokens, c))
