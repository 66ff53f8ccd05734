"""ObjectNav episodes: a start pose, a target category, and geodesic distances to success.

The *success region* of a target category ("view points", as in Habitat ObjectNav) is the
set of navigable cells of the ground-truth map (``full_semantic_map(scene).navigable``)
whose centre lies within ``AgentConfig.success_distance_m`` (1.0 m) of a cell of that
category's channel (cell centres inside an instance's footprint), the distance measured
through free space and furniture (a fast-marching distance, so a toilet behind a wall is
not "near"). Geodesic distances are fast-marching distances
(``goal_core.planning.fmm.geodesic_distance``) on the navigable grid from a position to
the nearest view point; 0 inside the success region, so an agent that stops where
``distance_to_target`` is 0 has succeeded, and DTS is this distance at the stop position.
"""

from __future__ import annotations

import logging
import math
from dataclasses import asdict, dataclass
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np

from goal_core.categories import get_category_set
from goal_core.embodiment import AgentConfig
from goal_core.geometry import Pose2D
from goal_core.planning.fmm import geodesic_distance
from goal_core.world.maps import GroundTruthMap, full_semantic_map
from goal_core.world.motion import FootprintCollider, blocking_boxes
from goal_core.world.scene import Scene

logger = logging.getLogger(__name__)

SNAP_RADIUS_M = 0.3  # an off-grid position takes the best reachable cell this close


@dataclass(frozen=True)
class Episode:
    """One ObjectNav episode (``geodesic_m``: start to the nearest view point, metres).

    ``euclidean_m``: straight line from the start to the nearest view point (nan if not
    measured); ``visible_after_turn``: the target comes into view during a 360 deg turn
    on the start cell (None if not checked)."""

    episode_id: str
    seed: int
    start: Pose2D
    target: str
    geodesic_m: float
    euclidean_m: float = math.nan
    visible_after_turn: Optional[bool] = None

    def to_dict(self) -> dict:
        d = asdict(self)
        if not math.isfinite(d['euclidean_m']):
            d['euclidean_m'] = None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> 'Episode':
        start = d['start']
        eu = d.get('euclidean_m')
        vis = d.get('visible_after_turn')
        return cls(str(d['episode_id']), int(d['seed']),
                   Pose2D(float(start['x']), float(start['y']), float(start['yaw'])),
                   str(d['target']), float(d['geodesic_m']),
                   math.nan if eu is None else float(eu), None if vis is None else bool(vis))


@dataclass(frozen=True)
class EpisodeRules:
    """Habitat ObjectNav episode rules (habitat-lab's object-nav generator; see
    ``docs/benchmark.md``).

    Attributes:
        min_geodesic_m / max_geodesic_m: start to the nearest view point (1-30 m).
        ratio_threshold / ratio_scale / ratio_offset: an episode with geodesic/euclidean
            ratio ``r < ratio_threshold`` is kept only with probability
            ``min(1, ratio_scale * (r - ratio_offset) ** 2)`` (20 (r - 0.98)^2).
        reject_visible_start: drop starts from whose pose (heading included) the target
            is in view (needs a visibility function).
        turn_headings: headings checked for ``Episode.visible_after_turn`` (12 = 30 deg).
        max_target_offset_m: the nearest view point must lie within this of the start in
            x and in y (keeps the target inside an agent map of twice this side); None
            = no limit.
        max_tries_per_episode: rejection-sampling budget.
    """

    min_geodesic_m: float = 1.0
    max_geodesic_m: float = 30.0
    ratio_threshold: float = 1.1
    ratio_scale: float = 20.0
    ratio_offset: float = 0.98
    reject_visible_start: bool = True
    turn_headings: int = 12
    max_target_offset_m: Optional[float] = None
    max_tries_per_episode: int = 300


def keep_probability(geodesic_m: float, euclidean_m: float,
                     rules: EpisodeRules = EpisodeRules()) -> float:
    """Probability that Habitat's "too easy" rejection keeps an episode (1 above the
    ratio threshold)."""
    if euclidean_m <= 0:
        return 1.0
    r = geodesic_m / euclidean_m
    if r >= rules.ratio_threshold:
        return 1.0
    return float(min(1.0, rules.ratio_scale * (r - rules.ratio_offset) ** 2))


VisibleFn = Callable[[str, Pose2D], bool]


