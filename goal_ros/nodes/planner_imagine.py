"""The planner's side of the ``imagine`` service: calls, answers, timeouts, waypoints."""

from __future__ import annotations

import functools
import time

import numpy as np
from nav_msgs.srv import GetMap

from goal_ros import convert as cv
from goal_ros import planning as pl
from goal_ros.nodes.common import guarded


def serialized(fn):
    """Runs a planner callback under the node's decision lock. The executor runs a service
    answer's done-callback as a task outside any callback group, so without the lock it
    could decide at the same time as the tick (two actions for one frame)."""
    @functools.wraps(fn)
    def inner(self, *args, **kwargs):
        with self.decision_lock:
            return fn(self, *args, **kwargs)
    return inner


class ImagineClientMixin:
    """Mixed into ``PlannerNode``: asynchronous ``imagine`` calls that never block a
    callback; the answer (or a timeout) resumes the step that asked."""

    @serialized
    def _check_pending(self) -> None:
        """An imagine call that never answers must not stall a lock-stepped robot; a step
        held back until the service appeared is retried here."""
        if self.pending is None:
            if self.params.config.lockstep:
                self._on_tick()
            return
        if time.monotonic() > self.pending[1]:
            self.get_logger().warning('imagine call timed out; exploring frontiers')
            self.stats['imagine_failed'] += 1
            stamp = self.pending[0]
            self.pending = None
            self.no_waypoint_steps = self.params.config.retry_imagine_steps
            self._step_after_imagine(stamp)

    def _call_imagine(self, stamp) -> bool:
        if not self.imagine.service_is_ready():
            self.get_logger().warning('imagine service not available; exploring frontiers',
                                      throttle_duration_sec=10)
            return False
        self.stats['imagine_calls'] += 1
        self.pending = (stamp, time.monotonic() + self.params.config.imagine_timeout_s)
        future = self.imagine.call_async(GetMap.Request())
        future.add_done_callback(lambda f: self._on_imagined(f, stamp))
        return True

    @guarded('imagine')
    @serialized
    def _on_imagined(self, future, stamp) -> None:
        if self.pending is None or self.pending[0] != stamp:
            return
        self.pending = None
        start = time.monotonic()
        try:
            self._take_answer(future)
            self._step_after_imagine(stamp)
        finally:
            self.timing['answer'].add(time.monotonic() - start)

    def _take_answer(self, future) -> None:
        """Takes an answer's waypoint (none from a failed or empty answer: explore a while)."""
        try:
            grid = future.result().map
        except Exception as exc:  # noqa: BLE001
            grid = None
            self.get_logger().warning(f'imagine call failed: {exc}')
        if grid is None or grid.info.width == 0:
            self.stats['imagine_failed'] += 1
            self.get_logger().warning('imagine returned an empty map; exploring frontiers',
                                      throttle_duration_sec=10)
        else:
            self.waypoint_xy = self._choose_waypoint(grid)
            self.waypoint_steps, self.waypoint_reached = 0, False
        if self.waypoint_xy is None:
            self.no_waypoint_steps = self.params.config.retry_imagine_steps

    @guarded('imagine')
    def _choose_waypoint(self, grid):
        """The waypoint imagination_node published for this answer, unless it lies where an
        earlier waypoint proved unreachable or deadlocked (``self.invalid``: that node does
        not know them); else the most likely cell outside those areas (as the in-process
        agent, whose policy is told the invalid areas)."""
        arrays = cv.grid_to_arrays(grid)
        forbidden = pl.invalid_mask(arrays.geometry, self.invalid)
        published = self.waypoints.get(cv.stamp_to_ns(grid.header.stamp))
        if published is not None:
            r, c = arrays.geometry.world_to_cell(*published)
            if not (arrays.geometry.contains(r, c) and forbidden[int(r), int(c)]):
                return published
            self.stats['waypoints_forbidden'] += 1
        cell = pl.waypoint_from_probability(arrays.values.astype(np.float32), forbidden)
        if cell is None:
            return None
        x, y = arrays.geometry.cell_to_world(*cell)
        return (float(x), float(y))
