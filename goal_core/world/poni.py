"""Readers (and writers) for PONI's precomputed MP3D semantic maps.

Two layouts (see ``shared/research/poni_semexp.md`` sec. 1.1/1.3 and ``goal_repo.md`` 2.1):

* **Training samples** ``<root>/<split>/<map>/sample_XXXXX.pbz2``: a bz2-compressed pickle of a
  dict with ``in_semmap`` (partial) and ``semmap`` (full), bool ``(23, 480, 480)``: channel 0
  floor, 1 wall, 2..22 the 21 MP3D ObjectNav categories in our ``mp3d21`` order; plus
  ``fmm_dists`` (int32 cm), ``scene_name``, ``world_xyz``, ``world_heading``. The maps are
  egocentric crops (agent at the centre, random heading), 5 cm cells, so the geometry we
  attach is centred on (0, 0).
* **Full floor maps** ``semantic_maps/<scene>.h5``: a group per floor with ``map_semantic``
  (int32 (H, W) labels: 0 out of bounds, 1 floor, 2 wall, 3 + k the k-th MP3D category),
  ``map_instance``, ``map_heights``, ``mask``; root scalars ``floor_sem_id``, ``wall_sem_id``,
  ``out-of-bounds_sem_id``. ``semmap_GT_info.json`` (optional) gives ``map_world_shift``
  (world x, z of cell (0, 0)'s centre) and ``resolution``.

Conversion into the project's convention: free <- floor; obstacle <- wall, or wall plus every
object cell when ``objects_are_obstacles`` (the default, like our generated maps, where
furniture is an obstacle); object channels unchanged. Rows stay rows: PONI's row axis is
Habitat's world z, mapped onto our +y (a mirror image of the Habitat scene, harmless for
training).

The files come from elsewhere and are not trusted. ``.pbz2`` samples are unpickled by a
restricted unpickler that builds only numpy arrays/scalars and plain containers (anything
else, e.g. a callable that would run code, is refused), after decompressing at most
``MAX_SAMPLE_BYTES``. ``.h5`` datasets are checked (integer labels, each side at most
``MAX_FLOOR_SIDE`` cells, at most ``MAX_FLOOR_CELLS`` cells, side arrays of the same shape)
before anything is read. Every malformed file raises ``PoniFormatError``.
"""

from __future__ import annotations

import bz2
import io
import json
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

from goal_core.atomic import atomic_write_bytes
from goal_core.categories import get_category_set
from goal_core.maps import CELL_SIZE_M, MapGeometry, SemanticMap

PONI_CHANNELS = 23
PONI_MAP_CELLS = 480
MAX_SAMPLE_BYTES = 64 << 20        # decompressed .pbz2 (PONI's are ~12 MB)
MAX_FLOOR_SIDE = 4000              # cells per side of an .h5 floor map (200 m at 5 cm)
MAX_FLOOR_CELLS = 9_000_000        # cells of an .h5 floor map (3000 x 3000)


class PoniFormatError(ValueError):
    """A file that does not follow PONI's layout (the message names the key)."""


@dataclass(frozen=True)
class PoniSample:
    partial: SemanticMap
    full: SemanticMap
    scene_name: str
    world_xyz: Optional[np.ndarray]
    world_heading: Optional[float]


@dataclass(frozen=True)
class PoniFloorMap:
    semantic: SemanticMap
    instances: Optional[np.ndarray]
    heights_m: Optional[np.ndarray]
    scene_name: str
    floor: str


