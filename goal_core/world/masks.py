"""Partial-map simulation: what an agent walking a shortest path would have seen.

``sample_path`` picks two random navigable cells of the largest navigable component and
descends the FMM geodesic field from one to the other (PONI's recipe). Two masks follow:

* ``square_path_mask``: PONI's union of 3 x 3 m axis-aligned squares centred on the
  waypoints (every ``waypoint_spacing_cells`` cells along the path); no occlusion.
* ``egocentric_path_mask``: the union of 2-D visibility fans of the agent camera
  (``hfov_deg``, ``view_range_m``) at every waypoint, heading along the path, cast on the
  grid and stopped by occluders (walls and obstacles taller than the camera,
  ``occluder_min_top_m``; the hit cell itself is seen).

A partial map is ``full & mask`` on every channel (``apply_mask``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from goal_core.planning.fmm import geodesic_distance
from goal_core.world.config import MaskConfig
from goal_core.world.maps import GroundTruthMap

_NEIGHBOURS = np.array([(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)])


class PathSamplingError(RuntimeError):
    """The map has no navigable region to walk in."""


@dataclass(frozen=True)
class PathSample:
    """A shortest path on the grid.

    Attributes:
        cells: (N, 2) int (row, col) of every path cell, start first.
        waypoints: (M, 2) int (row, col), every ``waypoint_spacing_cells``-th cell plus the goal.
        headings_rad: (M,) world yaw from each waypoint to the next (last repeats).
        length_m: geodesic length from start to goal.
    """

    cells: np.ndarray
    waypoints: np.ndarray
    headings_rad: np.ndarray
    length_m: float


def sample_path(navigable: np.ndarray, rng: np.random.Generator, cfg: MaskConfig = None,
                resolution_m: float = 0.05) -> PathSample:
    """A geodesic shortest path between two random cells of the largest navigable component."""
    cfg = cfg or MaskConfig()
    labels, n = ndimage.label(navigable, structure=np.ones((3, 3), bool))
    if n == 0:
        raise PathSamplingError('no navigable cell in the map')
    sizes = np.bincount(labels.ravel())[1:]
    region = labels == (1 + int(np.argmax(sizes)))
    cells = np.argwhere(region)
    best = None
    for _ in range(cfg.max_tries):
        start = tuple(cells[rng.integers(len(cells))])
        goal_mask = np.zeros_like(region)
        goal_mask[start] = True
        dist = geodesic_distance(region, goal_mask, resolution_m)
        reach = np.isfinite(dist)
        far = np.argwhere(reach & (dist >= cfg.min_path_m))
        if len(far):
            end = tuple(far[rng.integers(len(far))])
            best = (dist, end)
            break
        end = np.unravel_index(np.argmax(np.where(reach, dist, -1)), dist.shape)
        if best is None or dist[end] > best[0][best[1]]:
            best = (dist, end)
    dist, end = best
    path = _descend(dist, end)[::-1]          # walked from ``end`` down to the start: reverse
    return _with_waypoints(path, float(dist[end]), cfg.waypoint_spacing_cells)


def _descend(dist: np.ndarray, cell) -> np.ndarray:
    """Steepest descent over 8-neighbours of a distance field until it reaches 0."""
    h, w = dist.shape
    r, c = int(cell[0]), int(cell[1])
    out = [(r, c)]
    for _ in range(h * w):
        if dist[r, c] <= 0:
            break
        nb = _NEIGHBOURS + (r, c)
        ok = (nb[:, 0] >= 0) & (nb[:, 0] < h) & (nb[:, 1] >= 0) & (nb[:, 1] < w)
        nb = nb[ok]
        d = dist[nb[:, 0], nb[:, 1]]
        k = int(np.argmin(d))
        if not d[k] < dist[r, c]:
            break
        r, c = int(nb[k, 0]), int(nb[k, 1])
        out.append((r, c))
    return np.array(out, dtype=np.int64)


def _with_waypoints(path: np.ndarray, length_m: float, spacing: int) -> PathSample:
    idx = list(range(0, len(path), max(1, spacing)))
    if idx[-1] != len(path) - 1:
        idx.append(len(path) - 1)
    wp = path[idx]
    headings = np.zeros(len(wp))
    if len(wp) > 1:
        d = np.diff(wp, axis=0).astype(np.float64)
        headings[:-1] = np.arctan2(d[:, 0], d[:, 1])   # rows are +y, cols are +x
        headings[-1] = headings[-2]
    return PathSample(path, wp, headings, length_m)


def square_path_mask(shape, path: PathSample, cfg: MaskConfig = None,
                     resolution_m: float = 0.05) -> np.ndarray:
    """(H, W) bool union of ``square_side_m`` squares on the waypoints (PONI slicing)."""
    cfg = cfg or MaskConfig()
    half = int(cfg.square_side_m / resolution_m / 2)
    mask = np.zeros(shape, dtype=bool)
    for r, c in path.waypoints:
        mask[max(r - half, 0):max(r + half, 0), max(c - half, 0):max(c + half, 0)] = True
    return mask


def egocentric_path_mask(occluders: np.ndarray, path: PathSample, cfg: MaskConfig = None,
                         resolution_m: float = 0.05) -> np.ndarray:
    """(H, W) bool union of occluded camera fans along ``path``.

    ``occluders``: (H, W) bool cells that stop a ray (they are seen themselves).
    """
    cfg = cfg or MaskConfig()
    h, w = occluders.shape
    half = math.radians(cfg.hfov_deg) / 2.0
    n_rays = int(math.ceil(cfg.hfov_deg / cfg.ray_spacing_deg)) + 1
    offsets = np.linspace(-half, half, n_rays)
    steps = np.arange(0.0, cfg.view_range_m / resolution_m, cfg.ray_step_cells)
    mask = np.zeros((h, w), dtype=bool)
    for (r0, c0), yaw in zip(path.waypoints, path.headings_rad):
        ang = yaw + offsets
        rr = np.floor(r0 + 0.5 + np.sin(ang)[:, None] * steps[None, :]).astype(np.int64)
        cc = np.floor(c0 + 0.5 + np.cos(ang)[:, None] * steps[None, :]).astype(np.int64)
        inside = (rr >= 0) & (rr < h) & (cc >= 0) & (cc < w)
        blocked = ~inside
        blocked[inside] = occluders[rr[inside], cc[inside]]
        seen = (np.cumsum(blocked, axis=1) - blocked) == 0
        seen &= inside
        mask[rr[seen], cc[seen]] = True
    return mask


def occluders_of(gt: GroundTruthMap, cfg: MaskConfig = None) -> np.ndarray:
    """(H, W) bool: obstacle cells whose top reaches ``occluder_min_top_m``."""
    cfg = cfg or MaskConfig()
    return (gt.semantic.obstacle > 0.5) & (gt.heights_m >= cfg.occluder_min_top_m)


def path_mask(gt: GroundTruthMap, kind: str, rng: np.random.Generator,
              cfg: MaskConfig = None) -> np.ndarray:
    """A fresh random path and its ``kind`` mask (``'square'`` or ``'egocentric'``)."""
    cfg = cfg or MaskConfig()
    res = gt.geometry.resolution_m
    path = sample_path(gt.navigable, rng, cfg, res)
    if kind == 'square':
        return square_path_mask(gt.geometry.shape, path, cfg, res)
    if kind == 'egocentric':
        return egocentric_path_mask(occluders_of(gt, cfg), path, cfg, res)
    raise ValueError(f"unknown mask kind {kind!r}; known: 'square', 'egocentric'")


def apply_mask(full: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Partial map: ``full`` (C, H, W) with every channel zeroed outside ``mask`` (H, W)."""
    return np.logical_and(full, mask[None]) if full.dtype == bool else full * mask[None]
