"""Defaults of the imagination stack; YAML files in ``config/models/imagination_*.yaml`` mirror them.

``ImaginationTrainConfig`` = ``model`` (architecture) + ``coupling`` (how X0/X1 are built)
+ ``train`` (optimisation and I/O). ``ImaginationConfig`` is the inference side.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from goal_core.priors.field import PriorFieldConfig


@dataclass
class ModelSection:
    """``name`` picks a ``dit.MODEL_CONFIGS`` entry; set fields override it (0 / '' = keep)."""

    name: str = 'DiT-S/8-128'
    input_size: int = 0
    patch_size: int = 0
    hidden_size: int = 0
    depth: int = 0
    num_heads: int = 0
    conditioning: str = ''     # '' = from coupling.kind ('independent' -> cross_attention)
    t_scale: float = 0.0       # t is multiplied by this before its embedding (0 = 1: old files)

    def dit_config(self, coupling_kind: str = 'dependent'):
        from goal_core.imagination.dit import model_config
        over = {k: getattr(self, k) for k in ('input_size', 'patch_size', 'hidden_size',
                                               'depth', 'num_heads', 't_scale') if getattr(self, k)}
        over['conditioning'] = self.conditioning or (
            'cross_attention' if coupling_kind == 'independent' else 'none')
        return model_config(self.name, **over)


@dataclass
class CouplingConfig:
    """X0 / X1 construction (paper eq. 8-9; appendix C.3 values)."""

    kind: str = 'dependent'          # 'dependent' (GOAL) | 'independent' (Gaussian source + CA)
    prior_lambda: float = 1500.0     # 0 = the "w/o LLM" ablation
    noise_std: float = 0.01          # Delta sigma in the unobserved region (dependent)
    source_std: float = 1.0          # std of the Gaussian source (independent)
    dilate_cells: int = 3            # gamma = observed mask dilated by this square kernel
    crop_expand: float = 1.4         # epsilon
    prior_file: str = 'chatgpt'      # shipped LLM name or a prior JSON path
    category_set: str = 'mp3d21'
    time_sampling: str = 'uniform'   # 'uniform' (paper) | 'normal' (official) | 'zero_mass'
    t0_mass: float = 0.5             # 'zero_mass': share of samples at t = 0 (the rest U[0, 1])
    crop_mode: str = 'expand'        # 'expand' (crop_expand x bbox; old files) | 'metric'
    crop_m: float = 16.0             # 'metric': window side in metres (fixed scale)
    target: str = 'binary'           # 'metric': category channels of X1 'binary' | 'potential'
    potential_sigma_m: float = 1.0   # 'potential': exp(-d^2 / 2 sigma^2), d to the true object
    prior: PriorFieldConfig = field(default_factory=PriorFieldConfig)

    def __post_init__(self):
        if self.kind not in ('dependent', 'independent'):
            raise ValueError(f"coupling.kind must be 'dependent' or 'independent', got {self.kind!r}")
        if self.time_sampling not in ('uniform', 'normal', 'zero_mass'):
            raise ValueError(f"time_sampling must be 'uniform', 'normal' or 'zero_mass', got "
                             f'{self.time_sampling!r}')
        if not 0.0 <= self.t0_mass <= 1.0:
            raise ValueError(f't0_mass must be in [0, 1], got {self.t0_mass}')
        if self.crop_mode not in ('expand', 'metric'):
            raise ValueError(f"crop_mode must be 'expand' or 'metric', got {self.crop_mode!r}")
        if self.target not in ('binary', 'potential'):
            raise ValueError(f"target must be 'binary' or 'potential', got {self.target!r}")
        if self.crop_m <= 0 or self.potential_sigma_m <= 0:
            raise ValueError('crop_m and potential_sigma_m must be positive')


@dataclass
class TrainSection:
    data: str = 'data/imagination/train'   # world dataset dir, 'poni:<dir>' or 'synthetic:<n>'
    out_dir: str = 'runs/imagination'
    steps: int = 2000
    batch_size: int = 8
    lr: float = 1.5e-4
    final_lr: float = 1e-5
    weight_decay: float = 0.01
    warmup_frac: float = 0.075
    plateau_frac: float = 0.075
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    ema_warmup: bool = False       # decay min(ema_decay, (1+n)/(10+n)): for short runs
    bf16: bool = False
    device: str = 'auto'           # 'auto' | 'cpu' | 'cuda'
    seed: int = 3407
    num_threads: int = 0           # torch CPU threads (0 = torch default)
    log_every: int = 10
    ckpt_every: int = 100
    keep_last: bool = True
    loss_region: str = 'all'       # 'all' | 'moving' (unknown + boundary pixels; 'metric' only)
    loss_category_weight: float = 1.0
    loss_free_obstacle_weight: float = 1.0
    # Within-house ranking ('metric' only): + weight x KL(q || softmax(x1_hat / tau)) per
    # (sample, category) over the house's moving pixels, q = the true potential there
    # normalised, x1_hat = x_t + (1 - t) v (the endpoint inference reads); 0 = off.
    loss_rank_weight: float = 0.0
    loss_rank_tau: float = 0.1
    val_data: str = ''             # val-split dataset dir: metrics per checkpoint ('' = none)
    val_max_samples: int = 80
    val_n_steps: int = 1
    init_from: str = ''            # weights file (shipped model or checkpoint; its EMA weights
                                   # if it has them) that a fresh run starts from, model and
                                   # EMA alike ('' = random init); a resume ignores it
    init_grow: bool = False        # init_from may hold fewer DiT blocks than this run builds
                                   # (the rest of the architecture equal): its blocks fill the
                                   # first ones, the others keep their adaLN-Zero init (zero
                                   # gates: identity), so the run starts from the file's function
    grow_lr_mult: float = 1.0      # init_grow: the new blocks learn at this x lr (at 1 their
                                   # zero gates had barely opened after 750 steps of the
                                   # session-27 screen; docs/imagination.md)

    def __post_init__(self):
        if self.loss_region not in ('all', 'moving'):
            raise ValueError(f"loss_region must be 'all' or 'moving', got {self.loss_region!r}")
        if self.loss_rank_weight < 0 or self.loss_rank_tau <= 0:
            raise ValueError('loss_rank_weight must be >= 0 and loss_rank_tau > 0')


@dataclass
class ImaginationTrainConfig:
    model: ModelSection = field(default_factory=ModelSection)
    coupling: CouplingConfig = field(default_factory=CouplingConfig)
    train: TrainSection = field(default_factory=TrainSection)


@dataclass
class ImaginationConfig:
    """Inference (``Imaginer``) settings.

    ``waypoint_smoothing_m``: the waypoint is the argmax, over the unknown cells, of the target
    channel after a Gaussian of this sigma (metres); the confidence threshold is checked on
    the unsmoothed value at that cell. 0 = the plain argmax. The category channels are
    trained as potentials of sigma 1 m, so a filter of about that scale reads the imagined
    blob's centre rather than its noisiest cell: on VAL 1.25 m was best of 0 / 0.25 / 0.5 /
    1 / 1.25 / 1.5 / 2 / 3 (argmax hit@2m 0.247 -> 0.288, 160 maps), on TEST +0.036 [+0.024,
    +0.047] (docs/imagination.md). The goal policies read it too
    (``PolicyConfig.waypoint_smoothing_m`` None): on 150 VAL ObjectNav episodes it raised
    goal's SPL by +5.6 [+1.3, +10.0] (benchmarks/results/goal_smoothing_val.md), so 1.25 is
    the default; 0 gives the plain argmax of the paper.

    ``test_time_transforms``: 1 (default), 2, 4 or 8 symmetries of the square the crop is also
    imagined under, in one batch; the fields are turned back and averaged. Screened on VAL
    (session 24, docs/imagination.md): +0.005 / +0.003 argmax hit@2m for 4 / 8 views on 160
    maps, CIs across 0, at 1.5x / 2x the time, so it stays off.
    """

    n_steps: int = 96
    waypoint_threshold: float = 0.3
    crop_expand: float = 1.4
    noise_std: float = 0.0          # paper alg. 2 adds N(0, 0.01^2); the official code none
    device: str = 'cpu'
    bf16: bool = False
    seed: Optional[int] = 0
    waypoint_smoothing_m: float = 1.25
    test_time_transforms: int = 1

    def __post_init__(self):
        check_test_time_transforms(self.test_time_transforms)


TEST_TIME_TRANSFORMS = (1, 2, 4, 8)     # view counts ImaginationConfig.test_time_transforms takes


def check_test_time_transforms(n: int) -> None:
    if n not in TEST_TIME_TRANSFORMS:
        raise ValueError(f'test_time_transforms must be one of {TEST_TIME_TRANSFORMS}, not {n}')
