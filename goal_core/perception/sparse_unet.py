"""A sparse-convolution UNet (spconv 2.x) that labels every voxel of a point cloud.

A small re-implementation of the SpUNetBase layout GOAL uses (paper C.3): a SubMConv3d
stem, per level a strided SparseConv3d (k2 s2) down-sampling plus residual blocks, a
decoder of SparseInverseConv3d up-sampling with skip concatenation, BatchNorm everywhere,
and a linear per-voxel classifier. Widths come from ``UNetConfig`` (small by default so
CPU inference on a few hundred thousand voxels stays in seconds).

Input features per voxel (``voxel_features``, chosen by ``UNetConfig.features``): xyz in
metres centred on the cloud's xy mean (z kept: height above the floor is informative), rgb
scaled to [-1, 1], and optionally the surface normal of the voxel neighbourhood.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import numpy as np
import spconv.pytorch as spconv
import torch
from torch import nn

from goal_core.perception.config import UNetConfig
from goal_core.perception.voxel_map import pack_keys


def _patch_spconv_cpu_backward() -> None:
    """spconv 2.3.8's CPU backward asks ``torch.cuda.current_stream()`` for a stream it never
    uses on CPU, which raises on CPU-only torch builds. Hand it a null stream instead."""
    if torch.cuda.is_available():
        return
    from spconv.pytorch import ops
    ops.get_current_stream = lambda: 0


_patch_spconv_cpu_backward()

# GOAL's SpUNetBase uses momentum 0.01; short CPU runs need the running statistics to settle
# within a few dozen steps, so we keep PyTorch's 0.1.
_BN = dict(eps=1e-3, momentum=0.1)


def _bn_relu(c: int) -> nn.Module:
    return nn.Sequential(nn.BatchNorm1d(c, **_BN), nn.ReLU(inplace=True))


class ResBlock(spconv.SparseModule):
    """Two 3x3x3 submanifold convolutions with a residual connection (BasicBlock)."""

    def __init__(self, c_in: int, c_out: int, key: str):
        super().__init__()
        self.conv1 = spconv.SubMConv3d(c_in, c_out, 3, padding=1, bias=False, indice_key=key)
        self.bn1 = _bn_relu(c_out)
        self.conv2 = spconv.SubMConv3d(c_out, c_out, 3, padding=1, bias=False, indice_key=key)
        self.bn2 = nn.BatchNorm1d(c_out, **_BN)
        self.proj = (nn.Identity() if c_in == c_out else
                     nn.Sequential(nn.Linear(c_in, c_out, bias=False), nn.BatchNorm1d(c_out, **_BN)))

    def forward(self, x: spconv.SparseConvTensor) -> spconv.SparseConvTensor:
        identity = self.proj(x.features)
        out = self.conv1(x)
        out = out.replace_feature(self.bn1(out.features))
        out = self.conv2(out)
        return out.replace_feature(torch.relu(self.bn2(out.features) + identity))


class SparseUNet(nn.Module):
    """Per-voxel logits ``(N, num_classes)`` for a ``spconv.SparseConvTensor``."""

    def __init__(self, cfg: UNetConfig = UNetConfig()):
        super().__init__()
        self.cfg = cfg
        ch = [cfg.base_channels * m for m in cfg.channel_mults]
        self.stem = spconv.SparseSequential(
            spconv.SubMConv3d(cfg.in_channels, ch[0], cfg.stem_kernel,
                              padding=cfg.stem_kernel // 2, bias=False, indice_key='stem'),
            _bn_relu(ch[0]))
        self.downs = nn.ModuleList()
        self.encoders = nn.ModuleList()
        for i, (c, nb) in enumerate(zip(ch, cfg.blocks_per_level)):
            if i > 0:
                self.downs.append(spconv.SparseSequential(
                    spconv.SparseConv3d(ch[i - 1], c, 2, stride=2, bias=False,
                                        indice_key=f'down{i}'), _bn_relu(c)))
            self.encoders.append(spconv.SparseSequential(
                *[ResBlock(c, c, f'subm{i}') for _ in range(nb)]))
        self.ups = nn.ModuleList()
        self.decoders = nn.ModuleList()
        for i in range(len(ch) - 1, 0, -1):
            self.ups.append(spconv.SparseSequential(
                spconv.SparseInverseConv3d(ch[i], ch[i - 1], 2, bias=False,
                                           indice_key=f'down{i}'), _bn_relu(ch[i - 1])))
            self.decoders.append(ResBlock(2 * ch[i - 1], ch[i - 1], f'subm{i - 1}'))
        self.head = nn.Linear(ch[0], cfg.num_classes)

    def forward(self, x: spconv.SparseConvTensor) -> torch.Tensor:
        x = self.stem(x)
        skips: List[spconv.SparseConvTensor] = []
        for i, enc in enumerate(self.encoders):
            if i > 0:
                x = self.downs[i - 1](x)
            x = enc(x)
            skips.append(x)
        for j, (up, dec) in enumerate(zip(self.ups, self.decoders)):
            x = up(x)
            skip = skips[-2 - j]
            x = x.replace_feature(torch.cat([x.features, skip.features], dim=1))
            x = dec(x)
        return self.head(x.features)


@dataclass
class VoxelBatch:
    """Voxelised clouds ready for the network.

    ``tensor``: the sparse input; ``point_to_voxel``: (sum N_b,) index of each input point's
    voxel (row of the network output), in input order, batch after batch.
    """

    tensor: spconv.SparseConvTensor
    point_to_voxel: torch.Tensor
    n_voxels: int


def voxel_normals(ijk: np.ndarray) -> np.ndarray:
    """(M,3) distinct non-negative voxel indices -> (M,3) float32 unit surface normals.

    The normal of a voxel is the least-variance direction of the occupied voxels in its
    3x3x3 neighbourhood (itself included), signed so that n_z >= 0. Voxels with fewer than
    three occupied neighbours (no plane) get (0, 0, 0).
    """
    ijk = np.asarray(ijk, dtype=np.int64)
    m = len(ijk)
    if m == 0:
        return np.zeros((0, 3), np.float32)
    keys = pack_keys(ijk)
    skeys = np.sort(keys)
    cnt = np.zeros(m)
    s1 = np.zeros((m, 3))
    s2 = np.zeros((m, 6))
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dk in (-1, 0, 1):
                nk = keys + ((di << 42) + (dj << 21) + dk)
                pos = np.minimum(np.searchsorted(skeys, nk), m - 1)
                f = (skeys[pos] == nk).astype(np.float64)
                cnt += f
                s1 += f[:, None] * (di, dj, dk)
                s2 += f[:, None] * (di * di, dj * dj, dk * dk, di * dj, di * dk, dj * dk)
    mu = s1 / cnt[:, None]
    e = s2 / cnt[:, None]
    cov = np.empty((m, 3, 3))
    for a, (r, c) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        cov[:, r, c] = e[:, a] - mu[:, r] * mu[:, c]
        cov[:, c, r] = cov[:, r, c]
    _, vec = np.linalg.eigh(cov)
    n = vec[:, :, 0]
    n *= np.where(n[:, 2:3] < 0, -1.0, 1.0)
    n[cnt < 3] = 0.0
    return n.astype(np.float32)


def voxel_features(xyz: np.ndarray, rgb: np.ndarray, ijk: np.ndarray,
                   features=('xyz', 'rgb')) -> np.ndarray:
    """Per-voxel network inputs (see ``UNetConfig.features``).

    ``xyz`` (M,3) mean position in metres, ``rgb`` (M,3) mean colour 0..255, ``ijk`` (M,3)
    voxel indices -> (M, C) float32.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    out = []
    for name in features:
        if name == 'xyz':
            centre = np.zeros(3)
            if len(xyz):
                centre[:2] = xyz[:, :2].mean(axis=0)
            out.append(xyz - centre)
        elif name == 'height':
            out.append(xyz[:, 2:3])
        elif name == 'rgb':
            out.append(np.asarray(rgb, dtype=np.float64) / 127.5 - 1.0)
        elif name == 'normal':
            out.append(voxel_normals(ijk))
        else:
            raise ValueError(f'unknown feature {name!r}')
    return np.concatenate(out, axis=1).astype(np.float32)


