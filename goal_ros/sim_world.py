"""World pieces for sim_node: house, episodes and the success measure (core adapters).

``goal_core.world`` provides the house generator, the simulator and (when present) the
episode sampler; the fallbacks here cover a core piece that is not there yet.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import List

import numpy as np

from goal_core.geometry import Pose2D

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SimEpisode:
    """One ObjectNav episode (mirrors ``goal_core.world.episodes.Episode``)."""

    episode_id: str
    seed: int
    start: Pose2D
    target: str
    geodesic_m: float


def load_scene(spec: str, side_m: float = 0.0):
    """A house from a seed (``'2000000'``) or a scene file; ``side_m`` > 0 makes a small
    square house of that side from the seed."""
    if side_m > 0:
        from goal_core.world.config import HouseConfig
        from goal_core.world.house import generate_house
        return generate_house(int(spec), HouseConfig.v2(width_range_m=(side_m, side_m),
                                                        depth_range_m=(side_m, side_m),
                                                        rooms_range=(1, 2)))
    try:
        from goal_core.world.scene_io import scene_from_seed_or_file
        return scene_from_seed_or_file(spec)
    except ImportError:
        from goal_core.world.house import generate_house
        return generate_house(int(spec))


def ground_truth(scene):
    from goal_core.world.maps import full_semantic_map
    return full_semantic_map(scene)


def sample_episodes(scene, gt, n: int, seed: int, target: str = '') -> List[SimEpisode]:
    """``n`` episodes: the core sampler if present, else uniform reachable starts."""
    rng = np.random.default_rng(seed)
    try:
        from goal_core.world.episodes import sample_episodes as core_sample
        eps = core_sample(scene, n, rng)
        out = [SimEpisode(str(e.episode_id), int(e.seed), e.start, e.target, float(e.geodesic_m))
               for e in eps]
        if target:
            out = [SimEpisode(e.episode_id, e.seed, e.start, target,
                              distance_to_target(gt, target, (e.start.x, e.start.y)))
                   for e in out]
        return out
    except ImportError:
        return _fallback_episodes(scene, gt, n, rng, target)


def _fallback_episodes(scene, gt, n, rng, target) -> List[SimEpisode]:
    sem = gt.semantic
    present = [c for c in sem.categories.names if sem.category(c).any()]
    rows, cols = np.nonzero(gt.navigable)
    out = []
    for k in range(200 * max(n, 1)):
        if len(out) >= n or not len(rows) or not present:
            break
        tgt = target or present[int(rng.integers(len(present)))]
        i = int(rng.integers(len(rows)))
        x, y = sem.geometry.cell_to_world(rows[i], cols[i])
        d = distance_to_target(gt, tgt, (float(x), float(y)))
        if 1.0 < d < 20.0:
            yaw = float(rng.uniform(-math.pi, math.pi))
            out.append(SimEpisode(f'{scene.seed}-{len(out)}', int(scene.seed or 0),
                                  Pose2D(float(x), float(y), yaw), tgt, d))
    return out


def distance_to_target(gt, target: str, xy, success_distance_m: float = 1.0) -> float:
    """Geodesic metres from ``xy`` to the success boundary around ``target`` (0 inside)."""
    try:
        from goal_core.world.episodes import distance_to_target as core_distance
        return float(core_distance(gt, target, xy))
    except ImportError:
        pass
    field = _target_field(gt, target)
    geo = gt.semantic.geometry
    r, c = geo.world_to_cell(xy[0], xy[1])
    if not geo.contains(r, c):
        return math.inf
    return max(float(field[int(r), int(c)]) - success_distance_m, 0.0)


_FIELDS: dict = {}


def _target_field(gt, target: str) -> np.ndarray:
    """Geodesic metres to ``target``'s footprint through free space (cached per map)."""
    key = (id(gt), target)
    if key not in _FIELDS:
        from goal_core.planning.fmm import geodesic_distance
        sem = gt.semantic
        goal = sem.category(target) > 0.5
        try:
            _FIELDS[key] = geodesic_distance((sem.free > 0.5) | goal, goal,
                                             sem.geometry.resolution_m)
        except ValueError:  # target not adjacent to any free cell
            _FIELDS[key] = np.full(sem.geometry.shape, np.inf)
        if len(_FIELDS) > 64:
            _FIELDS.pop(next(iter(_FIELDS)))
    return _FIELDS[key]


def make_sim(scene, width: int, height: int, hfov_deg: float, max_steps: int):
    from goal_core.embodiment import AgentConfig, CameraConfig
    from goal_core.world.motion import WorldSim
    cam = CameraConfig(width=width, height=height, hfov_deg=hfov_deg)
    return WorldSim(scene, AgentConfig(max_steps=max_steps), cam)
