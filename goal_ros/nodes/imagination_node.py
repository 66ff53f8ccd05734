"""imagination_node: the ``goal/imagine`` service (nav_msgs/srv/GetMap) over the flow model.

(Topic names below are under ``goal/``.)

Keeps the latest object cells ``semantic_map/objects`` (PointCloud2, ``convert.objects``; or,
with ``semantic_input:=image``, a dense ``semantic_map`` Image ``8UC<C>`` or ``32FC<C>``) with
the ``map`` (OccupancyGrid) of the same stamp, which together are the semantic map, and the
target from ``goal_category`` (std_msgs/String,
latched or volatile) or the ``goal_category`` parameter (an unknown category is refused). ``imagine`` returns the target's imagined
probability as an OccupancyGrid (0-100) in the map's geometry and stamp, publishes the
``waypoint`` (PoseStamped) before answering and the full imagined map ``imagined_map``
(Image ``32FC<C>``) right after (the caller does not wait for it).
A call it cannot serve returns an empty map (width = height = 0) and logs why. Callbacks
run one at a time on the EventsExecutor (like the other pipeline nodes): messages that
arrive during a call wait for it, and a call that waits for its first inputs takes them
itself. (On rclpy's MultiThreadedExecutor, used until session 20, its wait loop cost this
node 30-75 % of a core in the pipeline benchmark and slowed every call.)
"""

from __future__ import annotations

import sys
import threading
import time
from collections import OrderedDict

import numpy as np

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import OccupancyGrid
from nav_msgs.srv import GetMap
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import String

from goal_core.categories import get_category_set
from goal_core.geometry import Pose2D
from goal_ros import convert as cv
from goal_ros import core
from goal_ros.config import ImaginationNodeConfig
from goal_ros.nodes.common import (LATCHED_QOS, RELIABLE_QOS, InputErrors, Wakeup, guarded,
                                   spin_node)
from goal_ros.params import ConfigParameters

RANGES = {'n_steps': (0, 1000), 'n_samples': (0, 16), 'max_map_age_s': (0.0, 1e6),
          'crop_expand': (0.0, 10.0), 'waypoint_smoothing_m': (0.0, 10.0),
          'wait_for_map_s': (0.0, 600.0),
          'torch_threads': (0, 256)}
MAX_IMAGINE_CELLS = 4_000_000     # a semantic map larger than 2000 x 2000 cells is refused
RUNTIME = ('goal_category', 'n_steps', 'n_samples', 'max_map_age_s', 'crop_expand',
           'waypoint_smoothing_m')


class CannotServe(Exception):
    """Why an imagine call gets an empty map."""


