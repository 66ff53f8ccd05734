"""Diffusion Transformer (DiT, adaLN-Zero) velocity model on raw C x L x L semantic maps.

Same layout as the official GOAL model (its state_dict keys and shapes load here):
patch embedding straight on the map (Conv2d, kernel = stride = patch), a fixed 2-D
sin-cos position embedding stored as a non-trainable Parameter ``pos_embed``, a
timestep embedding (256 frequencies, **cos half then sin half**, on the raw t, no
x1000), blocks with parameter-free LayerNorms modulated by the t embedding
(shift/scale/gate for attention and MLP, zero-initialised), and a final adaLN layer.
The model is conditioned on t only; no class label. ``forward(x, t) -> velocity``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Dict

import numpy as np
import torch
from torch import nn
import torch.nn.functional as F


@dataclass(frozen=True)
class DiTConfig:
    """Architecture of a DiT. ``conditioning='cross_attention'`` = independent-coupling ablation."""

    input_size: int = 256
    patch_size: int = 16
    in_channels: int = 23
    hidden_size: int = 768
    depth: int = 12
    num_heads: int = 12
    mlp_ratio: float = 4.0
    conditioning: str = 'none'
    cond_width: int = 64
    t_scale: float = 1.0        # t x t_scale is embedded (1 = the official raw t; new configs 1000)

    @property
    def grid(self) -> int:
        return self.input_size // self.patch_size

    def __post_init__(self):
        if self.input_size % self.patch_size:
            raise ValueError(f'input_size {self.input_size} is not a multiple of patch_size '
                             f'{self.patch_size}')
        if self.hidden_size % self.num_heads:
            raise ValueError(f'hidden_size {self.hidden_size} not divisible by num_heads '
                             f'{self.num_heads}')
        if self.conditioning not in ('none', 'cross_attention'):
            raise ValueError(f"conditioning must be 'none' or 'cross_attention', "
                             f'got {self.conditioning!r}')


MODEL_CONFIGS: Dict[str, DiTConfig] = {
    # the paper's model: 138,756,608 parameters (pos_embed included)
    'DiT-B/16': DiTConfig(256, 16, 23, 768, 12, 12),
    'DiT-L/16': DiTConfig(256, 16, 23, 1024, 24, 16),
    # CPU-practical configs
    'DiT-S/8-128': DiTConfig(128, 8, 23, 256, 8, 4),
    'DiT-XS/8-96': DiTConfig(96, 8, 23, 192, 6, 3),
    'DiT-XS/8-64': DiTConfig(64, 8, 23, 192, 6, 3),   # the shipped CPU model
    'DiT-tiny/8-32': DiTConfig(32, 8, 23, 32, 2, 2),
}


def model_config(name: str, **overrides) -> DiTConfig:
    try:
        cfg = MODEL_CONFIGS[name]
    except KeyError:
        raise KeyError(f'unknown model config {name!r}; known: {", ".join(MODEL_CONFIGS)}') from None
    return replace(cfg, **overrides)


def sincos_pos_embed_2d(dim: int, grid: int) -> np.ndarray:
    """(grid*grid, dim) MAE-style fixed 2-D sin-cos embedding (half dims per axis, sin|cos)."""
    def one_axis(d, pos):
        omega = 1.0 / 10000 ** (np.arange(d // 2, dtype=np.float64) / (d / 2.0))
        out = np.outer(pos.reshape(-1), omega)
        return np.concatenate([np.sin(out), np.cos(out)], axis=1)
    gw, gh = np.meshgrid(np.arange(grid, dtype=np.float64), np.arange(grid, dtype=np.float64))
    return np.concatenate([one_axis(dim // 2, gw), one_axis(dim // 2, gh)], axis=1)


def timestep_frequencies(t: torch.Tensor, dim: int = 256, max_period: float = 10000.0):
    """(N, dim) embedding of raw t: [cos(t f_i), sin(t f_i)], f_i = exp(-ln(P) i / half)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32,
                                                           device=t.device) / half)
    args = t.reshape(-1, 1).float() * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


def modulate(x, shift, scale):
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


class PatchEmbed(nn.Module):
    def __init__(self, in_ch: int, dim: int, patch: int):
        super().__init__()
        self.proj = nn.Conv2d(in_ch, dim, kernel_size=patch, stride=patch, bias=True)

    def forward(self, x):
        return self.proj(x).flatten(2).transpose(1, 2)  # (N, T, D)


class TimestepEmbedder(nn.Module):
    def __init__(self, dim: int, freq_dim: int = 256):
        super().__init__()
        self.freq_dim = freq_dim
        self.mlp = nn.Sequential(nn.Linear(freq_dim, dim), nn.SiLU(), nn.Linear(dim, dim))

    def forward(self, t):
        return self.mlp(timestep_frequencies(t, self.freq_dim).to(self.mlp[0].weight.dtype))