def voxelize(clouds, voxel_size_m: float, min_extent: int = 32,
             features=('xyz', 'rgb')) -> VoxelBatch:
    """A list of ``(points, colors)`` clouds -> one sparse batch.

    Positions and colours are averaged per voxel, then turned into ``features``
    (``voxel_features``). The spatial shape is at least ``min_extent`` voxels per axis, so that a flat or tiny cloud
    still has a non-empty grid after every stride-2 level (needs ``2 ** levels``).
    """
    feats, coords, p2v = [], [], []
    offset = 0
    for b, (points, colors) in enumerate(clouds):
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        ijk = np.floor(pts / voxel_size_m).astype(np.int64)
        ijk -= ijk.min(axis=0) if len(ijk) else 0
        keys, inv = np.unique(pack_keys(ijk), return_inverse=True)
        inv = inv.reshape(-1)
        cnt = np.bincount(inv, minlength=len(keys)).astype(np.float64)[:, None]
        col = np.asarray(colors, np.float64).reshape(-1, 3)
        mean_xyz = np.stack([np.bincount(inv, pts[:, a], len(keys)) for a in range(3)], 1) / cnt
        mean_rgb = np.stack([np.bincount(inv, col[:, a], len(keys)) for a in range(3)], 1) / cnt
        first = np.zeros(len(keys), dtype=np.int64)
        first[inv[::-1]] = np.arange(len(inv))[::-1]
        c = ijk[first]
        feats.append(voxel_features(mean_xyz, mean_rgb, c, features))
        coords.append(np.concatenate([np.full((len(c), 1), b), c], axis=1))
        p2v.append(inv + offset)
        offset += len(keys)
    coords_np = np.concatenate(coords).astype(np.int32)
    top = coords_np[:, 1:].max(axis=0) + 2 if len(coords_np) else np.zeros(3, np.int64)
    shape = np.maximum(top, min_extent).tolist()
    tensor = spconv.SparseConvTensor(torch.from_numpy(np.concatenate(feats)),
                                     torch.from_numpy(coords_np), shape, len(clouds))
    return VoxelBatch(tensor, torch.from_numpy(np.concatenate(p2v)), offset)
