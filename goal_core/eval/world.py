"""A house ready for evaluation: scene, ground truth, distances and episodes."""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import List, Optional

import numpy as np

from goal_core.agent.detection import DetectionConfig, instance_detectable
from goal_core.maps import FIRST_CATEGORY_CHANNEL, SemanticMap
from goal_core.world.episodes import (Episode, EpisodeRules, TargetDistances,
                                      sample_objectnav_episodes)
from goal_core.world.maps import GroundTruthMap, full_semantic_map
from goal_core.world.scene import Scene
from goal_core.world.shapes import OBJECT_STYLES


@dataclass
class EpisodeWorld:
    """Attributes: spec (a seed or a scene-file path), scene, gt, distances, and
    ``observable``: the true map as the detection rule can see it (category cells of
    objects entirely above ``DetectionConfig.max_object_height_m`` removed; the obstacle
    channel kept). Built on first use."""

    spec: str
    scene: Scene
    gt: GroundTruthMap
    distances: TargetDistances
    _observable: Optional[SemanticMap] = None

    @property
    def observable(self) -> SemanticMap:
        if self._observable is None:
            self._observable = detectable_truth(self.scene, self.gt)
        return self._observable


def detectable_truth(scene: Scene, gt: GroundTruthMap,
                     cfg: DetectionConfig = DetectionConfig()) -> SemanticMap:
    """``gt.semantic`` with only the category cells of objects that have a part at or
    below ``cfg.max_object_height_m`` (``goal_core.agent.detection``)."""
    from goal_core.world.maps import object_corners, polygon_window
    sem = gt.semantic.copy()
    geo, cats = sem.geometry, sem.categories
    sem.data[FIRST_CATEGORY_CHANNEL:] = 0.0
    for obj in scene.objects:
        bottom = obj.center[2] - obj.size[2] / 2.0
        if not instance_detectable(bottom, cfg) or obj.category not in cats.names:
            continue
        win = polygon_window(object_corners(obj, geo.resolution_m), geo)
        if win is None:
            continue
        rows, cols, cells = win
        sem.data[cats.channel(obj.category)][rows, cols][cells] = 1.0
    # Only where the true map has the category (rasterisation is the same code).
    sem.data[FIRST_CATEGORY_CHANNEL:] *= gt.semantic.data[FIRST_CATEGORY_CHANNEL:] > 0.5
    return sem


def detectable_categories(world: 'EpisodeWorld') -> List[str]:
    """Target categories the detection rule can find in ``world`` (some cell present)."""
    obs = world.observable
    return [name for name in obs.categories.names if obs.category(name).any()]


def seed_spec(spec: str) -> Optional[tuple]:
    """``(seed, object_style)`` of a generated-house spec, ``'SEED'`` or ``'SEED:STYLE'``
    (``HouseConfig.object_style``, e.g. ``'2000001:parts'``); None for a scene-file path."""
    spec = str(spec)
    seed, sep, style = spec.partition(':')
    if not seed.lstrip('-').isdigit() or (sep and style not in OBJECT_STYLES):
        return None
    return int(seed), (style if sep else 'box')


def styled_spec(spec: str, style: str) -> str:
    """The spec of the generated house ``spec`` drawn in ``style`` (``'SEED:STYLE'``; the
    default box style keeps ``'SEED'``, so the records of the box world keep their keys);
    a scene file's spec is returned as it is (its style lives in the file)."""
    seeded = seed_spec(spec)
    if seeded is None:
        return str(spec)
    if style not in OBJECT_STYLES:
        raise ValueError(f'object style must be one of {OBJECT_STYLES}, got {style!r}')
    return str(seeded[0]) if style == 'box' else f'{seeded[0]}:{style}'


def load_scene_spec(spec: str) -> Scene:
    """A scene from an integer seed (``generate_house``; ``SEED:STYLE`` draws its objects in
    that style) or a scene file."""
    spec = str(spec)
    seeded = seed_spec(spec)
    if seeded is not None:
        from goal_core.world.config import HouseConfig
        from goal_core.world.house import generate_house
        return generate_house(seeded[0], HouseConfig(object_style=seeded[1]))
    from goal_core.world.scene_io import load_scene
    return load_scene(spec)


def load_world(spec: str) -> EpisodeWorld:
    scene = load_scene_spec(spec)
    gt = full_semantic_map(scene)
    return EpisodeWorld(str(spec), scene, gt, TargetDistances(gt))


def scene_rng_seed(spec: str) -> int:
    """Episode-sampling seed of a scene spec (the seed itself, or a hash of the file name)."""
    seeded = seed_spec(spec)
    if seeded is not None:
        return seeded[0]
    return zlib.crc32(Path(str(spec)).name.encode())


def episodes_for(spec: str, n: int, rules: Optional[EpisodeRules] = None,
                 map_size_m: Optional[float] = None) -> List[Episode]:
    """``n`` deterministic episodes in the scene ``spec`` under the Habitat rules
    (``EpisodeRules``): targets the detection rule can find, not in view from the start;
    with ``map_size_m`` the nearest view point lies inside an agent map of that side
    centred on the start (2 m to spare)."""
    from goal_core.eval.visibility import target_visible
    world = load_world(spec)
    rules = rules or EpisodeRules()
    if map_size_m is not None and rules.max_target_offset_m is None:
        rules = replace(rules, max_target_offset_m=map_size_m / 2.0 - 2.0)
    rng = np.random.default_rng(scene_rng_seed(spec))
    obs, heights = world.observable, world.gt.heights_m

    def visible(target, pose):
        return target_visible(obs, target, pose, heights_m=heights)

    eps = sample_objectnav_episodes(world.scene, n, rng, rules,
                                    categories=detectable_categories(world), visible=visible,
                                    gt=world.gt)
    if seed_spec(spec) is None:
        stem = Path(spec).stem
        eps = [replace(e, episode_id=f'{stem}-{k}') for k, e in enumerate(eps)]
    return eps
