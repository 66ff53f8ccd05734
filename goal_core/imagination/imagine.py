"""Imagine the unobserved part of a semantic map and propose a target waypoint (the contract).

``Imaginer.imagine(partial, target)``: crop a square of side epsilon x (bbox side) about
the observed area, resize it to L, integrate the flow with Euler from the cropped
partial map (only unknown cells move), resize back, write the result into the unknown
cells of the map, then take the argmax of the target channel as the waypoint when it
is at least ``waypoint_threshold`` (else ``confident=False``; the planner falls back).
``n_samples > 1`` integrates several imaginations in one batch (different noise);
``imagined``/``target_prob`` are then their mean and ``samples`` holds each.
``PriorOnlyImaginer`` is the non-learned baseline: the LLM prior field alone.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np
import torch

from goal_core.config import from_dict
from goal_core.imagination.checkpoint import (extract_state_dict, check_compatible,
                                              infer_dit_config, read_checkpoint)
from goal_core.imagination.config import (ImaginationConfig, ImaginationTrainConfig,
                                          check_test_time_transforms)
from goal_core.imagination.crop import (ModelGrid, crop_window, extract, paste, resize,
                                        to_model_grid)
from goal_core.imagination.data import grid_side_cells
from goal_core.imagination.models import build_model
from goal_core.imagination.sampler import sample
from goal_core.imagination.smoothing import smooth_sparse
from goal_core.maps import SemanticMap

logger = logging.getLogger(__name__)

DEFAULT_MODEL = 'models/imagination_goal.pt'


@dataclass
class ImaginationResult:
    imagined: SemanticMap            # (C, H, W); observed cells exactly as in the input
    target_prob: np.ndarray          # (H, W) float32 in [0, 1]
    waypoint_cell: Optional[Tuple[int, int]]
    confident: bool
    elapsed_s: float
    samples: Tuple[np.ndarray, ...] = field(default=())   # each (C, H, W) when n_samples > 1


def _waypoint(prob: np.ndarray, threshold: float, smoothing_cells: float = 0.0,
              unknown: Optional[np.ndarray] = None):
    """Argmax cell of ``prob`` (of its Gaussian-smoothed copy over ``unknown`` cells when
    ``smoothing_cells`` > 0) and whether ``prob`` there reaches ``threshold``."""
    score = prob
    if smoothing_cells > 0:
        score = smooth_sparse(prob, smoothing_cells)
        if unknown is not None and unknown.any():
            score = np.where(unknown, score, -1.0)
    flat = int(np.argmax(score))
    r, c = divmod(flat, prob.shape[1])
    ok = bool(prob[r, c] >= threshold and prob[r, c] > 0)
    return ((int(r), int(c)) if ok else None), ok


def dihedral_views(n: int) -> Tuple[Tuple[int, bool], ...]:
    """The first ``n`` (1, 2, 4 or 8) of the square's symmetries as (quarter turns, flip)."""
    check_test_time_transforms(n)     # a cfg field set after construction is checked here
    return ((0, False), (0, True), (1, False), (1, True),
            (2, False), (2, True), (3, False), (3, True))[:n]


def to_view(x: torch.Tensor, view: Tuple[int, bool]) -> torch.Tensor:
    """(N, C, H, W) -> the map seen under ``view`` (flip the columns, then turn)."""
    k, flip = view
    x = x.flip(-1) if flip else x
    return torch.rot90(x, k, dims=(-2, -1)) if k else x


def from_view(x: torch.Tensor, view: Tuple[int, bool]) -> torch.Tensor:
    """Inverse of :func:`to_view`."""
    k, flip = view
    x = torch.rot90(x, -k, dims=(-2, -1)) if k else x
    return x.flip(-1) if flip else x


def _empty_result(partial: SemanticMap, t0: float) -> ImaginationResult:
    return ImaginationResult(partial.copy(), np.zeros(partial.geometry.shape, np.float32), None,
                             False, time.monotonic() - t0)


