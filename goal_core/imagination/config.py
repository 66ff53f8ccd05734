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

    def dit_config(self, coupling_kind: str = 'dependent'):
        from goal_core.imagination.dit import model_config
        over = {k: getattr(self, k) for k in ('input_size', 'patch_size', 'hidden_size',
                                               'depth', 'num_heads') if getattr(self, k)}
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
    time_sampling: str = 'uniform'   # 'uniform' (paper) | 'normal' (official code)
    prior: PriorFieldConfig = field(default_factory=PriorFieldConfig)

    def __post_init__(self):
        if self.kind not in ('dependent', 'independent'):
            raise ValueError(f"coupling.kind must be 'dependent' or 'independent', got {self.kind!r}")
        if self.time_sampling not in ('uniform', 'normal'):
            raise ValueError(f"time_sampling must be 'uniform' or 'normal', got "
                             f'{self.time_sampling!r}')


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


@dataclass
class ImaginationTrainConfig:
    model: ModelSection = field(default_factory=ModelSection)
    coupling: CouplingConfig = field(default_factory=CouplingConfig)
    train: TrainSection = field(default_factory=TrainSection)


@dataclass
class ImaginationConfig:
    """Inference (``Imaginer``) settings."""

    n_steps: int = 96
    waypoint_threshold: float = 0.3
    crop_expand: float = 1.4
    noise_std: float = 0.0          # paper alg. 2 adds N(0, 0.01^2); the official code none
    device: str = 'cpu'
    bf16: bool = False
    seed: Optional[int] = 0