def poni_to_semantic(onehot: np.ndarray, geometry: MapGeometry = None,
                     objects_are_obstacles: bool = True) -> SemanticMap:
    """PONI (23, H, W) bool floor/wall/objects -> our ``SemanticMap`` (see module docstring)."""
    onehot = np.asarray(onehot)
    if onehot.ndim != 3 or onehot.shape[0] != PONI_CHANNELS:
        raise PoniFormatError(f'expected a ({PONI_CHANNELS}, H, W) map, got {onehot.shape}')
    data = (onehot > 0.5).astype(np.float32)
    if objects_are_obstacles:
        data[1] = np.maximum(data[1], data[2:].max(axis=0))
        data[0] *= 1.0 - data[1]
    geometry = geometry or centred_geometry(onehot.shape[1], onehot.shape[2])
    return SemanticMap(data, geometry, get_category_set('mp3d21'))


def centred_geometry(height: int, width: int, resolution_m: float = CELL_SIZE_M) -> MapGeometry:
    return MapGeometry(height, width, (-width * resolution_m / 2, -height * resolution_m / 2),
                       resolution_m)


def _np_reconstruct(cls, shape, dtype):
    """``ndarray.__reduce__``'s constructor, for ndarray only; the real shape comes with the
    data in ``__setstate__`` (which checks it against the bytes given)."""
    if cls is not np.ndarray:
        raise pickle.UnpicklingError(f'array subclass {cls!r} not allowed')
    return _NP_MULTIARRAY._reconstruct(np.ndarray, (0,), dtype)


try:
    from numpy._core import multiarray as _NP_MULTIARRAY
    from numpy._core import numeric as _NP_NUMERIC
except ImportError:  # numpy < 2
    from numpy.core import multiarray as _NP_MULTIARRAY
    from numpy.core import numeric as _NP_NUMERIC

_SAFE_GLOBALS = {}
for _mod in ('numpy.core', 'numpy._core'):
    _SAFE_GLOBALS[(f'{_mod}.multiarray', '_reconstruct')] = _np_reconstruct
    _SAFE_GLOBALS[(f'{_mod}.multiarray', 'scalar')] = _NP_MULTIARRAY.scalar
    _SAFE_GLOBALS[(f'{_mod}.numeric', '_frombuffer')] = _NP_NUMERIC._frombuffer
_SAFE_GLOBALS.update({('numpy', 'ndarray'): np.ndarray, ('numpy', 'dtype'): np.dtype,
                      ('_codecs', 'encode'): __import__('codecs').encode,
                      ('builtins', 'set'): set, ('builtins', 'frozenset'): frozenset,
                      ('builtins', 'bytearray'): bytearray, ('builtins', 'complex'): complex})


class _SafeUnpickler(pickle.Unpickler):
    """Builds numpy arrays/scalars and plain containers; refuses every other global."""

    def find_class(self, module, name):
        try:
            return _SAFE_GLOBALS[(module, name)]
        except KeyError:
            raise pickle.UnpicklingError(f'{module}.{name} not allowed in a PONI sample '
                                         '(only numpy arrays and plain containers)') from None


def safe_unpickle(data: bytes):
    """Unpickle ``data`` allowing only numpy arrays/scalars and plain containers."""
    return _SafeUnpickler(io.BytesIO(data)).load()


def _decompress_limited(path: Path, limit: int) -> bytes:
    """bz2-decompress ``path``, refusing output beyond ``limit`` bytes (a bomb stops early)."""
    if path.stat().st_size > limit:
        raise PoniFormatError(f'{path}: {path.stat().st_size} bytes compressed, more than '
                              f'{limit}')
    out, size = [], 0
    dec = bz2.BZ2Decompressor()
    with open(path, 'rb') as fh:
        while True:
            if dec.eof:          # multi-stream files: a new decompressor for the rest
                rest = dec.unused_data
                dec = bz2.BZ2Decompressor()
                if not rest and not (rest := fh.read(1 << 20)):
                    break
                chunk = dec.decompress(rest, max_length=limit + 1 - size)
            elif dec.needs_input:
                data = fh.read(1 << 20)
                if not data:
                    raise EOFError('compressed data ended before the end-of-stream marker')
                chunk = dec.decompress(data, max_length=limit + 1 - size)
            else:
                chunk = dec.decompress(b'', max_length=limit + 1 - size)
            size += len(chunk)
            if size > limit:
                raise PoniFormatError(f'{path}: decompresses to more than {limit} bytes')
            out.append(chunk)
    return b''.join(out)