class Imaginer:
    """A trained flow model wrapped for map-in, map-out imagination."""

    def __init__(self, model: torch.nn.Module, cfg: ImaginationConfig = None,
                 coupling_kind: str = 'dependent', source_std: float = 1.0, name: str = 'goal',
                 crop_mode: str = 'expand', crop_m: float = 16.0):
        self.cfg = cfg or ImaginationConfig()
        self.device = torch.device(self.cfg.device)
        self.model = model.to(self.device).eval()
        self.size = model.cfg.input_size
        self.channels = model.cfg.in_channels
        self.coupling_kind, self.source_std, self.name = coupling_kind, source_std, name
        if crop_mode not in ('expand', 'metric'):
            raise ValueError(f"crop_mode must be 'expand' or 'metric', got {crop_mode!r}")
        self.crop_mode, self.crop_m = crop_mode, float(crop_m)
        self._gen = torch.Generator().manual_seed(self.cfg.seed or 0)
        self.card_samples_per_call: Optional[int] = None   # the file's draws per call

    def reseed(self, seed: int) -> None:
        """Restart the noise generator (the policy does at each episode's start)."""
        self._gen.manual_seed(int(seed) % (1 << 63))

    @classmethod
    def from_checkpoint(cls, path=None, cfg: ImaginationConfig = None) -> 'Imaginer':
        """Load our weights file, a training checkpoint or an official GOAL checkpoint.

        Without ``cfg`` the file's training crop (``coupling.crop_expand``) and calibrated
        ``waypoint_threshold`` are used; an official checkpoint gets the defaults."""
        if path is None:
            from goal_core.assets import find_asset
            path = find_asset(DEFAULT_MODEL)
        w = extract_state_dict(read_checkpoint(path), path)
        kind, src_std, crop_expand = 'dependent', 1.0, ImaginationConfig().crop_expand
        crop_mode, crop_m, noise_std = 'expand', 16.0, ImaginationConfig().noise_std
        if w.config:
            tcfg = from_dict(ImaginationTrainConfig, w.config)
            kind, src_std = tcfg.coupling.kind, tcfg.coupling.source_std
            crop_expand = tcfg.coupling.crop_expand       # infer with the training crop
            crop_mode, crop_m = tcfg.coupling.crop_mode, tcfg.coupling.crop_m
            noise_std = tcfg.coupling.noise_std           # start from the training source
            dit_cfg = tcfg.model.dit_config(kind)
        else:
            dit_cfg = infer_dit_config(w.state_dict)
            kind = 'independent' if dit_cfg.conditioning != 'none' else 'dependent'
        model = build_model(dit_cfg)
        check_compatible(model, w.state_dict, path)
        model.load_state_dict({k: v.float() for k, v in w.state_dict.items()})
        if cfg is None:
            cfg = ImaginationConfig(crop_expand=crop_expand, noise_std=noise_std)
            if 'waypoint_threshold' in w.meta:                # calibrated on val seeds
                cfg.waypoint_threshold = float(w.meta['waypoint_threshold'])
            if 'n_steps' in w.meta:                           # the fewest that lose nothing (val)
                cfg.n_steps = int(w.meta['n_steps'])
        out = cls(model, cfg, kind, src_std, name=w.meta.get('name', str(path)),
                  crop_mode=crop_mode, crop_m=crop_m)
        out.card_n_steps = int(w.meta['n_steps']) if 'n_steps' in w.meta else None
        if 'samples_per_call' in w.meta:                  # draws averaged by default
            out.card_samples_per_call = int(w.meta['samples_per_call'])
        return out

    def _velocity(self, cond):
        def fn(x, t):
            with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.cfg.bf16):
                return self.model(x, t, cond).float()
        return fn

    @torch.no_grad()
    def imagine_crops(self, crops: torch.Tensor, n_steps: int) -> torch.Tensor:
        """Integrate the flow on (N, C, L, L) cropped partial maps; unknown cells change."""
        known = (crops.abs().amax(dim=1, keepdim=True) > 0).float()
        return self._flow(crops, 1.0 - known, 1.0 - known, n_steps)

    @torch.no_grad()
    def imagine_grid(self, grid: ModelGrid, n_samples: int, n_steps: int) -> torch.Tensor:
        """Integrate the flow from a metric-crop grid (``n_samples`` draws of the source noise,
        as in training); fully observed pixels stay frozen, the rest (unknown and the
        partly seen boundary) moves."""
        crop = torch.from_numpy(grid.partial)[None].to(self.device).repeat(n_samples, 1, 1, 1)
        unknown = torch.from_numpy((~grid.seen_any).astype(np.float32))[None, None].to(self.device)
        move = torch.from_numpy((~grid.frozen).astype(np.float32))[None, None].to(self.device)
        return self._flow(crop, unknown.expand(n_samples, -1, -1, -1),
                          move.expand(n_samples, -1, -1, -1), n_steps)

    def _flow(self, crop: torch.Tensor, unknown: torch.Tensor, move: torch.Tensor,
              n_steps: int) -> torch.Tensor:
        """Euler from (N, C, L, L) ``crop``: source noise on ``unknown`` (N, 1, L, L) pixels,
        only ``move`` pixels change. With ``test_time_transforms`` > 1 every map is also
        integrated under that many symmetries of the square (one batch) and the results,
        turned back, are averaged."""
        views = dihedral_views(self.cfg.test_time_transforms)
        n = crop.shape[0]
        if len(views) > 1:
            crop, unknown, move = (torch.cat([to_view(x, v) for v in views])
                                   for x in (crop, unknown, move))
        noise = torch.randn(crop.shape, generator=self._gen).to(self.device)
        if self.coupling_kind == 'independent':
            x0, cond, mask = self.source_std * noise, crop, None
        else:
            x0, cond, mask = crop + self.cfg.noise_std * noise * unknown, None, move.expand_as(crop)
        out = sample(self._velocity(cond), x0, n_steps, mask)
        if len(views) == 1:
            return out
        return torch.stack([from_view(part, v) for part, v in zip(out.split(n), views)]).mean(0)

    def imagine(self, partial: SemanticMap, target: str, n_steps: int = None,
                n_samples: Optional[int] = None) -> ImaginationResult:
        """Imagine the full map from ``partial``: the mean of ``n_samples`` draws (None = the
        file's ``samples_per_call``, else 1) after ``n_steps`` Euler steps (None = the
        config's)."""
        t0 = time.monotonic()
        if n_samples is None:
            n_samples = self.card_samples_per_call or 1
        data = partial.data
        if data.shape[0] != self.channels:
            raise ValueError(f'the model imagines {self.channels} channels but the map has '
                             f'{data.shape[0]} ({partial.categories.name})')
        ch = partial.categories.channel(target)
        observed = data.max(axis=0) > 0
        if not observed.any():
            return _empty_result(partial, t0)
        if self.crop_mode == 'metric':
            side = grid_side_cells(self.crop_m, partial.geometry.resolution_m, self.size)
            grid = to_model_grid(data, observed, side, self.size)
            win = grid.window
            out = self.imagine_grid(grid, max(1, n_samples), n_steps or self.cfg.n_steps)
        else:
            win = crop_window(observed, self.cfg.crop_expand)
            crop = torch.from_numpy(np.ascontiguousarray(resize(extract(data, win), self.size)))
            out = self.imagine_crops(crop[None].to(self.device).repeat(max(1, n_samples), 1, 1, 1),
                                     n_steps or self.cfg.n_steps)
        back = resize(out.float().cpu().numpy(), win.side)
        maps = [paste(data, b, win, ~observed) for b in back]
        mean = maps[0].astype(np.float32, copy=False) if len(maps) == 1 else \
            np.mean(maps, axis=0).astype(np.float32, copy=False)
        prob = np.clip(mean[ch], 0.0, 1.0).astype(np.float32)
        wp, ok = _waypoint(prob, self.cfg.waypoint_threshold,
                           self.cfg.waypoint_smoothing_m / partial.geometry.resolution_m, ~observed)
        return ImaginationResult(SemanticMap(mean, partial.geometry, partial.categories), prob,
                                 wp, ok, time.monotonic() - t0,
                                 tuple(maps) if n_samples > 1 else ())


