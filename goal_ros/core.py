"""The one place where the nodes call ``goal_core``: small adapters with clear fallbacks.

Nodes stay thin: each node calls one or two functions here, and every function here is a
few lines over the core API. Where a shipped model is missing, the adapter returns a
documented fallback plus a message that the node logs once.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

logger = logging.getLogger(__name__)


@dataclass
class Loaded:
    """A loaded component and what the node should tell the user about it."""

    component: Any
    description: str
    fallback: bool = False


# ------------------------------------------------------------------ perception

def make_mapper(cfg):
    from goal_core.perception.pointcloud import PointCloudMapper
    return PointCloudMapper(cfg)


class GeometryOnlySegmenter:
    """Fallback when no segmentation model is available: every point unlabelled, so the
    map has free space and obstacles but no object categories."""

    def segment(self, points: np.ndarray, colors: np.ndarray):
        from types import SimpleNamespace
        n = len(points)
        return SimpleNamespace(labels=np.full(n, -1, np.int64), confidence=np.zeros(n, np.float32))


def load_segmenter(model_path: str = '') -> Loaded:
    try:
        from goal_core.perception.segmenter import Segmenter
    except ImportError as exc:
        return Loaded(GeometryOnlySegmenter(), f'segmentation code unavailable ({exc}); '
                      'mapping free space and obstacles only', True)
    try:
        seg = Segmenter.from_checkpoint(model_path or None)
    except Exception as exc:  # noqa: BLE001 -- any load failure falls back
        return Loaded(GeometryOnlySegmenter(), f'segmentation model missing or unreadable '
                      f'({exc}); mapping free space and obstacles only', True)
    return Loaded(seg, f'segmentation model {model_path or "(shipped default)"}')


def xy_extent(points):
    """((2,) min, (2,) max) of the finite points' x, y, or ``None`` (``projection.xy_extent``)."""
    from goal_core.perception.projection import xy_extent as core_extent
    return core_extent(points)


def map_geometry_for(points: np.ndarray, previous, margin_m: float, min_size_m: float):
    from goal_core.perception.projection import map_geometry_for as core_geometry
    return core_geometry(points, previous, margin_m=margin_m, min_size_m=min_size_m)


def geometry_for_extent(extent, previous, margin_m: float, min_size_m: float):
    """``map_geometry_for`` from a known xy extent (``projection.geometry_for_extent``)."""
    from goal_core.perception.projection import geometry_for_extent as core_geometry
    return core_geometry(extent, previous, margin_m=margin_m, min_size_m=min_size_m)


def project(points, labels, confidence, geometry, cfg, categories):
    """Labelled map-frame points -> ``ProjectedMap`` (``.semantic`` SemanticMap)."""
    from goal_core.perception.projection import project_to_map
    return project_to_map(points, labels, confidence, geometry, cfg, categories)


def live_projection(cfg, categories, occupancy_codes=None, dense_categories=True):
    """A map kept up to date as cloud rows change (``LiveProjection``: O(rows changed));
    ``occupancy_codes`` (unknown, free, obstacle): its ``occupancy`` grid too."""
    from goal_core.perception.projection import LiveProjection
    return LiveProjection(cfg, categories, occupancy_codes, dense_categories)


def row_segmenter(segmenter, cfg):
    """Bounded-cost labels for the rows of a cloud store (``RowSegmenter``)."""
    from goal_core.perception.incremental import RowSegmenter
    return RowSegmenter(segmenter, cfg)


def live_detections(categories, cfg):
    """``LiveDetections``: the (category, cell) pairs of the map's grid that pass the detection
    rule (``goal_core.agent.detection.detect_voxel_cells``) on the labelled voxel cloud,
    kept up to date in O(rows changed); its ``sync`` takes the cloud's segmentation label
    ids."""
    from functools import partial

    from goal_core.agent.detection import LiveDetections
    from goal_core.perception.projection import category_index
    return LiveDetections(len(categories), cfg,
                          category_of=partial(category_index, categories=categories))