def sample_objectnav_episodes(scene: Scene, n: int, rng: np.random.Generator,
                              rules: EpisodeRules = EpisodeRules(),
                              categories: Optional[Sequence[str]] = None,
                              visible: Optional[VisibleFn] = None,
                              agent_cfg: AgentConfig = AgentConfig(),
                              gt: Optional[GroundTruthMap] = None) -> List[Episode]:
    """``n`` episodes under the Habitat rules (``EpisodeRules``).

    A target category is drawn uniformly among ``categories`` (default: all) present in
    the house; a start uniformly among collision-free navigable cells in the geodesic
    range; the ratio rejection and (with ``visible(target, pose)``) the not-in-view rule
    are applied; rejected draws are redrawn (target and start). Ids are ``f'{seed}-{k}'``.
    """
    if n < 0:
        raise ValueError(f'n must be >= 0, got {n}')
    names = tuple(categories) if categories is not None else \
        get_category_set(scene.category_set).names
    gt = gt if gt is not None else full_semantic_map(scene)
    distances = TargetDistances(gt, agent_cfg)
    starts = start_cells(scene, gt, agent_cfg)
    rows, cols = np.nonzero(starts)
    candidates = sorted(name for name in names if distances.present(name))
    seed = -1 if scene.seed is None else int(scene.seed)
    res = gt.geometry.resolution_m
    usable: Dict[str, tuple] = {}
    episodes: List[Episode] = []
    tries = 0
    budget = max(1, n) * rules.max_tries_per_episode
    while len(episodes) < n and candidates and tries < budget:
        tries += 1
        target = candidates[int(rng.integers(len(candidates)))]
        if target not in usable:
            region = distances.success_region(target)
            d = distances.field(target)[starts]
            from scipy import ndimage
            edt, idx = ndimage.distance_transform_edt(~region, return_indices=True)
            e = edt[starts] * res
            ok = np.isfinite(d) & (d >= rules.min_geodesic_m) & (d <= rules.max_geodesic_m)
            if rules.max_target_offset_m is not None:
                near_r, near_c = idx[0][starts], idx[1][starts]
                lim = rules.max_target_offset_m / res
                ok &= (np.abs(near_r - rows) <= lim) & (np.abs(near_c - cols) <= lim)
            ok = np.flatnonzero(ok)
            if len(ok) == 0:
                logger.info('scene %s: target %r has no start in [%.1f, %.1f] m; skipped',
                            scene.name or scene.seed, target, rules.min_geodesic_m,
                            rules.max_geodesic_m)
                candidates.remove(target)
                continue
            usable[target] = (ok, d, e)
        ok, d, e = usable[target]
        pick = int(ok[int(rng.integers(len(ok)))])
        if rng.random() >= keep_probability(float(d[pick]), float(e[pick]), rules):
            continue
        x, y = gt.geometry.cell_to_world(rows[pick], cols[pick])
        yaw = float(rng.uniform(-math.pi, math.pi))
        pose = Pose2D(float(x), float(y), yaw)
        after_turn = None
        if visible is not None:
            if rules.reject_visible_start and visible(target, pose):
                continue
            step = 2 * math.pi / max(1, rules.turn_headings)
            after_turn = any(visible(target, Pose2D(pose.x, pose.y, yaw + k * step))
                             for k in range(max(1, rules.turn_headings)))
        episodes.append(Episode(f'{seed}-{len(episodes)}', seed, pose, target,
                                float(d[pick]), float(e[pick]), after_turn))
    if n > 0 and len(episodes) < n:
        logger.warning('scene %s: %d of %d episodes under the rules',
                       scene.name or scene.seed, len(episodes), n)
    return episodes


class EpisodeFormatError(ValueError):
    """An episodes file that cannot be read (names the file and the bad entry)."""


def save_episodes(path, episodes: Sequence[Episode]) -> None:
    """Write ``episodes`` as JSON (atomically): ``{"episodes": [Episode.to_dict(), ...]}``."""
    from goal_core.atomic import atomic_write_json
    atomic_write_json(path, {'format': 'goal-episodes', 'version': 1,
                             'episodes': [e.to_dict() for e in episodes]})


