"""Load and save imagination weights (official GOAL checkpoints and our own).

Accepted layouts (``torch.load(weights_only=True)``): a flat state_dict; a dict with
``ema_model`` (preferred), ``model`` or ``state_dict``. Prefixes ``module.backbone.``
and ``module.`` (DDP) are stripped. Every missing, unexpected or wrongly shaped key is
reported in one ``CheckpointError``. Our files also carry ``config`` (the training
config as a dict) so the model can be rebuilt; without it the architecture is inferred
from the tensor shapes (works for official files).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Optional

import torch

from goal_core.atomic import atomic_save_with
from goal_core.imagination.dit import DiTConfig

logger = logging.getLogger(__name__)

PREFERRED_KEYS = ('ema_model', 'model', 'state_dict')
PREFIXES = ('module.backbone.', 'module.')


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read or does not fit the model (says exactly why)."""


@dataclass
class LoadedWeights:
    state_dict: Dict[str, torch.Tensor]
    source_key: str          # which entry of the file held them ('' = flat)
    config: Optional[dict]   # the saved training config, if any
    meta: dict


def read_checkpoint(path) -> dict:
    """``torch.load`` a file safely; ``CheckpointError`` on a missing or corrupt file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f'{path}: no such checkpoint file')
    try:
        obj = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:  # torch raises many types for a damaged file
        raise CheckpointError(f'{path}: cannot read checkpoint ({type(exc).__name__}: '
                              f'{str(exc).splitlines()[0] if str(exc) else ""})') from exc
    if not isinstance(obj, dict):
        raise CheckpointError(f'{path}: expected a dict, got {type(obj).__name__}')
    return obj


def strip_prefixes(sd: Dict[str, torch.Tensor]) -> Dict[str, torch.Tensor]:
    out = {}
    for k, v in sd.items():
        for p in PREFIXES:
            if k.startswith(p):
                k = k[len(p):]
                break
        out[k] = v
    return out


def extract_state_dict(obj: dict, path='checkpoint') -> LoadedWeights:
    """Pick the weights out of any accepted layout."""
    for key in PREFERRED_KEYS:
        if isinstance(obj.get(key), dict):
            sd, src = obj[key], key
            break
    else:
        sd, src = obj, ''
    tensors = {k: v for k, v in sd.items() if isinstance(v, torch.Tensor)}
    if not tensors:
        raise CheckpointError(f'{path}: no tensors found (looked for {", ".join(PREFERRED_KEYS)} '
                              f'or a flat state_dict); top-level keys: {sorted(obj)[:10]}')
    cfg = obj.get('config') if isinstance(obj.get('config'), dict) else None
    meta = obj.get('meta') if isinstance(obj.get('meta'), dict) else {}
    return LoadedWeights(strip_prefixes(tensors), src, cfg, meta)


def check_compatible(model: torch.nn.Module, sd: Dict[str, torch.Tensor], path='checkpoint'):
    """Raise ``CheckpointError`` listing every missing / unexpected / mismatching key."""
    expected = model.state_dict()
    missing = [k for k in expected if k not in sd]
    unexpected = [k for k in sd if k not in expected]
    shapes = [f'{k}: checkpoint {tuple(sd[k].shape)} vs model {tuple(v.shape)}'
              for k, v in expected.items() if k in sd and tuple(sd[k].shape) != tuple(v.shape)]
    if missing or unexpected or shapes:
        lines = [f'{path} does not fit the model:']
        if missing:
            lines.append(f'  missing keys ({len(missing)}): ' + ', '.join(missing))
        if unexpected:
            lines.append(f'  unexpected keys ({len(unexpected)}): ' + ', '.join(unexpected))
        if shapes:
            lines.append(f'  shape mismatches ({len(shapes)}):\n    ' + '\n    '.join(shapes))
        raise CheckpointError('\n'.join(lines))


def load_into(model: torch.nn.Module, path) -> LoadedWeights:
    """Load a checkpoint file into ``model`` (strict, clear errors). Returns what was read."""
    w = extract_state_dict(read_checkpoint(path), path)
    check_compatible(model, w.state_dict, path)
    ref = model.state_dict()
    model.load_state_dict({k: v.to(ref[k].dtype) for k, v in w.state_dict.items()})
    logger.info('loaded %s (%s)', path, w.source_key or 'flat state_dict')
    return w


def infer_dit_config(sd: Dict[str, torch.Tensor]) -> DiTConfig:
    """The architecture implied by the tensor shapes of a DiT state_dict."""
    try:
        w = sd['x_embedder.proj.weight']
        tokens = sd['pos_embed'].shape[1]
    except KeyError as exc:
        raise CheckpointError(f'not a DiT state_dict: no {exc.args[0]}') from None
    hidden, in_ch, patch = w.shape[0], w.shape[1], w.shape[2]
    depth = 1 + max(int(m.group(1)) for k in sd for m in [re.match(r'blocks\.(\d+)\.', k)] if m)
    mlp = sd['blocks.0.mlp.fc1.weight'].shape[0] / hidden
    grid = int(round(tokens ** 0.5))
    cond = 'cross_attention' if any(k.startswith('c_encoder.') for k in sd) else 'none'
    heads = max(1, hidden // 64)
    kw = {}
    if cond != 'none':
        kw['cond_width'] = sd['c_encoder.net.0.weight'].shape[0]
    return DiTConfig(grid * patch, patch, in_ch, hidden, depth, heads, mlp, cond, **kw)


def save_weights(path, state_dict: Dict[str, torch.Tensor], config: dict, meta: dict = None,
                 half: bool = True) -> None:
    """Write a shipped-model file: ``{'ema_model', 'config', 'meta'}`` (fp16 if ``half``)."""
    sd = {k: (v.detach().cpu().half() if half and v.is_floating_point() else v.detach().cpu())
          for k, v in state_dict.items()}
    obj = {'format': 'goal-imagination-weights-v1', 'ema_model': sd, 'config': config,
           'meta': meta or {}}
    atomic_save_with(path, lambda tmp: torch.save(obj, tmp))
