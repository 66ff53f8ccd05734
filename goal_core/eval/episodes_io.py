"""Episode sets: sampled once from seeds or scene files, cached as JSON, reused on resume."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Iterable, List, Optional, Tuple

from goal_core.atomic import atomic_write_json
from goal_core.eval.runner import EpisodeJob
from goal_core.eval.world import episodes_for
from goal_core.seeds import check_split, split_seeds
from goal_core.world.episodes import Episode

logger = logging.getLogger(__name__)

SET_FILE = 'episode_set.json'


class EpisodeSetError(ValueError):
    """No usable episodes, or a cached set that does not match the request."""


def scene_specs(seeds: Optional[Iterable[int]] = None, scenes: Optional[Path] = None,
                split: str = 'test', count: int = 50) -> List[str]:
    """Scene specs: seeds (checked against ``split``), scene files in a folder, or the
    first ``count`` seeds of ``split``."""
    if scenes is not None:
        files = sorted(Path(scenes).glob('*.json'))
        if not files:
            raise EpisodeSetError(f'{scenes}: no scene files (*.json)')
        return [str(f) for f in files]
    seeds = list(seeds) if seeds is not None else list(split_seeds(split, count))
    check_split(seeds, split)
    return [str(s) for s in seeds]


def make_episode_set(specs: List[str], n: int, per_scene: int = 1,
                     map_size_m: Optional[float] = None) -> List[Tuple[str, Episode]]:
    """Up to ``n`` (spec, episode) pairs, ``per_scene`` from each scene in order
    (Habitat rules, ``goal_core.eval.world.episodes_for``)."""
    out: List[Tuple[str, Episode]] = []
    for spec in specs:
        if len(out) >= n:
            break
        for ep in episodes_for(spec, per_scene, map_size_m=map_size_m)[:n - len(out)]:
            out.append((spec, ep))
    if not out:
        raise EpisodeSetError('no usable episodes in the given scenes')
    if len(out) < n:
        logger.warning('only %d of %d episodes: give more seeds or scenes', len(out), n)
    return out


EPISODE_RULES_VERSION = 2  # bump when the episode rules change


def load_or_make_episode_set(path: Path, specs: List[str], n: int, per_scene: int = 1,
                             map_size_m: Optional[float] = None) -> List[Tuple[str, Episode]]:
    """The cached set at ``path`` if it was made for the same request, else a new one."""
    request = {'specs': specs[:max(n, 1) * 4], 'n': n, 'per_scene': per_scene,
               'world': world_fingerprint(specs[0]) if specs else None,
               'rules': EPISODE_RULES_VERSION, 'map_size_m': map_size_m}
    path = Path(path)
    if path.exists():
        doc = json.loads(path.read_text())
        if doc.get('request') == request:
            return [(e['spec'], Episode.from_dict(e['episode'])) for e in doc['episodes']]
        logger.info('%s was made for another request; sampling a new episode set', path)
    pairs = make_episode_set(specs, n, per_scene, map_size_m)
    atomic_write_json(path, {'request': request, 'episodes': [
        {'spec': s, 'episode': e.to_dict()} for s, e in pairs]}, indent=None)
    return pairs


def world_fingerprint(spec: str) -> int:
    """CRC of the first scene as generated now: a cached set made by other world code is
    not reused (its start poses may no longer be free)."""
    import zlib
    from goal_core.eval.world import load_scene_spec
    from goal_core.world.scene_io import scene_to_dict
    doc = json.dumps(scene_to_dict(load_scene_spec(spec)), sort_keys=True)
    return zlib.crc32(doc.encode())


def episode_jobs(out_dir, policy: str, n: int, seeds=None, scenes=None, split: str = 'test',
                 per_scene: int = 1, save_maps: int = 0,
                 set_path: Optional[Path] = None,
                 map_size_m: Optional[float] = None) -> List[EpisodeJob]:
    """The jobs of one policy over the (cached) episode set."""
    count = -(-n // max(per_scene, 1)) * 2  # spare seeds for houses without episodes
    specs = scene_specs(seeds, scenes, split, count)
    pairs = load_or_make_episode_set(set_path or Path(out_dir) / SET_FILE, specs, n, per_scene,
                                     map_size_m)
    return [EpisodeJob(spec, ep, policy, save_maps=k < save_maps)
            for k, (spec, ep) in enumerate(pairs)]
