"""Evaluation defaults."""

from __future__ import annotations

from dataclasses import dataclass, replace

from goal_core.agent.config import ExplorationConfig, ObjectNavConfig

MODES = ('gt', 'learned', 'gt2d')


@dataclass(frozen=True)
class EvalConfig:
    """How episodes are run.

    Attributes:
        mode: 'gt' (rendered depth + ground-truth labels), 'learned' (rendered RGB-D +
            the learned segmentation), 'gt2d' (2-D visibility on the true map, no rendering).
        max_steps: episode length limit (500, as in Habitat ObjectNav).
        camera_width / camera_height: rendered resolution (same 79 deg HFOV); 160x120 is
            the resolution SemExp/PONI process frames at.
        allow_sliding: slide along walls on a blocked forward step (Habitat does).
        episodes_per_scene: episodes sampled per house.
        min_geodesic_m: shortest allowed start-to-target distance.
        save_maps: keep the final and imagined maps of this many episodes (figures).
        record_trajectory: keep per-step positions in the records.
        map_size_m: side of the agent's square map, centred on the start pose (SemExp /
            PONI / GOAL on MP3D: 48 m); nothing about the house is given to the agent.
        success_distance_m / require_visible: the success rule (``goal_core.eval.success``).
    """

    mode: str = 'gt'
    max_steps: int = 500
    camera_width: int = 160
    camera_height: int = 120
    allow_sliding: bool = True
    episodes_per_scene: int = 1
    min_geodesic_m: float = 1.0
    save_maps: int = 4
    record_trajectory: bool = True
    map_size_m: float = 48.0
    success_distance_m: float = 1.0
    require_visible: bool = True

    def __post_init__(self):
        if self.mode not in MODES:
            raise ValueError(f'unknown mode {self.mode!r}; choose one of {", ".join(MODES)}')
        if self.map_size_m <= 2.0:
            raise ValueError(f'map_size_m must exceed 2 m, got {self.map_size_m}')
        if self.max_steps < 1:
            raise ValueError(f'max_steps must be >= 1, got {self.max_steps}')


def exploration_for(mode: str) -> ExplorationConfig:
    """The agent's exploration settings in an observation mode.

    The defaults are those of a depth camera (gt and learned modes, the ROS nodes). The 2-D
    visibility mode sees over low furniture, so its maps have no occlusion pockets to skip:
    it runs with ``pocket_max_m2 = 0`` (on 150 val episodes the pocket rule moved its
    frontier SPL by -0.6 [-2.4, +1.0], against +6.2 [+2.8, +10.0] in gt mode; docs/benchmark.md).
    """
    if mode not in MODES:
        raise ValueError(f'unknown mode {mode!r}; choose one of {", ".join(MODES)}')
    explore = ExplorationConfig()
    return replace(explore, pocket_max_m2=0.0) if mode == 'gt2d' else explore


def agent_config_for(mode: str) -> ObjectNavConfig:
    """``ObjectNavConfig()`` with ``exploration_for(mode)``."""
    return replace(ObjectNavConfig(), exploration=exploration_for(mode))