class Attention(nn.Module):
    """Multi-head self-attention with one fused qkv Linear ordered [q; k; v]."""

    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim, bias=True)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x):
        n, t, d = x.shape
        q, k, v = self.qkv(x).reshape(n, t, 3, self.heads, d // self.heads).permute(2, 0, 3, 1, 4)
        out = F.scaled_dot_product_attention(q, k, v)
        return self.proj(out.transpose(1, 2).reshape(n, t, d))


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU(approximate='tanh')
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class DiTBlock(nn.Module):
    def __init__(self, dim: int, heads: int, mlp_ratio: float):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.attn = Attention(dim, heads)
        self.norm2 = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))
        self.adaLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(dim, 6 * dim))

    def forward(self, x, c, cond_tokens=None):
        sh1, sc1, g1, sh2, sc2, g2 = self.adaLN_modulation(c).chunk(6, dim=1)
        x = x + g1.unsqueeze(1) * self.attn(modulate(self.norm1(x), sh1, sc1))
        x = self.cross(x, cond_tokens)
        return x + g2.unsqueeze(1) * self.mlp(modulate(self.norm2(x), sh2, sc2))

    def cross(self, x, cond_tokens):
        return x


class FinalLayer(nn.Module):
    def __init__(self, dim: int, patch: int, out_ch: int):
        super().__init__()
        self.norm_final = nn.LayerNorm(dim, elementwise_affine=False, eps=1e-6)
        self.linear = nn.Linear(dim, patch * patch * out_ch)
        self.adaLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(dim, 2 * dim))

    def forward(self, x, c):
        shift, scale = self.adaLN_modulation(c).chunk(2, dim=1)
        return self.linear(modulate(self.norm_final(x), shift, scale))


class DiT(nn.Module):
    """Velocity model u(x, t): (N, C, L, L), (N,) or () -> (N, C, L, L)."""

    block_cls = DiTBlock

    def __init__(self, cfg: DiTConfig):
        super().__init__()
        self.cfg = cfg
        d, p = cfg.hidden_size, cfg.patch_size
        self.x_embedder = PatchEmbed(cfg.in_channels, d, p)
        self.t_embedder = TimestepEmbedder(d)
        self.pos_embed = nn.Parameter(torch.zeros(1, cfg.grid * cfg.grid, d), requires_grad=False)
        self.blocks = nn.ModuleList(self.block_cls(d, cfg.num_heads, cfg.mlp_ratio)
                                    for _ in range(cfg.depth))
        self.final_layer = FinalLayer(d, p, cfg.in_channels)
        self.initialize_weights()

    def initialize_weights(self):
        def xavier(m):
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
        self.apply(xavier)
        if self.pos_embed.device.type != 'meta':
            pe = sincos_pos_embed_2d(self.cfg.hidden_size, self.cfg.grid)
            self.pos_embed.data.copy_(torch.from_numpy(pe).float().unsqueeze(0))
        w = self.x_embedder.proj.weight
        nn.init.xavier_uniform_(w.view(w.shape[0], -1))
        nn.init.zeros_(self.x_embedder.proj.bias)
        nn.init.normal_(self.t_embedder.mlp[0].weight, std=0.02)
        nn.init.normal_(self.t_embedder.mlp[2].weight, std=0.02)
        for blk in self.blocks:
            nn.init.zeros_(blk.adaLN_modulation[-1].weight)
            nn.init.zeros_(blk.adaLN_modulation[-1].bias)
        for lin in (self.final_layer.adaLN_modulation[-1], self.final_layer.linear):
            nn.init.zeros_(lin.weight)
            nn.init.zeros_(lin.bias)

    def unpatchify(self, x):
        """(N, T, p*p*C) -> (N, C, L, L); token vector order (row-in-patch, col, channel)."""
        p, c, g = self.cfg.patch_size, self.cfg.in_channels, self.cfg.grid
        x = x.reshape(x.shape[0], g, g, p, p, c)
        return torch.einsum('nhwpqc->nchpwq', x).reshape(x.shape[0], c, g * p, g * p)

    def embed(self, x, t):
        n = x.shape[0]
        t = torch.as_tensor(t, device=x.device).reshape(-1)
        if t.numel() == 1:
            t = t.expand(n)
        return self.x_embedder(x) + self.pos_embed, self.t_embedder(t * self.cfg.t_scale)

    def forward(self, x, t, cond=None):
        tokens, c = self.embed(x, t)
        for blk in self.blocks:
            tokens = blk(tokens, c)
        return self.unpatchify(self.final_layer(tokens, c))


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
