"""Habitat-like discrete agent motion in a scene, with collisions, plus the agent's camera.

The agent is a disc of ``AgentConfig.radius_m`` (0.18 m) on the floor. Actions
(``goal_core.embodiment.ACTIONS``, also accepted as their index 0..3 as in Habitat):

* ``move_forward``: ``forward_step_m`` (0.25 m) along the heading. The move is traced in
  1 cm sub-steps against the footprints of every solid box (walls and the objects that
  the ground-truth map counts as obstacles, ``blocking_boxes``); at the first sub-step
  where the disc would overlap a footprint the agent stops at the last collision-free
  point and the step reports ``collided=True``. With ``allow_sliding=True`` the rest of
  the move is then tried along x and along y separately (sliding along axis-aligned
  walls, like Habitat's sliding).
* ``turn_left`` / ``turn_right``: +-``turn_angle_deg`` (30 deg) about +z, never blocked.
* ``stop``: no motion; marks the state as stopped.

An agent that starts overlapping a solid (e.g. a hand-written start) may move as long as
the move does not make the overlap worse, so it can always back out. Note that the
ground-truth ``navigable`` grid is rasterised at cell centres, so its cells next to walls
may overlap a wall by up to half a cell (2.5-3.5 cm) for the exact disc test used here;
episode starts are therefore drawn from cells that are also free for this test.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import List, Optional, Union

import numpy as np

from goal_core.embodiment import ACTIONS, AgentConfig, CameraConfig
from goal_core.geometry import Pose2D, camera_pose_from_base, wrap_angle
from goal_core.world.config import MapConfig
from goal_core.world.scene import Box, Scene

logger = logging.getLogger(__name__)

SUBSTEP_M = 0.01


class UnknownActionError(ValueError):
    """An action that is not one of ``ACTIONS`` (or its index)."""


@dataclass(frozen=True)
class AgentState:
    """Where the agent is and what it has done since ``reset``.

    Attributes:
        pose: planar pose (metres, radians).
        steps: actions taken.
        path_length_m: accumulated distance actually travelled (odometry-like).
        collisions: number of steps that collided.
        stopped: whether ``stop`` was called.
    """

    pose: Pose2D
    steps: int = 0
    path_length_m: float = 0.0
    collisions: int = 0
    stopped: bool = False


@dataclass(frozen=True)
class StepResult:
    """Outcome of one action.

    Attributes:
        pose: pose after the action.
        collided: the move was (partly) blocked.
        action: the action name.
        moved_m: distance travelled in this step.
        state: the full agent state after the action.
    """

    pose: Pose2D
    collided: bool
    action: str
    moved_m: float
    state: AgentState


class FootprintCollider:
    """Disc-versus-yawed-rectangle collision tests against the solid boxes of a scene."""

    def __init__(self, boxes: List[Box], radius_m: float):
        self.radius_m = float(radius_m)
        n = len(boxes)
        self.centers = np.array([b.center[:2] for b in boxes], np.float64).reshape(n, 2)
        self.half = np.array([(b.size[0] / 2.0, b.size[1] / 2.0) for b in boxes],
                             np.float64).reshape(n, 2)
        yaw = np.array([b.yaw for b in boxes], np.float64)
        self.cos, self.sin = np.cos(yaw), np.sin(yaw)
        ac, as_ = np.abs(self.cos), np.abs(self.sin)
        ext = np.stack([ac * self.half[:, 0] + as_ * self.half[:, 1],
                        as_ * self.half[:, 0] + ac * self.half[:, 1]], axis=1)
        self.aabb_lo = self.centers - ext - self.radius_m  # footprints grown by the radius
        self.aabb_hi = self.centers + ext + self.radius_m

    def clearance(self, xy: np.ndarray, boxes: Optional[np.ndarray] = None) -> np.ndarray:
        """(N,) metres between the disc's rim at each of (N, 2) centres ``xy`` and the
        nearest footprint (negative = overlap); +inf without boxes. ``boxes`` restricts the
        test to those box indices."""
        xy = np.atleast_2d(np.asarray(xy, np.float64))
        sel = slice(None) if boxes is None else boxes
        centers, half = self.centers[sel], self.half[sel]
        if len(centers) == 0:
            return np.full(len(xy), np.inf)
        cos, sin = self.cos[sel], self.sin[sel]
        d = xy[:, None, :] - centers[None]
        lx = cos * d[..., 0] + sin * d[..., 1]
        ly = -sin * d[..., 0] + cos * d[..., 1]
        ex = np.abs(lx) - half[:, 0]
        ey = np.abs(ly) - half[:, 1]
        outside = np.hypot(np.maximum(ex, 0.0), np.maximum(ey, 0.0))
        inside = np.minimum(np.maximum(ex, ey), 0.0)
        return (outside + inside).min(axis=1) - self.radius_m

    def is_free(self, x: float, y: float) -> bool:
        return bool(self.clearance(np.array([[x, y]]))[0] >= 0.0)

    def free_mask(self, xy: np.ndarray, tile_m: float = 1.0) -> np.ndarray:
        """(N,) bool ``clearance >= 0`` for many points, testing each ``tile_m`` square of
        points only against the footprints (grown by the radius) that reach into it."""
        xy = np.atleast_2d(np.asarray(xy, np.float64))
        out = np.ones(len(xy), bool)
        if len(xy) == 0 or len(self.centers) == 0:
            return out
        tiles = np.floor(xy / tile_m).astype(np.int64)
        keys, inverse = np.unique(tiles, axis=0, return_inverse=True)
        order = np.argsort(inverse.reshape(-1), kind='stable')
        bounds = np.searchsorted(inverse.reshape(-1)[order], np.arange(len(keys) + 1))
        for k, key in enumerate(keys):
            lo, hi = key * tile_m, (key + 1) * tile_m
            near = np.flatnonzero(np.all(self.aabb_lo <= hi, axis=1)
                                  & np.all(self.aabb_hi >= lo, axis=1))
            if len(near):
                idx = order[bounds[k]:bounds[k + 1]]
                out[idx] = self.clearance(xy[idx], near) >= 0.0
        return out


class GridCollider:
    """Position test against a navigable grid (the analogue of Habitat's navmesh): a point
    is free iff its cell is navigable. ``clearance`` is minus the distance (metres) from
    the point's cell to the nearest navigable cell (0 on navigable cells), so the same
    "never make an overlap worse" rule applies as for ``FootprintCollider``."""

    def __init__(self, navigable: np.ndarray, geometry):
        from scipy import ndimage
        self.geometry = geometry
        self.navigable = np.asarray(navigable, bool)
        if self.navigable.any():
            self.penetration_m = (ndimage.distance_transform_edt(~self.navigable)
                                  * geometry.resolution_m)
        else:
            self.penetration_m = np.full(self.navigable.shape, 1e3)

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        xy = np.atleast_2d(np.asarray(xy, np.float64))
        r, c = self.geometry.world_to_cell(xy[:, 0], xy[:, 1])
        inside = self.geometry.contains(r, c)
        out = np.full(len(xy), -1e3)
        out[inside] = -self.penetration_m[r[inside], c[inside]]
        return out

    def is_free(self, x: float, y: float) -> bool:
        return bool(self.clearance(np.array([[x, y]]))[0] >= 0.0)

    def free_mask(self, xy: np.ndarray, tile_m: float = 1.0) -> np.ndarray:
        return self.clearance(xy) >= 0.0


def blocking_boxes(scene: Scene, map_cfg: MapConfig = MapConfig()) -> List[Box]:
    """Walls and every object that the ground-truth map counts as an obstacle (bottom
    below ``map_cfg.obstacle_max_bottom_m``, category not in ``non_obstacle_categories``),
    so that the simulator and ``full_semantic_map(...).navigable`` agree."""
    out = scene.wall_boxes()
    for b in scene.object_boxes():
        if (b.center[2] - b.size[2] / 2.0 < map_cfg.obstacle_max_bottom_m
                and b.label not in map_cfg.non_obstacle_categories):
            out.append(b)
    return out


class WorldSim:
    """A scene with one discrete-action agent and its RGB-D camera.

    Args:
        scene: the house.
        agent_cfg: radius, step size and turn angle.
        camera_cfg: the mounted camera (``observe``/``camera_pose``).
        allow_sliding: slide along walls on a blocked forward move (default off).
        map_cfg: which objects block (the same rule as the ground-truth map's obstacles:
            bottom below 1.5 m and not a wall picture).
        render_config: appearance of ``observe`` frames (``render.RenderConfig``).
        collision: ``'footprint'`` (default): the exact disc test against the solid boxes;
            ``'navigable'``: the agent's centre must stay on ``gt.navigable`` cells (the
            ground-truth map's free space eroded by the radius), which makes the
            simulator agree exactly with the map that episodes and oracle planners use.
        gt: the scene's ground-truth map for ``collision='navigable'`` (computed when
            omitted).
    """

    COLLISION_MODES = ('footprint', 'navigable')

    def __init__(self, scene: Scene, agent_cfg: AgentConfig = AgentConfig(),
                 camera_cfg: CameraConfig = CameraConfig(), allow_sliding: bool = False,
                 map_cfg: MapConfig = MapConfig(), render_config=None,
                 collision: str = 'footprint', gt=None):
        self.scene = scene
        self.agent_cfg = agent_cfg
        self.camera_cfg = camera_cfg
        self.allow_sliding = allow_sliding
        if collision == 'footprint':
            self.collider = FootprintCollider(blocking_boxes(scene, map_cfg),
                                              agent_cfg.radius_m)
        elif collision == 'navigable':
            if gt is None:
                from goal_core.world.maps import full_semantic_map
                gt = full_semantic_map(scene, map_cfg)
            self.collider = GridCollider(gt.navigable, gt.geometry)
        else:
            raise ValueError(f'unknown collision mode {collision!r}; '
                             f'known: {", ".join(self.COLLISION_MODES)}')
        self._render_config = render_config
        self._renderer = None
        self._state: Optional[AgentState] = None

    @property
    def state(self) -> AgentState:
        if self._state is None:
            raise RuntimeError('WorldSim.reset(pose) must be called before use')
        return self._state

    @property
    def pose(self) -> Pose2D:
        return self.state.pose

    @property
    def renderer(self):
        """The scene's ``Renderer`` (built on first use; imports Open3D)."""
        if self._renderer is None:
            from goal_core.world.render import RenderConfig, Renderer
            self._renderer = Renderer(self.scene, self.camera_cfg,
                                      self._render_config or RenderConfig())
        return self._renderer

    def reset(self, pose: Pose2D) -> AgentState:
        """Place the agent at ``pose`` and clear its counters."""
        pose = Pose2D(float(pose.x), float(pose.y), wrap_angle(float(pose.yaw)))
        if not self.collider.is_free(pose.x, pose.y):
            logger.warning('reset pose (%.2f, %.2f) overlaps a solid; the agent can only '
                           'move out of it', pose.x, pose.y)
        self._state = AgentState(pose)
        return self._state

    def step(self, action: Union[str, int]) -> StepResult:
        """Apply one discrete action."""
        name = _action_name(action)
        state = self.state
        pose, collided = state.pose, False
        if name == 'move_forward':
            pose, collided = self._move(pose, self.agent_cfg.forward_step_m)
        elif name in ('turn_left', 'turn_right'):
            sign = 1.0 if name == 'turn_left' else -1.0
            turn = sign * math.radians(self.agent_cfg.turn_angle_deg)
            pose = Pose2D(pose.x, pose.y, wrap_angle(pose.yaw + turn))
        moved = math.hypot(pose.x - state.pose.x, pose.y - state.pose.y)
        self._state = replace(state, pose=pose, steps=state.steps + 1,
                              path_length_m=state.path_length_m + moved,
                              collisions=state.collisions + int(collided),
                              stopped=state.stopped or name == 'stop')
        return StepResult(pose, collided, name, moved, self._state)

    def camera_pose(self) -> np.ndarray:
        """4x4 ``T_map_optical`` of the agent's camera now."""
        return camera_pose_from_base(self.pose, self.camera_cfg.height_m,
                                     math.radians(self.camera_cfg.tilt_deg))

    def observe(self, with_rgb: bool = True):
        """``RenderedFrame`` from the agent's camera now (see ``Renderer.render``)."""
        return self.renderer.render(self.camera_pose(), with_rgb)

    def _move(self, pose: Pose2D, distance_m: float):
        """Trace a straight move of ``distance_m`` along the heading; (end pose, collided)."""
        d = np.array([math.cos(pose.yaw), math.sin(pose.yaw)]) * distance_m
        start = np.array([pose.x, pose.y])
        end, blocked = self._trace(start, d)
        if blocked and self.allow_sliding:
            rest = start + d - end
            for axis in np.argsort(-np.abs(rest)):
                delta = np.zeros(2)
                delta[axis] = rest[axis]
                end, _ = self._trace(end, delta)
        return Pose2D(float(end[0]), float(end[1]), pose.yaw), blocked

    def _trace(self, start: np.ndarray, delta: np.ndarray):
        """Last free point along ``start + s * delta``, s in [0, 1]; (point, blocked)."""
        length = float(np.hypot(*delta))
        if length <= 0.0:
            return start, False
        n = max(1, int(math.ceil(length / SUBSTEP_M)))
        s = np.arange(n + 1) / n
        points = start[None] + s[:, None] * delta[None]
        clear = self.collider.clearance(points)
        # A sub-step is bad if it overlaps and the overlap got worse than the step before.
        bad = (clear[1:] < 0.0) & (clear[1:] < clear[:-1] - 1e-9)
        if not bad.any():
            return points[-1], False
        return points[int(np.argmax(bad))], True


def _action_name(action: Union[str, int]) -> str:
    if isinstance(action, (int, np.integer)) and not isinstance(action, bool):
        if 0 <= int(action) < len(ACTIONS):
            return ACTIONS[int(action)]
    elif action in ACTIONS:
        return action
    raise UnknownActionError(f'unknown action {action!r}; known: {", ".join(ACTIONS)} '
                             f'(or their index 0..{len(ACTIONS) - 1})')