def load_episodes(path) -> List[Episode]:
    """Read a file written by ``save_episodes``."""
    import json
    try:
        with open(path, 'r', encoding='utf-8') as f:
            doc = json.load(f)
    except (OSError, json.JSONDecodeError) as err:
        raise EpisodeFormatError(f'{path}: cannot read episodes: {err}') from None
    items = doc.get('episodes') if isinstance(doc, dict) else None
    if not isinstance(items, list):
        raise EpisodeFormatError(f'{path}: expected an object with an "episodes" list')
    out = []
    for k, item in enumerate(items):
        try:
            out.append(Episode.from_dict(item))
        except (KeyError, TypeError, ValueError) as err:
            raise EpisodeFormatError(f'{path}: episodes[{k}]: bad or missing field {err}') \
                from None
    return out


class TargetDistances:
    """Cached geodesic distance fields (metres) to each target's success region.

    Args:
        gt: the scene's ground-truth map.
        agent_cfg: ``success_distance_m`` sets the success region.
    """

    def __init__(self, gt: GroundTruthMap, agent_cfg: AgentConfig = AgentConfig()):
        self.gt = gt
        self.agent_cfg = agent_cfg
        self._fields: Dict[str, np.ndarray] = {}

    @property
    def geometry(self):
        return self.gt.geometry

    def present(self, target: str) -> bool:
        """Whether ``target`` has any cell in the map (raises on an unknown category)."""
        return bool(self.gt.semantic.category(target).any())

    def success_region(self, target: str) -> np.ndarray:
        """(H, W) bool navigable cells within the success distance of a ``target`` cell,
        measured through free space (so never through a wall into the next room)."""
        cells = self.gt.semantic.category(target) > 0.5
        if not cells.any():
            return np.zeros(cells.shape, bool)
        # Through free floor and furniture (a cushion on a sofa is reached across the
        # sofa), never through walls.
        passable = (self.gt.semantic.free > 0.5) | (self.gt.instances >= 0) | cells
        # Only cells within the success distance matter: work in the target's bounding box
        # grown by that distance (exact, and much cheaper than the whole map).
        res, reach = self.geometry.resolution_m, self.agent_cfg.success_distance_m
        pad = int(math.ceil(reach / res)) + 2
        rr, cc = np.nonzero(cells)
        win = (slice(max(rr.min() - pad, 0), rr.max() + pad + 1),
               slice(max(cc.min() - pad, 0), cc.max() + pad + 1))
        dist_m = _geodesic(passable[win], cells[win], res)
        out = np.zeros(cells.shape, bool)
        out[win] = self.gt.navigable[win] & (dist_m <= reach + 1e-9)
        return out

    def field(self, target: str) -> np.ndarray:
        """(H, W) float64 geodesic metres to the success region; inf where unreachable."""
        if target not in self._fields:
            self._fields[target] = _geodesic(self.gt.navigable, self.success_region(target),
                                             self.geometry.resolution_m)
        return self._fields[target]

    def distance(self, target: str, x_m: float, y_m: float) -> float:
        """Geodesic metres from world ``(x_m, y_m)`` to ``target``'s success region.

        A position on a cell without a finite distance (just off the navigable grid, as an
        agent hugging a wall may be) takes the best cell within ``SNAP_RADIUS_M`` plus the
        straight-line offset to that cell's square (so touching a success cell gives 0);
        ``inf`` if there is none (unreachable or absent target).
        """
        d = self.field(target)
        geo = self.geometry
        row, col = (int(v) for v in geo.world_to_cell(x_m, y_m))
        if geo.contains(row, col) and np.isfinite(d[row, col]):
            return float(d[row, col])
        k = int(math.ceil(SNAP_RADIUS_M / geo.resolution_m))
        r0, r1 = max(row - k, 0), min(row + k + 1, geo.height)
        c0, c1 = max(col - k, 0), min(col + k + 1, geo.width)
        if r0 >= r1 or c0 >= c1:
            return math.inf
        rows, cols = np.mgrid[r0:r1, c0:c1]
        cx, cy = geo.cell_to_world(rows, cols)
        half = geo.resolution_m / 2.0  # offset to the nearest point of each cell
        offset = np.hypot(np.maximum(np.abs(cx - x_m) - half, 0.0),
                          np.maximum(np.abs(cy - y_m) - half, 0.0))
        total = np.where(offset <= SNAP_RADIUS_M, d[r0:r1, c0:c1] + offset, np.inf)
        return float(total.min())