class ImaginationNode(Node):
    def __init__(self, events: bool = False, **kwargs):
        super().__init__('imagination_node', **kwargs)
        self.input_errors = InputErrors(self.get_logger())
        self.categories = None
        self.params = ConfigParameters(self, ImaginationNodeConfig(), RANGES, RUNTIME,
                                       on_change=self._on_params, check=self._check)
        cfg = self.params.config
        self.categories = get_category_set(cfg.category_set)
        try:
            cv.check_semantic_input(cfg.semantic_input)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
        self.goal = cfg.goal_category
        if cfg.torch_threads > 0:
            from goal_core.threads import limit_threads
            limit_threads(cfg.torch_threads)
        loaded = core.load_imaginer(cfg.model_path, cfg.prior_only)
        (self.get_logger().warning if loaded.fallback else self.get_logger().info)(
            f'imaginer: {loaded.description}')
        self.imaginer = loaded.component
        self._apply_epsilon(cfg.crop_expand)
        self._apply_smoothing(cfg.waypoint_smoothing_m)
        self.grids: 'OrderedDict[int, OccupancyGrid]' = OrderedDict()    # by stamp
        self.semantic = None        # (stamp_ns, object cells or Image, received monotonic s)
        self.calls = 0
        self.served = 0
        self.total_elapsed_s = 0.0
        self.last_elapsed_s = 0.0
        self.pub_imagined = self.create_publisher(Image, 'goal/imagined_map', LATCHED_QOS)
        self.pub_waypoint = self.create_publisher(PoseStamped, 'goal/waypoint', LATCHED_QOS)
        # Only the map an imagine call uses is ever converted; a dense Image is taken raw
        # (its bytes are read in place, cv.RawImage: one buffer per map, not two).
        if cfg.semantic_input == 'objects':
            semantic = self.create_subscription(PointCloud2, cv.SEMANTIC_TOPICS['objects'],
                                                self.on_objects, LATCHED_QOS)
        else:
            semantic = self.create_subscription(Image, cv.SEMANTIC_TOPICS['image'],
                                                self.on_semantic, LATCHED_QOS, raw=True)
        # latched (the simulator's) and volatile (`ros2 topic pub`) publishers both match
        self.inputs = [semantic,
                       self.create_subscription(OccupancyGrid, 'goal/map', self.on_map,
                                                LATCHED_QOS),
                       self.create_subscription(String, 'goal_category', self.on_goal,
                                                LATCHED_QOS),
                       self.create_subscription(String, 'goal_category', self.on_goal,
                                                RELIABLE_QOS)]
        self.create_service(GetMap, 'goal/imagine', self.on_imagine,
                            callback_group=MutuallyExclusiveCallbackGroup())
        # The full imagined map (tens of MB) is converted and published after the answer
        # has gone out, as a callback of its own: the caller does not wait for a picture.
        self._imagined = None          # (SemanticMap, frame, stamp) waiting to be published
        self._imagined_lock = threading.Lock()
        self.publish_imagined = Wakeup(self, self._publish_imagined,
                                       MutuallyExclusiveCallbackGroup(), events)

    @staticmethod
    def _check(cfg) -> None:
        """Refuses a goal_category the category set does not have (before it applies)."""
        cats = get_category_set(cfg.category_set)
        if cfg.goal_category:
            cats.index(cfg.goal_category)

    def _on_params(self, cfg) -> None:
        if cfg.goal_category != self.goal:
            self._set_goal(cfg.goal_category)
        self._apply_epsilon(cfg.crop_expand)
        self._apply_smoothing(cfg.waypoint_smoothing_m)

    def _apply_smoothing(self, value: float) -> None:
        icfg = getattr(self.imaginer, 'cfg', None)
        if icfg is not None and hasattr(icfg, 'waypoint_smoothing_m'):
            from dataclasses import replace
            self.imaginer.cfg = replace(icfg, waypoint_smoothing_m=float(value))

    def _apply_epsilon(self, value: float) -> None:
        icfg = getattr(self.imaginer, 'cfg', None)
        if value > 0 and icfg is not None and hasattr(icfg, 'crop_expand'):
            from dataclasses import replace
            self.imaginer.cfg = replace(icfg, crop_expand=float(value))

    def _set_goal(self, name: str) -> None:
        if name:
            self.categories.index(name)  # UnknownCategoryError names the known ones
        if name != self.goal or not name:
            self.get_logger().info(f'goal category: {name or "(none)"}')
        self.goal = name

    @guarded('goal_category')
    def on_goal(self, msg: String) -> None:
        self._set_goal(msg.data.strip())

    def _frame(self, msg, what: str) -> None:
        fixed = self.params.config.fixed_frame
        if fixed:
            cv.check_frame(msg.header.frame_id, (fixed,), what)
        elif not msg.header.frame_id:
            raise cv.FrameError(f'{what}: empty header.frame_id')

    @guarded('goal/map')
    def on_map(self, msg: OccupancyGrid) -> None:
        self._frame(msg, 'map')
        geometry = cv.info_to_geometry(msg.info)
        if geometry.width * geometry.height > MAX_IMAGINE_CELLS:
            raise cv.GridError(f'map of {geometry.width}x{geometry.height} cells is larger than '
                               f'{MAX_IMAGINE_CELLS} cells')
        self.grids[cv.stamp_to_ns(msg.header.stamp)] = msg
        while len(self.grids) > 8:
            self.grids.popitem(last=False)

    @guarded('goal/semantic_map/objects')
    def on_objects(self, msg: PointCloud2) -> None:
        """The object cells; where they lie is checked against the grid of their stamp when
        a call uses them."""
        cv.object_cells(msg, self.categories)       # fields, channels, values
        self._frame(msg, 'semantic_map/objects')
        self.semantic = (cv.stamp_to_ns(msg.header.stamp), msg, time.monotonic())

    @guarded('goal/semantic_map')
    def on_semantic(self, msg) -> None:
        """A dense semantic Image (``semantic_input:=image``)."""
        msg = cv.as_image(msg)
        self._frame(msg, 'semantic_map')
        cv.encoding_layout(msg.encoding)
        if msg.width * msg.height > MAX_IMAGINE_CELLS:
            raise cv.GridError(f'semantic_map of {msg.width}x{msg.height} cells is larger than '
                               f'{MAX_IMAGINE_CELLS} cells')
        cv.check_semantic_encoding(msg.encoding, self.categories)
        self.semantic = (cv.stamp_to_ns(msg.header.stamp), msg, time.monotonic())

    def _inputs_ready(self) -> bool:
        sem = self.semantic
        return bool(self.goal) and sem is not None and sem[0] in self.grids

    def _wait_for_inputs(self) -> None:
        """Holds a call that came before the first semantic map and its grid, or before the
        goal category (the caller may have heard the simulator's goal sooner than this node
        did). On a one-thread executor (the node's own, ``main``), busy with this call,
        the call takes the inputs that arrive meanwhile itself (``_take_inputs``); on a
        MultiThreadedExecutor (``goal bringup``) the other threads take them."""
        from rclpy.executors import MultiThreadedExecutor
        take = not isinstance(self.executor, MultiThreadedExecutor)
        deadline = time.monotonic() + self.params.config.wait_for_map_s
        while time.monotonic() < deadline and self.context.ok():
            if take:
                self._take_inputs()
            if self._inputs_ready():
                return
            time.sleep(0.05)

    def _take_inputs(self) -> int:
        """Runs the input callbacks on the messages received and not yet taken, as the
        executor would (it takes them the same way, and finds nothing left for a
        subscription emptied here). The number taken."""
        taken = 0
        for sub in self.inputs:
            while True:
                try:
                    with sub.handle:
                        got = sub.handle.take_message(sub.msg_type, sub.raw)
                except InvalidHandle:
                    break
                if got is None:
                    break
                sub.callback(got[0])
                taken += 1
        return taken

    def on_imagine(self, request, response):
        self.calls += 1
        if not self._inputs_ready():
            self._wait_for_inputs()
        try:
            response.map = self._imagine()
        except CannotServe as exc:
            self.get_logger().warning(f'imagine call {self.calls} not served: {exc}')
            response.map = self._empty()
        except Exception as exc:  # noqa: BLE001 -- a failed call must not take the node down
            self.get_logger().error(f'imagine call {self.calls} failed: '
                                    f'{type(exc).__name__}: {exc}')
            response.map = self._empty()
        return response

    def _empty(self) -> OccupancyGrid:
        """The answer to a call that cannot be served: width = height = 0, in the fixed
        frame (or the latest map's)."""
        grid = OccupancyGrid()
        frame = self.params.config.fixed_frame
        if not frame and self.semantic is not None:
            frame = self.semantic[1].header.frame_id
        grid.header.frame_id = frame
        return grid

    def _partial(self):
        cfg = self.params.config
        if self.imaginer is None:
            raise CannotServe('no imagination model is loaded')
        if not self.goal:
            raise CannotServe('no goal category yet (publish goal_category)')
        if self.semantic is None:
            raise CannotServe('no semantic_map received yet')
        stamp, msg, received = self.semantic
        if cfg.max_map_age_s and time.monotonic() - received > cfg.max_map_age_s:
            raise CannotServe(f'the latest semantic_map is older than {cfg.max_map_age_s} s')
        grid = self.grids.get(stamp)
        if grid is None:
            raise CannotServe('no map (OccupancyGrid) with the semantic_map stamp yet')
        try:
            arrays = cv.grid_to_arrays(grid)
            return stamp, msg, cv.semantic_view(msg, arrays.values, arrays.geometry,
                                                self.categories).semantic_map()
        except cv.ConversionError as exc:
            raise CannotServe(f'bad semantic_map: {exc}') from None

    def _imagine(self) -> OccupancyGrid:
        cfg = self.params.config
        stamp, msg, partial = self._partial()
        t0 = time.monotonic()
        result = core.imagine(self.imaginer, partial, self.goal, cfg.n_steps, cfg.n_samples)
        self.last_elapsed_s = time.monotonic() - t0
        self.served += 1
        self.total_elapsed_s += self.last_elapsed_s
        frame = msg.header.frame_id
        geo = partial.geometry
        if self.pub_imagined.get_subscription_count() > 0:   # a whole float map: kept
            with self._imagined_lock:                         # only for a listener
                self._imagined = (result.imagined, frame, stamp)
            self.publish_imagined.trigger()
        cell = result.waypoint_cell
        if cell is None and result.target_prob.size and result.target_prob.max() > 0:
            # Not confident: the most likely cell still beats none (GOAL's fallback).
            cell = divmod(int(np.argmax(result.target_prob)), geo.width)
        if cell is not None:
            x, y = geo.cell_to_world(*cell)
            self.pub_waypoint.publish(cv.pose2d_to_pose_stamped(Pose2D(float(x), float(y), 0.0),
                                                                frame, stamp))
        self.get_logger().info(
            f'imagine {self.calls}: {self.goal} on {geo.width}x{geo.height} map, waypoint '
            f'{cell}, confident={result.confident}, '
            f'{self.last_elapsed_s:.2f} s')
        values = cv.probability_to_grid_values(result.target_prob)
        return cv.array_to_grid(values, geo, frame, stamp)

    @guarded('goal/imagined_map')
    def _publish_imagined(self) -> None:
        with self._imagined_lock:
            pending, self._imagined = self._imagined, None
        # A whole float map per call (21 MB for 18 x 32 m): built only while someone listens.
        if pending is not None and self.pub_imagined.get_subscription_count() > 0:
            self.pub_imagined.publish(cv.semantic_map_to_image(*pending))

    def close(self) -> None:
        mean = self.total_elapsed_s / max(self.served, 1)
        self.get_logger().info(
            f'summary: {self.calls} imagine calls, {self.served} served (mean {mean:.2f} s), '
            f'{self.input_errors.total()} bad messages dropped')


def main(args=None):
    return spin_node(ImaginationNode, args, events=True)


if __name__ == '__main__':
    sys.exit(main())
