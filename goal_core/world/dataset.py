"""Partial-map / full-map training pairs: sharded build with resume, and a reader.

On-disk layout (``docs/world.md`` has the full description)::

    <out_dir>/manifest.json         config, split, seeds, counts, shard list
    <out_dir>/shard_00000.npz       np.savez_compressed, one shard per ``houses_per_shard`` seeds

Each shard holds ``meta`` (uint8 UTF-8 JSON: houses with map shape and origin, samples with
house index, seed, sample index and mask kind), ``full_<j>`` (``np.packbits`` of house j's
(C, H, W) bool map) and ``mask_<i>`` (``np.packbits`` of sample i's (H, W) bool visibility
mask). The partial map is ``full & mask``. Every file is written atomically; a shard that
exists with matching seeds is skipped on a rerun, so an interrupted build resumes. The
manifest records each shard's SHA-256; on resume a shard is kept only if it still matches
(one the manifest has not recorded yet has every member's CRC checked), else it is rebuilt.
One build owns a directory at a time (``goal_core.training_io.run_dir_lock``): a second,
concurrent build is refused, so clearing a killed build's temporary files never touches
the files of a live one.
Sample ``k`` with mask kind ``m`` of house ``seed`` draws from
``default_rng([seed, k, MASK_KINDS.index(m)])``: the data do not depend on workers or sharding.
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing as mp
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from goal_core.atomic import atomic_save_with, atomic_write_json
from goal_core.config import from_dict, to_dict
from goal_core.maps import MapGeometry, channel_names
from goal_core.categories import get_category_set
from goal_core.seeds import check_split
from goal_core.training_io import RunDirBusy, run_dir_lock
from goal_core.world.config import MASK_KINDS, DatasetConfig
from goal_core.world.house import generate_house
from goal_core.world.layout import LayoutError
from goal_core.world.maps import full_semantic_map
from goal_core.world.masks import PathSamplingError, path_mask

logger = logging.getLogger(__name__)

FORMAT_NAME = 'goal-map-pairs'
FORMAT_VERSION = 1
MANIFEST = 'manifest.json'


class DatasetError(RuntimeError):
    """A dataset directory that is missing, incomplete or built with another config."""


@dataclass(frozen=True)
class MapPair:
    """One training sample. ``partial``/``full``: (C, H, W) bool; ``mask``: (H, W) bool
    visibility mask (``partial == full & mask``); ``sample_index``: k-th sample of its house."""

    partial: np.ndarray
    full: np.ndarray
    geometry: MapGeometry
    seed: int
    mask_kind: str
    mask: Optional[np.ndarray] = None
    sample_index: int = 0


def shard_name(index: int) -> str:
    return f'shard_{index:05d}.npz'


def _pack(a: np.ndarray) -> np.ndarray:
    return np.packbits(np.asarray(a, dtype=bool).ravel())


def _unpack(packed: np.ndarray, shape) -> np.ndarray:
    n = int(np.prod(shape))
    return np.unpackbits(packed, count=n).astype(bool).reshape(shape)


def build_shard(path, seeds: Sequence[int], cfg: DatasetConfig) -> Dict:
    """Generate the houses ``seeds`` and their samples; write one shard atomically."""
    arrays: Dict[str, np.ndarray] = {}
    houses, samples, skipped = [], [], []
    for seed in seeds:
        try:
            gt = full_semantic_map(generate_house(int(seed), cfg.house), cfg.map)
        except LayoutError as exc:   # a config too tight for this seed; recorded, not fatal
            logger.warning('house %d skipped: %s', seed, exc)
            skipped.append(int(seed))
            continue
        j = len(houses)
        g = gt.geometry
        houses.append({'seed': int(seed), 'height': g.height, 'width': g.width,
                       'origin_xy_m': list(g.origin_xy_m), 'resolution_m': g.resolution_m})
        arrays[f'full_{j}'] = _pack(gt.semantic.data > 0.5)
        for k in range(cfg.samples_per_house):
            for kind in cfg.mask_kinds:
                rng = np.random.default_rng([int(seed), k, MASK_KINDS.index(kind)])
                try:
                    mask = path_mask(gt, kind, rng, cfg.mask)
                except PathSamplingError as exc:
                    logger.warning('house %d sample %d skipped: %s', seed, k, exc)
                    continue
                arrays[f'mask_{len(samples)}'] = _pack(mask)
                samples.append({'house': j, 'seed': int(seed), 'index': k, 'mask_kind': kind})
    meta = {'format': FORMAT_NAME, 'version': FORMAT_VERSION, 'seeds': [int(s) for s in seeds],
            'houses': houses, 'samples': samples, 'skipped_seeds': skipped}
    arrays['meta'] = np.frombuffer(json.dumps(meta).encode('utf-8'), dtype=np.uint8)
    atomic_save_with(path, lambda p: np.savez_compressed(p, **arrays), suffix='.npz')
    return _shard_entry(Path(path), meta)


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, 'rb') as fh:
        for block in iter(lambda: fh.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def _shard_entry(path: Path, meta: Dict, sha256: str = None) -> Dict:
    return {'file': path.name, 'seeds': [meta['seeds'][0], meta['seeds'][-1]],
            'num_seeds': len(meta['seeds']), 'num_houses': len(meta['houses']),
            'num_samples': len(meta['samples']), 'sha256': sha256 or file_sha256(path)}


def read_shard_meta(path) -> Dict:
    with np.load(path) as z:
        return json.loads(bytes(z['meta']).decode('utf-8'))


def _job(args):
    path, seeds, cfg_dict = args
    return build_shard(path, seeds, from_dict(DatasetConfig, cfg_dict))


def build_dataset(out_dir, seeds: Sequence[int], samples_per_house: int = None,
                  mask_kinds: Sequence[str] = None, workers: int = 1,
                  cfg: DatasetConfig = None, split: Optional[str] = 'train',
                  progress: Optional[Callable] = None) -> Dict:
    """Build (or resume) a dataset of map pairs in ``out_dir``; returns the manifest dict.

    Args:
        seeds: house seeds; checked against ``SEED_RANGES[split]`` unless ``split`` is None.
        samples_per_house, mask_kinds: override ``cfg`` (kinds from ``MASK_KINDS``).
        workers: processes (1 = in this process).
        progress: optional ``progress(total=, initial=)`` returning a bar with
            ``update(n)``/``close()`` (e.g. ``goal_core.cli.common.progress``); counts houses.
    """
    cfg = cfg or DatasetConfig()
    over = {}
    if samples_per_house is not None:
        over['samples_per_house'] = int(samples_per_house)
    if mask_kinds is not None:
        over['mask_kinds'] = list(mask_kinds)
    cfg = from_dict(DatasetConfig, {**to_dict(cfg), **over})
    for kind in cfg.mask_kinds:
        if kind not in MASK_KINDS:
            raise ValueError(f'unknown mask kind {kind!r}; known: {", ".join(MASK_KINDS)}')
    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError('no seeds to build')
    if split is not None:
        check_split(seeds, split)
    out = Path(out_dir)
    try:
        with run_dir_lock(out):  # one build per directory; a killed build's temp files go
            return _build_locked(out, cfg, split, seeds, workers, progress)
    except RunDirBusy as exc:
        raise DatasetError(str(exc)) from None


def _build_locked(out: Path, cfg: DatasetConfig, split, seeds: List[int], workers: int,
                  progress) -> Dict:
    n = cfg.houses_per_shard
    chunks = [seeds[i:i + n] for i in range(0, len(seeds), n)]
    manifest, recorded = _start_manifest(out, cfg, split, seeds)
    entries: Dict[int, Dict] = {}
    todo = []
    for k, chunk in enumerate(chunks):
        entry = _existing_shard(out / shard_name(k), chunk, recorded.get(shard_name(k)))
        if entry is not None:
            entries[k] = entry
        else:
            todo.append((k, chunk))
    done_houses = sum(e['num_seeds'] for e in entries.values())
    logger.info('%d shards, %d already built, %d to build', len(chunks), len(entries), len(todo))
    bar = progress(total=len(seeds), initial=done_houses) if progress else None
    jobs = [(str(out / shard_name(k)), chunk, to_dict(cfg)) for k, chunk in todo]
    index_of = {str(out / shard_name(k)): k for k, _ in todo}
    try:
        for entry in _run_jobs(jobs, workers):
            k = index_of[str(out / entry['file'])]
            entries[k] = entry
            manifest = _write_manifest(out, manifest, entries, len(chunks))
            if bar is not None:
                bar.update(entry['num_seeds'])
    finally:
        if bar is not None:
            bar.close()
    return _write_manifest(out, manifest, entries, len(chunks))


def _run_jobs(jobs, workers: int):
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield _job(job)
        return
    ctx = mp.get_context('fork' if 'fork' in mp.get_all_start_methods() else 'spawn')
    with ctx.Pool(min(workers, len(jobs))) as pool:
        yield from pool.imap_unordered(_job, jobs)


def _existing_shard(path: Path, chunk: List[int], recorded: Optional[Dict]) -> Optional[Dict]:
    """The manifest entry of a shard already on disk, or None to (re)build it: a shard that
    no longer matches its recorded SHA-256, or (not recorded yet) has a member failing its
    CRC, is rebuilt."""
    if not path.exists():
        return None
    try:
        digest = file_sha256(path)
        if recorded and recorded.get('sha256'):
            if digest != recorded['sha256']:
                logger.warning('%s does not match its checksum in the manifest; rebuilding',
                               path)
                return None
        else:
            with zipfile.ZipFile(path) as z:
                bad = z.testzip()
            if bad is not None:
                logger.warning('%s: member %s is corrupt; rebuilding', path, bad)
                return None
        meta = read_shard_meta(path)
    except Exception as exc:  # unreadable: rebuild it
        logger.warning('%s unreadable (%s); rebuilding', path, exc)
        return None
    if meta.get('seeds') != chunk:
        raise DatasetError(f'{path} holds seeds {meta.get("seeds", [])[:3]}..., expected '
                           f'{chunk[:3]}...; use a fresh output directory')
    return _shard_entry(path, meta, digest)


def _start_manifest(out: Path, cfg: DatasetConfig, split, seeds: List[int]) -> Dict:
    seed_info = {'first': seeds[0], 'last': seeds[-1], 'count': len(seeds),
                 'contiguous': seeds == list(range(seeds[0], seeds[0] + len(seeds)))}
    if not seed_info['contiguous']:
        seed_info['list'] = seeds
    cats = get_category_set(cfg.map.category_set)
    from goal_core.world.house import GENERATOR_VERSION
    manifest = {'format': FORMAT_NAME, 'version': FORMAT_VERSION,
                'generator_version': GENERATOR_VERSION, 'config': to_dict(cfg),
                'split': split, 'seeds': seed_info, 'category_set': cats.name,
                'channels': list(channel_names(cats)), 'shards': [], 'num_samples': 0,
                'complete': False}
    path = out / MANIFEST
    recorded = {}
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (ValueError, RecursionError) as exc:
            raise DatasetError(f'{path}: unreadable manifest ({exc}); use a fresh output '
                               'directory') from None
        for key in ('config', 'seeds', 'split', 'generator_version'):
            if old.get(key) != manifest[key]:
                raise DatasetError(f'{out} was built with a different {key}; resume needs the '
                                   'same arguments, or use a fresh output directory')
        recorded = {e['file']: e for e in old.get('shards', [])
                    if isinstance(e, dict) and isinstance(e.get('file'), str)}
    atomic_write_json(path, manifest)
    return manifest, recorded


def _write_manifest(out: Path, manifest: Dict, entries: Dict[int, Dict], n_shards: int) -> Dict:
    manifest = dict(manifest)
    manifest['shards'] = [entries[k] for k in sorted(entries)]
    manifest['num_samples'] = sum(e['num_samples'] for e in manifest['shards'])
    manifest['num_houses'] = sum(e['num_houses'] for e in manifest['shards'])
    manifest['complete'] = len(entries) == n_shards
    atomic_write_json(out / MANIFEST, manifest)
    return manifest


class MapPairDataset:
    """Random access to the samples of a built dataset (``open_dataset``).

    Works with ``torch.utils.data.DataLoader`` workers: shard files are reopened per process.
    """

    def __init__(self, path, allow_incomplete: bool = False):
        self.root = Path(path)
        mpath = self.root / MANIFEST
        if not mpath.exists():
            raise DatasetError(f'{self.root}: no {MANIFEST}; build it with `goal dataset build`')
        self.manifest = json.loads(mpath.read_text())
        if self.manifest.get('format') != FORMAT_NAME:
            raise DatasetError(f'{mpath}: not a {FORMAT_NAME} manifest')
        if not self.manifest.get('complete') and not allow_incomplete:
            raise DatasetError(f'{self.root}: build is incomplete; rerun the same '
                               '`goal dataset build` to resume (or allow_incomplete=True)')
        self.categories = get_category_set(self.manifest['category_set'])
        self._index = []      # (shard position, local sample)
        for s, entry in enumerate(self.manifest['shards']):
            self._index.extend((s, i) for i in range(entry['num_samples']))
        self._open: Dict[int, tuple] = {}
        self._pid = os.getpid()

    def __len__(self) -> int:
        return len(self._index)

    def _shard(self, s: int):
        if self._pid != os.getpid():
            self._open, self._pid = {}, os.getpid()
        if s not in self._open:
            if len(self._open) >= 4:
                old = next(iter(self._open))
                self._open.pop(old)[0].close()
            z = np.load(self.root / self.manifest['shards'][s]['file'])
            self._open[s] = (z, json.loads(bytes(z['meta']).decode('utf-8')))
        return self._open[s]

    def sample_records(self) -> List[Dict]:
        """Per-sample metadata (``seed``, ``index``, ``mask_kind``, ``house``) in dataset order."""
        out = []
        for s in range(len(self.manifest['shards'])):
            out.extend(self._shard(s)[1]['samples'])
        return out

    def __getitem__(self, i: int) -> MapPair:
        if not -len(self) <= i < len(self):
            raise IndexError(f'sample {i} out of range for {len(self)} samples')
        s, local = self._index[i]
        z, meta = self._shard(s)
        sample = meta['samples'][local]
        house = meta['houses'][sample['house']]
        shape = (house['height'], house['width'])
        full = _unpack(z[f'full_{sample["house"]}'], (2 + len(self.categories),) + shape)
        mask = _unpack(z[f'mask_{local}'], shape)
        geometry = MapGeometry(shape[0], shape[1], tuple(house['origin_xy_m']),
                               house['resolution_m'])
        return MapPair(full & mask[None], full, geometry, sample['seed'], sample['mask_kind'],
                       mask, sample['index'])


def open_dataset(path, allow_incomplete: bool = False) -> MapPairDataset:
    """Open a dataset directory written by ``build_dataset``."""
    return MapPairDataset(path, allow_incomplete)
