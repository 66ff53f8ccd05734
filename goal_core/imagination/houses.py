"""A cache of full ground-truth house maps, and partial maps drawn from it online.

Training with masks drawn fresh at every step needs the houses, not a fixed set of
(partial, full) pairs. ``build_house_cache`` generates the houses once (sharded,
resumable, every shard written atomically) and stores per house its (C, H, W) full
semantic map, its navigable cells and its view occluders (all ``np.packbits``)::

    <dir>/manifest.json              format, split, seeds, shard list, map config
    <dir>/houses_00000.npz           ``meta`` (JSON) + ``full_<j>``, ``nav_<j>``, ``occ_<j>``

``HouseCache`` reads every shard into memory (still packed: ~0.1 MB per house), and
``OnlineMaskDataset`` draws, for an index and a ``numpy`` generator, a fresh shortest
path and its square or egocentric visibility mask (``goal_core.world.masks``, run on
a grid of ``mask_resolution_m`` for speed and upsampled to the map), returning a
``MapPair``-like item. The data seen by a run are a function of (seed, step).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from goal_core.atomic import atomic_save_with, atomic_write_json
from goal_core.maps import MapGeometry

logger = logging.getLogger(__name__)

FORMAT_NAME = 'goal-house-cache'
MANIFEST = 'manifest.json'


class HouseCacheError(RuntimeError):
    """A house-cache directory that is missing, incomplete or of another format."""


def _pack(a: np.ndarray) -> np.ndarray:
    return np.packbits(np.asarray(a, dtype=bool).ravel())


def _unpack(packed: np.ndarray, shape) -> np.ndarray:
    return np.unpackbits(packed, count=int(np.prod(shape))).astype(bool).reshape(shape)


def shard_name(index: int) -> str:
    return f'houses_{index:05d}.npz'


def build_house_shard(path, seeds: Sequence[int], dataset_cfg=None) -> Dict:
    """Generate the houses ``seeds``; write their maps as one shard atomically."""
    from goal_core.world.config import DatasetConfig
    from goal_core.world.house import generate_house
    from goal_core.world.layout import LayoutError
    from goal_core.world.maps import full_semantic_map
    from goal_core.world.masks import occluders_of
    cfg = dataset_cfg or DatasetConfig()
    arrays, houses, skipped = {}, [], []
    for seed in seeds:
        try:
            gt = full_semantic_map(generate_house(int(seed), cfg.house), cfg.map)
        except LayoutError as exc:
            logger.warning('house %d skipped: %s', seed, exc)
            skipped.append(int(seed))
            continue
        j, g = len(houses), gt.geometry
        houses.append({'seed': int(seed), 'height': g.height, 'width': g.width,
                       'channels': int(gt.semantic.data.shape[0]),
                       'origin_xy_m': list(g.origin_xy_m), 'resolution_m': g.resolution_m})
        arrays[f'full_{j}'] = _pack(gt.semantic.data > 0.5)
        arrays[f'nav_{j}'] = _pack(gt.navigable)
        arrays[f'occ_{j}'] = _pack(occluders_of(gt, cfg.mask))
    meta = {'format': FORMAT_NAME, 'seeds': [int(s) for s in seeds], 'houses': houses,
            'skipped_seeds': skipped}
    arrays['meta'] = np.frombuffer(json.dumps(meta).encode('utf-8'), dtype=np.uint8)
    atomic_save_with(path, lambda p: np.savez_compressed(p, **arrays), suffix='.npz')
    return {'file': Path(path).name, 'seeds': [int(seeds[0]), int(seeds[-1])],
            'num_houses': len(houses)}


def _read_meta(path) -> Dict:
    with np.load(path) as z:
        return json.loads(bytes(z['meta']).decode('utf-8'))


def build_house_cache(out_dir, seeds: Sequence[int], split: str = 'train',
                      houses_per_shard: int = 50, dataset_cfg=None,
                      progress: Optional[Callable] = None) -> Dict:
    """Build (or resume) a house cache; a shard that exists with the same seeds is kept."""
    from goal_core.config import to_dict
    from goal_core.seeds import check_split
    from goal_core.world.config import DatasetConfig
    cfg = dataset_cfg or DatasetConfig()
    seeds = [int(s) for s in seeds]
    if split is not None:
        check_split(seeds, split)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    chunks = [seeds[i:i + houses_per_shard] for i in range(0, len(seeds), houses_per_shard)]
    bar = progress(total=len(chunks), initial=0) if progress else None
    entries = []
    for k, chunk in enumerate(chunks):
        path = out / shard_name(k)
        entry = None
        if path.exists():
            try:
                meta = _read_meta(path)
                if meta.get('seeds') == chunk:
                    entry = {'file': path.name, 'seeds': [chunk[0], chunk[-1]],
                             'num_houses': len(meta['houses'])}
            except Exception as exc:  # a damaged shard is rebuilt
                logger.warning('%s unreadable (%s); rebuilding', path, exc)
        if entry is None:
            entry = build_house_shard(path, chunk, cfg)
        entries.append(entry)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    manifest = {'format': FORMAT_NAME, 'split': split, 'num_seeds': len(seeds),
                'num_houses': sum(e['num_houses'] for e in entries), 'shards': entries,
                'dataset_config': to_dict(cfg)}
    atomic_write_json(out / MANIFEST, manifest, indent=1)
    return manifest


@dataclass
class CachedHouse:
    seed: int
    shape: tuple                 # (C, H, W)
    geometry: MapGeometry
    full: np.ndarray             # packed bits
    nav: np.ndarray
    occ: np.ndarray

    def full_map(self) -> np.ndarray:
        return _unpack(self.full, self.shape)

    def navigable(self) -> np.ndarray:
        return _unpack(self.nav, self.shape[1:])

    def occluders(self) -> np.ndarray:
        return _unpack(self.occ, self.shape[1:])


class HouseCache:
    """Every house of a cache directory, in memory (packed)."""

    def __init__(self, root):
        root = Path(root)
        mpath = root / MANIFEST
        if not mpath.is_file():
            raise HouseCacheError(f'{root}: no {MANIFEST} (build it with '
                                  f'goal_core.imagination.houses.build_house_cache)')
        self.manifest = json.loads(mpath.read_text())
        if self.manifest.get('format') != FORMAT_NAME:
            raise HouseCacheError(f'{mpath}: not a house cache')
        self.houses: List[CachedHouse] = []
        for entry in self.manifest['shards']:
            with np.load(root / entry['file']) as z:
                meta = json.loads(bytes(z['meta']).decode('utf-8'))
                for j, h in enumerate(meta['houses']):
                    geo = MapGeometry(h['height'], h['width'], tuple(h['origin_xy_m']),
                                      h['resolution_m'])
                    self.houses.append(CachedHouse(h['seed'], (h['channels'], h['height'],
                                                               h['width']), geo,
                                                   z[f'full_{j}'], z[f'nav_{j}'],
                                                   z[f'occ_{j}']))
        if not self.houses:
            raise HouseCacheError(f'{root}: the cache holds no house')

    def __len__(self) -> int:
        return len(self.houses)


@dataclass(frozen=True)
class OnlinePair:
    """A partial map drawn online (``partial == full & mask``), like ``world.dataset.MapPair``."""

    partial: np.ndarray
    full: np.ndarray
    geometry: MapGeometry
    seed: int
    mask_kind: str
    mask: np.ndarray


def _min_pool(a: np.ndarray, f: int) -> np.ndarray:
    h, w = a.shape
    hp, wp = -(-h // f) * f, -(-w // f) * f
    pad = np.zeros((hp, wp), bool)
    pad[:h, :w] = a
    return pad.reshape(hp // f, f, wp // f, f).all(axis=(1, 3))


def _max_pool(a: np.ndarray, f: int) -> np.ndarray:
    h, w = a.shape
    hp, wp = -(-h // f) * f, -(-w // f) * f
    pad = np.zeros((hp, wp), bool)
    pad[:h, :w] = a
    return pad.reshape(hp // f, f, wp // f, f).any(axis=(1, 3))


def draw_mask(house: CachedHouse, kind: str, rng: np.random.Generator, mask_cfg=None,
              mask_resolution_m: float = 0.1) -> np.ndarray:
    """(H, W) bool visibility mask of a fresh random shortest path through ``house``.

    The path and the mask are computed on a grid ``f = round(mask_resolution_m / res)``
    times coarser (navigable: all fine cells; occluders: any), then repeated back."""
    from goal_core.world.config import MaskConfig
    from goal_core.world.masks import egocentric_path_mask, sample_path, square_path_mask
    cfg = mask_cfg or MaskConfig()
    res = house.geometry.resolution_m
    f = max(1, int(round(mask_resolution_m / res)))
    cres = res * f
    ccfg = replace(cfg, waypoint_spacing_cells=max(1, int(round(cfg.waypoint_spacing_cells / f))),
                   ray_step_cells=cfg.ray_step_cells)
    nav = house.navigable()
    if f > 1:
        nav = _min_pool(nav, f)
    path = sample_path(nav, rng, ccfg, cres)
    if kind == 'square':
        m = square_path_mask(nav.shape, path, ccfg, cres)
    elif kind == 'egocentric':
        occ = house.occluders()
        m = egocentric_path_mask(_max_pool(occ, f) if f > 1 else occ, path, ccfg, cres)
    else:
        raise ValueError(f"unknown mask kind {kind!r}; known: 'square', 'egocentric'")
    if f > 1:
        m = np.repeat(np.repeat(m, f, axis=0), f, axis=1)
    h, w = house.shape[1:]
    return np.ascontiguousarray(m[:h, :w])


class OnlineMaskDataset:
    """``len`` = number of houses; ``draw(i, rng)`` = house i with a fresh random mask."""

    def __init__(self, cache: HouseCache, mask_kinds: Sequence[str] = ('square', 'egocentric'),
                 mask_resolution_m: float = 0.1, mask_cfg=None):
        self.cache, self.mask_kinds = cache, tuple(mask_kinds)
        self.mask_resolution_m, self.mask_cfg = mask_resolution_m, mask_cfg
        self.online = True

    def __len__(self) -> int:
        return len(self.cache)

    def draw(self, i: int, rng: np.random.Generator) -> OnlinePair:
        from goal_core.world.masks import PathSamplingError
        house = self.cache.houses[i]
        full = house.full_map()
        kind = self.mask_kinds[int(rng.integers(len(self.mask_kinds)))]
        for _ in range(5):
            try:
                mask = draw_mask(house, kind, rng, self.mask_cfg, self.mask_resolution_m)
            except PathSamplingError:
                continue
            if mask.any():
                break
        else:
            mask = np.ones(full.shape[1:], bool)
        return OnlinePair(full & mask[None], full, house.geometry, house.seed, kind, mask)

    def __getitem__(self, i: int) -> OnlinePair:
        return self.draw(i, np.random.default_rng([self.cache.houses[i].seed, 0]))