class PriorOnlyImaginer:
    """Non-learned baseline: the target channel is lambda x the LLM prior field (mode 'all')."""

    def __init__(self, prior=None, prior_lambda: float = 1500.0, waypoint_threshold: float = 0.02,
                 field_cfg=None, name: str = 'prior_only'):
        from goal_core.priors.field import PriorFieldConfig
        from goal_core.priors.matrices import load_prior
        self.prior = prior if prior is not None else load_prior('chatgpt')
        self.prior_lambda, self.threshold = prior_lambda, waypoint_threshold
        self.field_cfg = field_cfg or PriorFieldConfig()
        self.name = name

    def imagine(self, partial: SemanticMap, target: str, n_steps: int = None,
                n_samples: Optional[int] = None) -> ImaginationResult:
        from goal_core.priors.field import prior_field
        t0 = time.monotonic()
        prior = self.prior
        if prior.categories != partial.categories.names:
            prior = prior.subset(partial.categories.names)
        ch = partial.categories.channel(target)
        k = partial.categories.index(target)
        fieldmap = prior_field(partial.data, prior, self.field_cfg, None,
                               partial.geometry.resolution_m, mode='all', target=k)
        unknown = partial.data.max(axis=0) <= 0
        out = partial.data.copy()
        out[ch] = np.where(unknown, self.prior_lambda * fieldmap[ch], out[ch])
        prob = np.clip(out[ch], 0.0, 1.0).astype(np.float32)
        wp, ok = _waypoint(prob, self.threshold)
        return ImaginationResult(SemanticMap(out, partial.geometry, partial.categories), prob, wp,
                                 ok, time.monotonic() - t0)


def binary_display_map(data: np.ndarray, sigma_m: float = 1.0, radius_m: float = 0.5,
                       threshold: float = 0.5) -> np.ndarray:
    """(C, H, W) bool map for display of a v2 imagination (potential targets): free /
    obstacle above ``threshold``; a category where its potential says an instance lies
    within ``radius_m`` (potential >= exp(-radius^2 / 2 sigma^2))."""
    from goal_core.maps import FIRST_CATEGORY_CHANNEL
    out = np.asarray(data) >= threshold
    level = float(np.exp(-0.5 * (radius_m / sigma_m) ** 2))
    out[FIRST_CATEGORY_CHANNEL:] = np.asarray(data)[FIRST_CATEGORY_CHANNEL:] >= level
    return out
