"""Exploratory agent trajectories through a scene (for segmentation training data).

``random_trajectory`` drives a ``WorldSim`` agent with the discrete actions from room to
room: it picks a random navigable goal (in another room with probability
``other_room_prob``), follows the geodesic distance field to it greedily (turn toward the
best of the 12 headings reachable by 30-degree turns, then step forward), looks around
with a full turn at some goals, and re-plans when it gets stuck. Every pose comes from the
simulator, so the trajectory never passes through walls or objects.
"""

from __future__ import annotations

import logging
import math
from typing import List, Optional

import numpy as np
from scipy import ndimage

from goal_core.embodiment import AgentConfig
from goal_core.geometry import Pose2D
from goal_core.planning.fmm import geodesic_distance
from goal_core.world.maps import GroundTruthMap, full_semantic_map
from goal_core.world.motion import WorldSim
from goal_core.world.scene import Scene

logger = logging.getLogger(__name__)

GOAL_RADIUS_M = 0.4
LOOKAHEAD_M = 0.5
MAX_COLLISIONS = 6
CLEARANCE_MARGIN_M = 0.1  # paths keep this much more than the radius from obstacles


class TrajectoryError(RuntimeError):
    """The scene has nowhere to walk."""


def random_trajectory(scene: Scene, n_steps: int, rng: np.random.Generator,
                      agent_cfg: AgentConfig = AgentConfig(),
                      gt: Optional[GroundTruthMap] = None, start: Optional[Pose2D] = None,
                      spin_prob: float = 0.3, other_room_prob: float = 0.8) -> List[Pose2D]:
    """``n_steps`` poses: the start, then the pose after each action.

    Args:
        scene: the house.
        n_steps: number of poses returned (>= 1).
        rng: all randomness (start, goals, spins).
        agent_cfg: radius, step and turn sizes.
        gt: the scene's ground-truth map (computed when omitted).
        start: start pose (a random navigable, collision-free one when omitted).
        spin_prob: chance of a full look-around turn on reaching a goal.
        other_room_prob: chance that a new goal lies in another room.
    """
    if n_steps < 1:
        raise ValueError(f'n_steps must be >= 1, got {n_steps}')
    from goal_core.world.episodes import start_cells
    gt = gt if gt is not None else full_semantic_map(scene)
    cells = start_cells(scene, gt, agent_cfg)
    if not cells.any():
        raise TrajectoryError(f'scene {scene.name or scene.seed} has no navigable cell')
    sim = WorldSim(scene, agent_cfg)
    if start is None:
        rows, cols = np.nonzero(cells)
        k = int(rng.integers(len(rows)))
        x, y = gt.geometry.cell_to_world(rows[k], cols[k])
        start = Pose2D(float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
    sim.reset(start)
    walker = _Walker(sim, gt, cells, rng, other_room_prob)
    poses, queue = [sim.pose], []
    while len(poses) < n_steps:
        if not queue:
            queue = walker.next_actions(spin_prob)
        result = sim.step(queue.pop(0))
        poses.append(result.pose)
        if walker.stuck():
            walker.new_goal()
            queue = []
        elif result.collided:
            turn = 'turn_left' if rng.random() < 0.5 else 'turn_right'
            queue = [turn] * int(rng.integers(2, 5)) + ['move_forward']
    return poses


class _Walker:
    """Goal bookkeeping and greedy descent of the goal's geodesic distance field."""

    def __init__(self, sim: WorldSim, gt: GroundTruthMap, cells: np.ndarray,
                 rng: np.random.Generator, other_room_prob: float):
        self.sim, self.gt, self.rng = sim, gt, rng
        self.other_room_prob = other_room_prob
        self.components, _ = ndimage.label(gt.navigable, structure=np.ones((3, 3), bool))
        clearance = ndimage.distance_transform_edt(gt.navigable) * gt.geometry.resolution_m
        self.safe = clearance > CLEARANCE_MARGIN_M
        self.cells = cells
        self.field: Optional[np.ndarray] = None
        self.collisions_at_goal = 0
        self.steps_at_goal = 0
        self.step_budget = 0
        self.turn = math.radians(sim.agent_cfg.turn_angle_deg)

    def _lookup(self, x: float, y: float) -> float:
        geo = self.gt.geometry
        r, c = (int(v) for v in geo.world_to_cell(x, y))
        return float(self.field[r, c]) if geo.contains(r, c) else math.inf

    def new_goal(self) -> None:
        """Pick a goal cell reachable from the agent and compute its distance field."""
        geo, pose = self.gt.geometry, self.sim.pose
        r, c = (int(v) for v in geo.world_to_cell(pose.x, pose.y))
        comp = self.components[r, c] if geo.contains(r, c) else 0
        pool = self.cells & (self.components == comp) if comp > 0 else self.cells
        if not pool.any():
            pool = self.cells
        here = self.gt.rooms[r, c] if geo.contains(r, c) else -1
        elsewhere = pool & (self.gt.rooms != here)
        if elsewhere.any() and self.rng.random() < self.other_room_prob:
            pool = elsewhere
        if (pool & self.safe).any():
            pool = pool & self.safe
        rows, cols = np.nonzero(pool)
        k = int(self.rng.integers(len(rows)))
        rr, cc = np.mgrid[0:geo.height, 0:geo.width]
        radius = GOAL_RADIUS_M / geo.resolution_m
        goal = ((rr - rows[k]) ** 2 + (cc - cols[k]) ** 2 <= radius ** 2) & self.gt.navigable
        # Walk on cells with a margin, plus the navigable cells around the agent (which may
        # itself stand closer than the margin to an obstacle).
        near = (rr - r) ** 2 + (cc - c) ** 2 <= (LOOKAHEAD_M / geo.resolution_m) ** 2
        walkable = self.safe | (self.gt.navigable & near)
        self.field = geodesic_distance(walkable, goal, geo.resolution_m)
        self.collisions_at_goal = self.sim.state.collisions
        self.steps_at_goal = self.sim.state.steps
        start = self._lookup(pose.x, pose.y)
        step = self.sim.agent_cfg.forward_step_m
        self.step_budget = 24 + int(3 * (start if math.isfinite(start) else 10.0) / step)

    def stuck(self) -> bool:
        """Too many collisions or steps since the goal was set (e.g. dithering)."""
        state = self.sim.state
        return (self.field is not None and
                (state.collisions > self.collisions_at_goal + MAX_COLLISIONS
                 or state.steps > self.steps_at_goal + self.step_budget))

    def next_actions(self, spin_prob: float) -> List[str]:
        """The next action(s): a greedy move, or a look-around turn at the goal."""
        pose = self.sim.pose
        if self.field is None or self._lookup(pose.x, pose.y) <= 0.0:
            spin = self.field is not None and self.rng.random() < spin_prob
            self.new_goal()
            if spin:
                n = int(round(2 * math.pi / self.turn))
                return [('turn_left' if self.rng.random() < 0.5 else 'turn_right')] * n
        n_dirs = int(round(2 * math.pi / self.turn))
        best_k, best = 0, math.inf
        for k in range(n_dirs):
            yaw = pose.yaw + k * self.turn
            value = self._lookup(pose.x + LOOKAHEAD_M * math.cos(yaw),
                                 pose.y + LOOKAHEAD_M * math.sin(yaw))
            if value < best - 1e-6:
                best_k, best = k, value
        if not math.isfinite(best):
            return ['turn_left']
        if best_k == 0:
            return ['move_forward']
        return ['turn_left'] if best_k <= n_dirs // 2 else ['turn_right']