def confirm_objects(semantic, detections):
    """``semantic`` (in place) keeping only the object cells in ``detections``."""
    from goal_core.agent.detection import confirm_objects as core_confirm
    return core_confirm(semantic, detections)


def confirmed_cells(semantic, detections):
    """(flat (M,) indices into the category stack, (M,) values) of the object cells
    ``confirm_objects`` keeps, without a copy of the map (``semantic``: a map or a
    ``LiveProjection``)."""
    from goal_core.agent.detection import confirmed_cells as core_cells
    return core_cells(semantic, detections)


# ------------------------------------------------------------------ imagination

def load_imaginer(model_path: str = '', prior_only: bool = False) -> Loaded:
    """The flow model, else the prior-only baseline, else ``None`` (imagine fails cleanly)."""
    errors = []
    if not prior_only:
        try:
            from goal_core.imagination.imagine import Imaginer
            return Loaded(Imaginer.from_checkpoint(model_path or None),
                          f'flow model {model_path or "(shipped default)"}')
        except Exception as exc:  # noqa: BLE001 -- any load failure falls back
            errors.append(f'flow model unavailable ({exc})')
    try:
        from goal_core.imagination.imagine import PriorOnlyImaginer
        return Loaded(PriorOnlyImaginer(), '; '.join(errors + ['using the prior-only imaginer']),
                      bool(errors))
    except Exception as exc:  # noqa: BLE001
        errors.append(f'prior-only imaginer unavailable ({exc})')
    return Loaded(None, '; '.join(errors) + '; imagine calls will return empty maps', True)


def imagine(imaginer, partial, target: str, n_steps: int, n_samples: int):
    """``ImaginationResult`` for ``target`` on ``partial`` (n_steps / n_samples 0 = the model's)."""
    return imaginer.imagine(partial, target, n_steps=n_steps or None, n_samples=n_samples or None)


# ------------------------------------------------------------------ planning

def goal_update_rule(cfg):
    from goal_core.agent.goal_rule import GoalUpdateRule
    return GoalUpdateRule(cfg)


def traversible(occupied, known, cfg, agent_cell, resolution_m, collision_mask=None,
                dilation=None):
    from goal_core.planning.traversible import traversible_from_occupancy
    return traversible_from_occupancy(occupied, known, cfg, collision_mask=collision_mask,
                                      agent_cell=agent_cell, resolution_m=resolution_m,
                                      dilation=dilation)


def dilation_cache():
    """``DilationCache``: the obstacle dilation of successive maps, recomputed where they
    changed."""
    from goal_core.planning.traversible import DilationCache
    return DilationCache()


def wall_mask(semantic, cfg) -> np.ndarray:
    """(H, W) bool obstacle cells of a semantic map that belong to no object category."""
    from goal_core.planning.traversible import wall_mask as core_wall_mask
    return core_wall_mask(semantic, cfg)


def walls_from(obstacle, objects_max, cfg) -> np.ndarray:
    """``wall_mask`` from the (H, W) obstacle channel and the objects' (H, W) maximum."""
    from goal_core.planning.traversible import walls_from as core_walls_from
    return core_walls_from(obstacle, objects_max, cfg)


def plan_step(trav, goal_mask, pose, geometry, cfg, goal_is_target, focus, walls):
    """``PlanResult``; a degenerate field (scikit-fmm finds no goal boundary) plans again
    without the FMM crop, then turns in place. ``walls``: (H, W) bool cells goal regions
    do not grow across (obstacles that are not objects; None: no such limit)."""
    return plan_step_field(trav, goal_mask, pose, geometry, cfg, goal_is_target, focus,
                           walls).result


