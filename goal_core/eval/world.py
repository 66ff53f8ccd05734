"""A house ready for evaluation: scene, ground truth, distances and episodes."""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import List

import numpy as np

from goal_core.world.episodes import Episode, TargetDistances, sample_episodes
from goal_core.world.maps import GroundTruthMap, full_semantic_map
from goal_core.world.scene import Scene


@dataclass
class EpisodeWorld:
    """Attributes: spec (a seed or a scene-file path), scene, gt, distances."""

    spec: str
    scene: Scene
    gt: GroundTruthMap
    distances: TargetDistances


def load_scene_spec(spec: str) -> Scene:
    """A scene from an integer seed (``generate_house``) or a scene file."""
    spec = str(spec)
    if spec.lstrip('-').isdigit():
        from goal_core.world.house import generate_house
        return generate_house(int(spec))
    from goal_core.world.scene_io import load_scene
    return load_scene(spec)


def load_world(spec: str) -> EpisodeWorld:
    scene = load_scene_spec(spec)
    gt = full_semantic_map(scene)
    return EpisodeWorld(str(spec), scene, gt, TargetDistances(gt))


def scene_rng_seed(spec: str) -> int:
    """Episode-sampling seed of a scene spec (the seed itself, or a hash of the file name)."""
    spec = str(spec)
    if spec.lstrip('-').isdigit():
        return int(spec)
    return zlib.crc32(Path(spec).name.encode())


def episodes_for(spec: str, n: int, min_geodesic_m: float = 1.0) -> List[Episode]:
    """``n`` deterministic episodes in the scene ``spec``."""
    world = load_world(spec)
    rng = np.random.default_rng(scene_rng_seed(spec))
    eps = sample_episodes(world.scene, n, rng, gt=world.gt, min_geodesic_m=min_geodesic_m)
    if not str(spec).lstrip('-').isdigit():
        stem = Path(spec).stem
        eps = [Episode(f'{stem}-{k}', e.seed, e.start, e.target, e.geodesic_m)
               for k, e in enumerate(eps)]
    return eps