def _geodesic(traversible: np.ndarray, goal: np.ndarray, resolution_m: float) -> np.ndarray:
    """``geodesic_distance`` that also copes with a goal no traversible cell borders
    (scikit-fmm raises "no zero contour" there): 0 on the goal, inf elsewhere."""
    try:
        return geodesic_distance(traversible, goal, resolution_m)
    except ValueError as err:
        if 'zero contour' not in str(err):
            raise
        return np.where(goal, 0.0, np.inf)


def distance_to_target(scene_or_gtmap: Union[Scene, GroundTruthMap], target: str, xy,
                       agent_cfg: AgentConfig = AgentConfig()) -> float:
    """Geodesic metres from ``xy = (x, y)`` to the success region of ``target`` (0 inside
    it, inf if unreachable). For many queries build one ``TargetDistances`` instead."""
    gt = (full_semantic_map(scene_or_gtmap) if isinstance(scene_or_gtmap, Scene)
          else scene_or_gtmap)
    return TargetDistances(gt, agent_cfg).distance(target, float(xy[0]), float(xy[1]))


def sample_episodes(scene: Scene, n: int, rng: np.random.Generator,
                    categories: Optional[Sequence[str]] = None,
                    agent_cfg: AgentConfig = AgentConfig(),
                    gt: Optional[GroundTruthMap] = None, min_geodesic_m: float = 1.0,
                    max_geodesic_m: float = math.inf) -> List[Episode]:
    """``n`` episodes in ``scene``: a target category drawn uniformly among those present
    and reachable, a start drawn uniformly among navigable, collision-free cells with a
    geodesic distance to the target's success region in ``[min_geodesic_m,
    max_geodesic_m]``, and a uniform heading.

    Categories that are absent, or that no start cell can reach in range, are skipped with
    a log line; a house without any usable target gives an empty list (and a warning).
    Episode ids are ``f'{seed}-{k}'`` with ``seed = scene.seed`` (-1 when None).
    """
    if n < 0:
        raise ValueError(f'n must be >= 0, got {n}')
    names = tuple(categories) if categories is not None else \
        get_category_set(scene.category_set).names
    gt = gt if gt is not None else full_semantic_map(scene)
    distances = TargetDistances(gt, agent_cfg)
    starts = start_cells(scene, gt, agent_cfg)
    candidates = sorted(name for name in names if distances.present(name))
    rows, cols = np.nonzero(starts)
    seed = -1 if scene.seed is None else int(scene.seed)
    usable = {}
    episodes: List[Episode] = []
    # Rejection sampling: a target drawn uniformly; one with no start in range is dropped
    # (fields are computed only for targets that get drawn).
    while len(episodes) < n and candidates:
        target = candidates[int(rng.integers(len(candidates)))]
        if target not in usable:
            d = distances.field(target)[starts]
            ok = np.flatnonzero(np.isfinite(d) & (d >= min_geodesic_m) & (d <= max_geodesic_m))
            if len(ok) == 0:
                logger.info('scene %s: target %r present but unreachable in [%.1f, %.1f] m; '
                            'skipped', scene.name or scene.seed, target, min_geodesic_m,
                            max_geodesic_m)
                candidates.remove(target)
                continue
            usable[target] = (ok, d)
        ok, d = usable[target]
        pick = int(ok[int(rng.integers(len(ok)))])
        x, y = gt.geometry.cell_to_world(rows[pick], cols[pick])
        yaw = float(rng.uniform(-math.pi, math.pi))
        episodes.append(Episode(f'{seed}-{len(episodes)}', seed,
                                Pose2D(float(x), float(y), yaw), target, float(d[pick])))
    if n > 0 and not episodes:
        logger.warning('scene %s: no reachable target category; no episodes',
                       scene.name or scene.seed)
    return episodes


def start_cells(scene: Scene, gt: GroundTruthMap,
                agent_cfg: AgentConfig = AgentConfig()) -> np.ndarray:
    """(H, W) bool navigable cells whose centre is also collision-free for ``WorldSim``."""
    nav = gt.navigable.copy()
    rows, cols = np.nonzero(nav)
    if len(rows) == 0:
        return nav
    x, y = gt.geometry.cell_to_world(rows, cols)
    collider = FootprintCollider(blocking_boxes(scene), agent_cfg.radius_m)
    blocked = ~collider.free_mask(np.stack([x, y], axis=1))
    nav[rows[blocked], cols[blocked]] = False
    return nav