def _map_array(doc: Dict, key: str) -> np.ndarray:
    v = doc[key]
    if isinstance(v, np.ndarray) and v.dtype.kind in 'biuf':
        return v
    kind = v.dtype if isinstance(v, np.ndarray) else type(v).__name__
    raise PoniFormatError(f'{key}: expected a bool/numeric array, got {kind}')


def read_poni_sample(path, objects_are_obstacles: bool = True) -> PoniSample:
    """Read one PONI ``.pbz2`` training sample (restricted unpickling, size-limited)."""
    path = Path(path)
    try:
        doc = safe_unpickle(_decompress_limited(path, MAX_SAMPLE_BYTES))
    except PoniFormatError:
        raise
    except pickle.UnpicklingError as exc:
        raise PoniFormatError(f'{path}: {exc}') from None
    except (OSError, EOFError, ValueError) as exc:
        raise PoniFormatError(f'{path}: not a bz2-compressed pickle: {exc}') from None
    except Exception as exc:  # noqa: BLE001 -- a crafted pickle raises anything
        raise PoniFormatError(f'{path}: not a PONI pickle ({type(exc).__name__}: {exc})') from None
    if not isinstance(doc, dict):
        raise PoniFormatError(f'{path}: expected a dict, got {type(doc).__name__}')
    for key in ('in_semmap', 'semmap'):
        if key not in doc:
            raise PoniFormatError(f'{path}: missing key {key!r}')
    try:
        full_a, part_a = _map_array(doc, 'semmap'), _map_array(doc, 'in_semmap')
        if full_a.shape != part_a.shape:
            raise PoniFormatError(f'in_semmap {part_a.shape} and semmap {full_a.shape} must '
                                  'have the same shape')
        full = poni_to_semantic(full_a, objects_are_obstacles=objects_are_obstacles)
        part = poni_to_semantic(part_a, objects_are_obstacles=objects_are_obstacles)
        xyz, heading = doc.get('world_xyz'), doc.get('world_heading')
        try:
            xyz = None if xyz is None else np.asarray(xyz, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise PoniFormatError(f'world_xyz: expected 3 numbers, got {xyz!r:.80}') from None
        try:
            heading = None if heading is None else float(
                np.asarray(heading, dtype=np.float64).reshape(()))
        except (TypeError, ValueError):
            raise PoniFormatError(f'world_heading: expected a number, got {heading!r:.80}') \
                from None
    except PoniFormatError as exc:
        raise PoniFormatError(f'{path}: {exc}') from None
    except (MemoryError, TypeError, ValueError) as exc:
        raise PoniFormatError(f'{path}: malformed maps ({type(exc).__name__}: {exc})') from None
    name = doc.get('scene_name', path.parent.name)
    return PoniSample(part, full, name if isinstance(name, str) else path.parent.name,
                      xyz, heading)


def write_poni_sample(path, in_semmap: np.ndarray, semmap: np.ndarray, scene_name: str = '',
                      world_xyz=(0.0, 0.0, 0.0), world_heading: float = 0.0,
                      fmm_dists: Optional[np.ndarray] = None) -> Path:
    """Write a sample in PONI's ``.pbz2`` layout (e.g. to train the official GOAL code)."""
    doc = {'in_semmap': np.asarray(in_semmap, dtype=bool), 'semmap': np.asarray(semmap, dtype=bool),
           'scene_name': scene_name, 'world_xyz': np.asarray(world_xyz, dtype=np.float64),
           'world_heading': np.float64(world_heading)}
    if fmm_dists is not None:
        doc['fmm_dists'] = np.asarray(fmm_dists, dtype=np.int32)
    atomic_write_bytes(path, bz2.compress(pickle.dumps(doc, protocol=4)))
    return Path(path)


def list_poni_samples(root, split: str = 'train') -> List[Path]:
    """``<root>/<split>/*/*.pbz2`` sorted (GOAL's glob)."""
    return sorted(Path(root).glob(f'{split}/*/*.pbz2'))


def read_poni_h5(path, floor: Optional[str] = None, info_json=None,
                 objects_are_obstacles: bool = True) -> PoniFloorMap:
    """Read one floor of a PONI ``semantic_maps/<scene>.h5`` file."""
    import h5py
    path = Path(path)
    scene = path.stem
    try:
        f = h5py.File(path, 'r')
    except OSError as exc:
        raise PoniFormatError(f'{path}: not an HDF5 file ({exc})') from None
    try:
        with f:
            floors = sorted(k for k in f.keys() if isinstance(f[k], h5py.Group))
            if not floors:
                raise PoniFormatError(f'{path}: no floor groups')
            floor = floors[0] if floor is None else str(floor)
            if floor not in f:
                raise PoniFormatError(f'{path}: no floor {floor!r}; floors: {", ".join(floors)}')
            g = f[floor]
            shape = _check_h5_labels(g, floor)
            labels = np.asarray(g['map_semantic'], dtype=np.int64)
            ids = {k: _h5_scalar(f, k) for k in ('floor_sem_id', 'wall_sem_id') if k in f}
            instances = (np.asarray(_h5_side(g, 'map_instance', shape, floor))
                         if 'map_instance' in g else None)
            heights = (np.asarray(_h5_side(g, 'map_heights', shape, floor), np.float32)
                       if 'map_heights' in g else None)
            onehot = labels_to_onehot(labels, ids.get('floor_sem_id', 1),
                                      ids.get('wall_sem_id', 2))
            geometry = _h5_geometry(labels.shape, scene,
                                    info_json or path.parent / 'semmap_GT_info.json')
            semantic = poni_to_semantic(onehot, geometry, objects_are_obstacles)
    except PoniFormatError as exc:
        msg = str(exc)
        raise PoniFormatError(msg if msg.startswith(str(path)) else f'{path}: {msg}') from None
    except (OSError, KeyError, TypeError, ValueError, MemoryError) as exc:
        raise PoniFormatError(f'{path}: malformed PONI floor map ({type(exc).__name__}: '
                              f'{exc})') from None
    return PoniFloorMap(semantic, instances, heights, scene, floor)


def _check_h5_labels(g, floor: str):
    """Shape of ``map_semantic``, checked (2-D, integer, within the size bounds) unread."""
    import h5py
    if 'map_semantic' not in g or not isinstance(g['map_semantic'], h5py.Dataset):
        raise PoniFormatError(f'{floor}/map_semantic missing')
    ds = g['map_semantic']
    if len(ds.shape) != 2:
        raise PoniFormatError(f'{floor}/map_semantic must be 2-D, got {ds.shape}')
    if ds.dtype.kind not in 'iu':
        raise PoniFormatError(f'{floor}/map_semantic must hold integer labels, got {ds.dtype}')
    h, w = ds.shape
    if max(h, w) > MAX_FLOOR_SIDE or h * w > MAX_FLOOR_CELLS:
        raise PoniFormatError(f'{floor}/map_semantic of {h} x {w} cells is too large (at most '
                              f'{MAX_FLOOR_SIDE} per side and {MAX_FLOOR_CELLS} in all)')
    return ds.shape


def _h5_side(g, key: str, shape, floor: str):
    import h5py
    ds = g[key]
    if not isinstance(ds, h5py.Dataset) or ds.shape != shape or ds.dtype.kind not in 'biuf':
        raise PoniFormatError(f'{floor}/{key}: expected a numeric {shape} array like '
                              f'map_semantic, got {getattr(ds, "shape", "a group")}')
    return ds


def _h5_scalar(f, key: str) -> int:
    import h5py
    ds = f[key]
    if not isinstance(ds, h5py.Dataset) or ds.size != 1 or ds.dtype.kind not in 'iu':
        raise PoniFormatError(f'{key}: expected one integer')
    return int(np.asarray(ds).reshape(()))


def labels_to_onehot(labels: np.ndarray, floor_id: int = 1, wall_id: int = 2) -> np.ndarray:
    """PONI label image -> (23, H, W) bool: floor, wall, then label 3 + k as category k."""
    out = np.zeros((PONI_CHANNELS,) + labels.shape, dtype=bool)
    out[0] = labels == floor_id
    out[1] = labels == wall_id
    for k in range(PONI_CHANNELS - 2):
        out[2 + k] = labels == 3 + k
    return out


def _h5_geometry(shape, scene: str, info_path) -> MapGeometry:
    info_path = Path(info_path)
    if info_path.exists():
        info: Dict = json.loads(info_path.read_text()).get(scene, {})
        shift = info.get('map_world_shift')
        res = float(info.get('resolution', CELL_SIZE_M))
        if shift is not None:
            sx, sz = float(shift[0]), float(shift[-1])   # (x, y, z) or (x, z)
            return MapGeometry(shape[0], shape[1], (sx - res / 2, sz - res / 2), res)
    return MapGeometry(shape[0], shape[1], (0.0, 0.0), CELL_SIZE_M)


def write_poni_h5(path, floors: Dict[str, np.ndarray], heights: Optional[Dict] = None) -> Path:
    """Write label images ``{floor_id: (H, W) int}`` in PONI's h5 layout (tests, exports)."""
    import h5py
    from goal_core.atomic import atomic_path
    with atomic_path(path, suffix='.h5') as tmp:
        with h5py.File(tmp, 'w') as f:
            for name, labels in floors.items():
                g = f.create_group(str(name))
                g.create_dataset('map_semantic', data=np.asarray(labels, dtype=np.int32))
                g.create_dataset('map_instance', data=np.zeros_like(labels, dtype=np.int32))
                g.create_dataset('mask', data=np.asarray(labels) > 0)
                h = (heights or {}).get(name, np.zeros(np.shape(labels), np.float32))
                g.create_dataset('map_heights', data=h)
            f.create_dataset('floor_sem_id', data=1)
            f.create_dataset('wall_sem_id', data=2)
            f.create_dataset('out-of-bounds_sem_id', data=0)
    return Path(path)


class PoniPairDataset:
    """PONI ``.pbz2`` samples behind the ``MapPairDataset`` interface (``[i] -> MapPair``).

    ``seed`` is -1 and ``mask_kind`` is ``'poni'``; ``mask`` is where the partial map has
    any channel set. Maps are converted with ``objects_are_obstacles``.
    """

    def __init__(self, root, split: str = 'train', objects_are_obstacles: bool = True):
        self.files = list_poni_samples(root, split)
        if not self.files:
            raise PoniFormatError(f'no {split}/*/*.pbz2 samples under {root}')
        self.objects_are_obstacles = objects_are_obstacles

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int):
        from goal_core.world.dataset import MapPair
        s = read_poni_sample(self.files[i], self.objects_are_obstacles)
        full, part = s.full.data > 0.5, s.partial.data > 0.5
        return MapPair(part, full, s.full.geometry, -1, 'poni', part.any(axis=0), i)


def open_poni_dataset(path, split: str = 'train', objects_are_obstacles: bool = True):
    """PONI samples under ``path``: either a root with ``<split>/<map>/*.pbz2`` or a split
    directory with ``<map>/*.pbz2`` directly."""
    path = Path(path)
    if not list_poni_samples(path, split) and sorted(path.glob('*/*.pbz2')):
        return PoniPairDataset(path.parent, path.name, objects_are_obstacles)
    return PoniPairDataset(path, split, objects_are_obstacles)