def plan_step_field(trav, goal_mask, pose, geometry, cfg, goal_is_target, focus, walls,
                    memo=None, banded: bool = False, band_hint_m: float = 0.0):
    """``plan_step`` that also returns the distance field it descended (``FieldPlan``);
    ``memo`` (``FieldMemo``) reuses the FMM of identical inputs; ``banded``: the field is
    exact below the agent's distance only (the same step: ``banded_distance_field``)."""
    from goal_core.planning.planner import plan_step_field as core_plan_step_field
    try:
        return core_plan_step_field(trav, goal_mask, pose, geometry, cfg,
                                    goal_is_target=goal_is_target, focus=focus, walls=walls,
                                    memo=memo, banded=banded, band_hint_m=band_hint_m)
    except ValueError as exc:
        logger.warning('plan_step failed (%s); planning without the crop', exc)
    try:
        return core_plan_step_field(trav, goal_mask, pose, geometry, cfg,
                                    goal_is_target=goal_is_target, focus=None, walls=walls,
                                    memo=memo, banded=banded, band_hint_m=band_hint_m)
    except ValueError:
        from goal_core.planning.actions import VelocityCommand
        from goal_core.planning.local import ShortTermGoal
        from goal_core.planning.planner import FieldPlan, PlanResult
        cell = geometry.world_to_cell(pose.x, pose.y)
        stg = ShortTermGoal((int(cell[0]), int(cell[1])), np.inf, False, np.zeros((1, 2), int))
        return FieldPlan(PlanResult('turn_left', VelocityCommand(0.0, cfg.max_angular_rps), stg,
                                    np.inf, False, False), np.full(geometry.shape, np.inf))


def target_within(semantic, target: str, xy_m, radius_m: float, threshold: float) -> bool:
    """A ``target`` cell of ``semantic`` within ``radius_m`` of ``xy_m`` (the stop re-check)."""
    from goal_core.agent.detection import target_within as core_target_within
    return core_target_within(semantic, target, xy_m, radius_m, threshold)


def without_stop(result, cfg):
    """``result`` with its stop replaced by a turn in place (look around instead)."""
    from dataclasses import replace
    from goal_core.planning.actions import VelocityCommand
    return replace(result, action='turn_left', stop=False,
                   velocity=VelocityCommand(0.0, cfg.max_angular_rps))


def changed_voxels(mapper) -> np.ndarray:
    """(M,) indices into ``mapper.cloud()`` of the voxels the last integrated frame added or
    updated (the content of an incremental cloud message)."""
    v = mapper.voxels
    return np.flatnonzero(v.last_seen[:v.n] == mapper.frame_index - 1)


def cloud_labels(mapper, rows: Optional[np.ndarray] = None) -> Optional[np.ndarray]:
    """(N,) majority label per voxel of ``mapper.cloud()`` (-1 none), or None without labels;
    with ``rows``, those voxels only (``cloud_labels(mapper)[rows]``)."""
    hist = getattr(mapper.voxels, 'label_hist', None)
    if hist is None:
        return None
    h = hist[:mapper.voxels.n]
    if rows is not None:
        h = h[rows]
    return np.where(h.sum(axis=1) > 0, h.argmax(axis=1), -1).astype(np.int64)


def cloud_rows(mapper, rows: np.ndarray):
    """``(points, colors)`` of the voxels ``rows`` of ``mapper.cloud()``, without building the
    whole cloud (a per-frame update costs what the frame changed, not the map's size)."""
    v = mapper.voxels
    rows = np.asarray(rows, np.int64)
    if rows.size and (rows.min() < 0 or rows.max() >= v.n):
        raise IndexError(f'voxel rows outside 0..{v.n - 1}')
    return (v.xyz[rows],
            np.clip(np.rint(v.rgb[rows]), 0, 255).astype(np.uint8))


def frontier_goal(free, known, min_cluster_cells: int):
    from goal_core.planning.frontier import frontier_mask
    return frontier_mask(free, known, min_cluster_cells)


def geodesic_distance(trav, goal_mask, resolution_m):
    from goal_core.planning.fmm import geodesic_distance as core_geodesic
    return core_geodesic(trav, goal_mask, resolution_m)
