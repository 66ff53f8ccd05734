"""planner_node: ``goal/map`` + ``goal/semantic_map/objects`` (or the dense
``goal/semantic_map``: ``semantic_input``) + ``odom`` + ``goal_category`` -> actions.

Once per new map (lock-step) or on a timer, it plans with FMM (``goal_core.planning``)
toward the observed target if the map has it, else toward a long-term waypoint. The
waypoint comes from the ``goal/imagine`` service, called when the adaptive rule
(``GoalUpdateRule``: no goal / too close / too far / stuck / unreachable) says so; a failed
call falls back to the nearest frontier. The robot pose is interpolated from ``odom`` at the
map's stamp. Publishes ``goal/plan`` (nav_msgs/Path), ``cmd_vel`` (Twist, or TwistStamped
with ``cmd_vel_stamped``), ``action`` (String) and offers ``goal/plan_to``
(nav_msgs/srv/GetPlan), all in the maps' frame.
"""

from __future__ import annotations

import math
import sys
import threading
import time
from collections import Counter, OrderedDict
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from nav_msgs.srv import GetMap, GetPlan
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2
from std_msgs.msg import String

from goal_core.categories import get_category_set
from goal_core.geometry import Pose2D
from goal_core.maps import OBSTACLE_CHANNEL
from goal_core.planning.field_cache import DistanceFieldCache, FieldMemo, mask_digest
from goal_core.planning.planner import FieldPlan, agent_cell, plan_from_field
from goal_core.timesync import PoseBuffer, StampWatch
from goal_ros import convert as cv
from goal_ros import core
from goal_ros import planning as pl
from goal_ros.background_march import MarchAhead, MarchRequest, lattice_offset, march
from goal_ros.config import PlannerNodeConfig
from goal_ros.nodes.common import (LATCHED_QOS, RELIABLE_QOS, SENSOR_QOS, Durations, Every,
                                   InputErrors, StampSync, Wakeup, guarded, spin_node,
                                   steady_timer)
from goal_ros.nodes.planner_imagine import ImagineClientMixin, serialized
from goal_ros.params import ConfigParameters

RANGES = {'imagine_timeout_s': (0.1, 3600.0), 'control_period_s': (0.01, 60.0),
          'retry_imagine_steps': (0, 100_000), 'pose_max_age_s': (0.0, 60.0),
          'field_refresh_steps': (1, 100_000)}
RUNTIME = ('goal_category', 'imagine_timeout_s', 'policy_name')
# goal/plan: the path's corners and a pose at least every 5 cells (0.25 m) of a straight run
PATH_SPACING_CELLS = 5


@dataclass(frozen=True)
class Followed(FieldPlan):
    """A step down the field of an earlier goal, taken while the current goal's field is
    marched in the worker: its distance is not the current goal's (the adaptive rule does
    not read it)."""


class PlannerNode(ImagineClientMixin, Node):
    def __init__(self, events: bool = False, **kwargs):
        """``events``: the node runs on the EventsExecutor (``spin_node``)."""
        super().__init__('planner_node', **kwargs)
        self.decision_lock = threading.RLock()
        self.input_errors = InputErrors(self.get_logger())
        self.params = ConfigParameters(self, PlannerNodeConfig(), RANGES, RUNTIME,
                                       on_change=self._on_params, check=self._check)
        cfg = self.params.config
        self.categories = get_category_set(cfg.category_set)
        try:
            cv.check_semantic_input(cfg.semantic_input)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
        self.goal = ''
        self.sync = StampSync(('map', 'semantic'), 10)
        self.poses = PoseBuffer(int(cfg.pose_max_age_s * 1e9))
        self.watch = StampWatch()
        self.frame = cfg.fixed_frame or None
        self._set_goal(cfg.goal_category)
        self.latest = None              # (stamp, grid msg, semantic msg)
        self.view = None                # (grid msg, semantic msg, pl.MapView) of one map
        self.dilation = core.dilation_cache()   # obstacles dilated where maps changed
        self.waypoints: 'OrderedDict[int, tuple]' = OrderedDict()
        self.stats = {'actions': 0, 'imagine_calls': 0, 'imagine_failed': 0, 'stops': 0,
                      'waypoints_forbidden': 0, 'waypoints_never_reachable': 0}
        self.log_step = Every(5.0)
        # wall times for the summary: a map pair's wait for the decision loop, decisions,
        # the distance-field marches in them, imagine answers (a decision of their own)
        self.timing = {name: Durations(0.1) for name in ('map wait', 'decision', 'march',
                                                         'answer')}
        self.latest_at = 0.0            # monotonic time the latest pair completed
        # on a timer, new fields are marched in a worker process (goal_ros.background_march)
        self.ahead = MarchAhead(on_finished=self.timing['march'].add) \
            if cfg.background_march and not cfg.lockstep else None
        self.reset_episode()
        self.pub_action = self.create_publisher(String, 'action', RELIABLE_QOS)
        self.pub_cmd = self.create_publisher(TwistStamped if cfg.cmd_vel_stamped else Twist,
                                             'cmd_vel', RELIABLE_QOS)
        self.pub_plan = self.create_publisher(Path, 'goal/plan', LATCHED_QOS)
        # Inputs run in their own group, so a busy decision loop never starves them (a timer
        # always ready would otherwise win every turn); they only store what came. The two
        # timers have a group of their own too: rclpy's executor offers a ready timer before a
        # ready service, so a tick that keeps the default group busy (a 20 ms lock-step tick
        # or a slow decision) starved the parameter services there, and a set_parameters call
        # was never answered. Decisions, goal changes, parameters and the imagine answer are
        # serialised by the decision lock (``serialized``): no two decisions ever interleave.
        inputs = MutuallyExclusiveCallbackGroup()
        decisions = MutuallyExclusiveCallbackGroup()
        self.pose_lock = threading.Lock()
        self.create_subscription(OccupancyGrid, 'goal/map', self.on_map, LATCHED_QOS,
                                 callback_group=inputs)
        if cfg.semantic_input == 'objects':
            self.create_subscription(PointCloud2, cv.SEMANTIC_TOPICS['objects'],
                                     self.on_objects, LATCHED_QOS, callback_group=inputs)
        else:
            # raw: the map's bytes are read in place (cv.RawImage): one buffer per map
            self.create_subscription(Image, cv.SEMANTIC_TOPICS['image'], self.on_semantic,
                                     LATCHED_QOS, callback_group=inputs, raw=True)
        self.create_subscription(Odometry, 'odom', self.on_odom, SENSOR_QOS,
                                 callback_group=inputs)
        # latched (the simulator's) and volatile (`ros2 topic pub`) publishers both match
        self.create_subscription(String, 'goal_category', self.on_goal, LATCHED_QOS)
        self.create_subscription(String, 'goal_category', self.on_goal, RELIABLE_QOS)
        self.create_subscription(PoseStamped, 'goal/waypoint', self.on_waypoint, LATCHED_QOS,
                                 callback_group=inputs)
        # The imagine call is asynchronous; its answer waits for the decision group.
        self.imagine = self.create_client(GetMap, 'goal/imagine')
        self.create_service(GetPlan, 'goal/plan_to', self.on_plan_to)
        steady_timer(self, 0.02 if cfg.lockstep else cfg.control_period_s, self._on_timer,
                     callback_group=decisions)
        # A new map pair is decided on at once (not at the next tick): frame -> action
        # latency does not wait up to a control period.
        self.new_map = Wakeup(self, self._on_tick, decisions, events)
        self.started = time.monotonic()
        self.last_decision_t = 0.0      # monotonic time of the last decision
        self.first_map_s = None
        steady_timer(self, 0.5, self._check_pending, callback_group=decisions)

    # ------------------------------------------------------------ state

    def reset_episode(self) -> None:
        self.rule = core.goal_update_rule(self.params.config.goal_update)
        self.waypoint_xy = None
        self.waypoint_steps = 0
        self.waypoint_reached = False   # a plan to the current waypoint has been finite
        self.invalid = []
        self.blocked = []               # (x, y, radius) of cells found solid by a collision
        self.last_move = None           # (pose, action) of the previous step
        self.pending = None             # (stamp, deadline) of an imagine call in flight
        self.no_waypoint_steps = 0      # steps left before asking imagine again
        self.last_stamp = -1
        self.acted_stamp = -1
        self.decided_stamp = -1
        # a goal's field, reused while its path stays open (the in-process agent's rule)
        self.fields = DistanceFieldCache(self.params.config.field_refresh_steps)
        if getattr(self, 'ahead', None) is not None:
            self.ahead.discard()        # a field of the old episode never enters the new
        self.memo = FieldMemo(4)        # fields of identical inputs (an unreachable goal's)
        self.marches = getattr(self, 'marches', Counter())    # goal kind -> fields marched
        self.field_geometry = None      # the grid the cached field is on
        self.last_distance_m = 0.0      # the last plan's distance: the next FMM band's hint

    @staticmethod
    def _check(cfg) -> None:
        """Refuses a goal_category the category set does not have (before it applies)."""
        if cfg.goal_category:
            get_category_set(cfg.category_set).index(cfg.goal_category)

    @serialized
    def _on_params(self, cfg) -> None:
        if cfg.goal_category != self.goal:
            self._set_goal(cfg.goal_category)

    def _set_goal(self, name: str) -> None:
        if name:
            self.categories.index(name)
        if name != self.goal:
            self.get_logger().info(f'goal category: {name or "(none)"}')
            self.goal = name
            self.reset_episode()

    # ------------------------------------------------------------ inputs

    @guarded('goal_category')
    @serialized
    def on_goal(self, msg: String) -> None:
        self._set_goal(msg.data.strip())

    def _check_frame(self, frame: str, what: str) -> None:
        """Everything the planner combines must be in one frame: fixed_frame, else the
        first map's (odometry before any map is checked once the map comes)."""
        if not frame:
            raise cv.FrameError(f'{what}: empty header.frame_id')
        if self.frame is None:
            if what != 'map':
                return
            self.frame = frame
            self.get_logger().info(f'planning in frame {frame}')
        if frame != self.frame:
            raise cv.FrameError(f'{what}: frame_id {frame!r} is not {self.frame!r} (the '
                                f'{"fixed_frame" if self.params.config.fixed_frame else "maps"}'
                                '\' frame); without tf2 the planner cannot transform it')

    @guarded('odom')
    def on_odom(self, msg: Odometry) -> None:
        stamp = cv.stamp_to_ns(msg.header.stamp)
        self._check_frame(msg.header.frame_id, 'odom')
        pose = cv.odometry_to_pose2d(msg).matrix()
        with self.pose_lock:
            if self.watch.jumped_back('odom', stamp):
                self.poses.reset()
            self.odom_frame = msg.header.frame_id
            self.poses.add(stamp, pose)

    def _pose_at(self, stamp: int):
        """The robot pose at ``stamp`` (interpolated), else the newest; None before odom."""
        with self.pose_lock:
            if not len(self.poses):
                return None
            if self.frame is not None and getattr(self, 'odom_frame', self.frame) != self.frame:
                raise cv.FrameError(f'odom: frame_id {self.odom_frame!r} is not the maps\' '
                                    f'frame {self.frame!r}')
            look = self.poses.lookup(stamp)
            m = look.matrix if look.ok else self.poses.lookup(self.poses.newest_ns).matrix
        return Pose2D(float(m[0, 3]), float(m[1, 3]), math.atan2(m[1, 0], m[0, 0]))

    @guarded('goal/waypoint')
    def on_waypoint(self, msg: PoseStamped) -> None:
        self._check_frame(msg.header.frame_id, 'waypoint')
        p = cv.pose_to_pose2d(msg.pose)
        self.waypoints[cv.stamp_to_ns(msg.header.stamp)] = (p.x, p.y)
        while len(self.waypoints) > 16:
            self.waypoints.popitem(last=False)

    @guarded('goal/map')
    def on_map(self, msg: OccupancyGrid) -> None:
        self._check_frame(msg.header.frame_id, 'map')
        cv.info_to_geometry(msg.info)
        self._pair(self.sync.add('map', msg))

    @guarded('goal/semantic_map/objects')
    def on_objects(self, msg: PointCloud2) -> None:
        """The object cells; where they lie is checked against the grid of their stamp when
        a decision reads them."""
        cv.object_cells(msg, self.categories)       # fields, channels, values
        self._check_frame(msg.header.frame_id, 'semantic_map/objects')
        self._pair(self.sync.add('semantic', msg))

    @guarded('goal/semantic_map')
    def on_semantic(self, msg) -> None:
        """A dense semantic Image (``semantic_input:=image``)."""
        msg = cv.as_image(msg)
        self._check_frame(msg.header.frame_id, 'semantic_map')
        cv.check_semantic_encoding(msg.encoding, self.categories)
        self._pair(self.sync.add('semantic', msg))

    def _pair(self, pair) -> None:
        """(inputs group) Keeps the newest complete map pair for the decision loop."""
        if pair is None:
            return
        grid, sem = pair
        stamp = cv.stamp_to_ns(grid.header.stamp)
        if self.latest is not None and stamp < self.latest[0]:
            self.sync.reset()           # nothing of the old episode may pair with the new
        self.latest = (stamp, grid, sem)
        self.latest_at = time.monotonic()
        self.new_map.trigger()

    def _on_timer(self) -> None:
        """Timer mode: act again on the latest map only when no decision came within the
        last control period (a new map is decided on at once, ``new_map``), so the timer
        fills the gaps between maps instead of adding decisions to them."""
        cfg = self.params.config
        if not cfg.lockstep and time.monotonic() - self.last_decision_t < \
                0.9 * cfg.control_period_s:
            return
        self._on_tick()

    @serialized
    def _on_tick(self) -> None:
        """(decision group) A new map pair: reset on a jump back, then decide."""
        latest = self.latest
        if latest is not None and latest[0] != self.last_stamp:
            self.timing['map wait'].add(time.monotonic() - self.latest_at)
            if latest[0] < self.last_stamp:
                self.get_logger().info('map stamps jumped back: new episode or bag loop; '
                                       'state reset')
                self.reset_episode()
            self.last_stamp = latest[0]
        self._step()

    # ------------------------------------------------------------ deciding

    @guarded('goal/map')
    def _step(self) -> None:
        """Lock-step: one decision per new map, none while imagining. Timer mode: act every
        tick on the latest map; the adaptive rule runs once per new map, and from the
        frame that asks for a waypoint until the answer comes the robot keeps exploring."""
        if self.latest is None:
            return
        stamp, grid, sem = self.latest
        lockstep = self.params.config.lockstep
        if lockstep and (self.pending is not None or stamp == self.acted_stamp):
            return
        allow_imagine = self.pending is None and stamp != self.decided_stamp
        if lockstep and self._imagine_not_ready():
            return
        if not self.goal:
            self.get_logger().warning('no goal_category yet; not moving', throttle_duration_sec=10)
            return
        pose = self._pose_at(stamp)
        if pose is None:
            self.get_logger().warning('no odom yet; not moving', throttle_duration_sec=10)
            return
        if allow_imagine:
            self.decided_stamp = stamp
        self.last_decision_t = start = time.monotonic()
        self._decide(stamp, grid, sem, pose, allow_imagine)
        self.timing['decision'].add(time.monotonic() - start)

    def _imagine_not_ready(self) -> bool:
        """True while a lock-stepped planner should wait for the imagine service to appear
        (so a replayed bag decides exactly as the live run did)."""
        cfg = self.params.config
        if cfg.policy_name != 'goal' or self.imagine.service_is_ready():
            return False
        # Counted from the first map, not from start-up: a node started long before the
        # robot (or the bag) still waits, so the first decision never depends on how fast
        # this process discovered the service.
        if self.first_map_s is None:
            self.first_map_s = time.monotonic()
        waited = time.monotonic() - self.first_map_s
        if waited < cfg.wait_for_imagine_s:
            self.get_logger().info('waiting for the imagine service', throttle_duration_sec=5.0)
            return True
        return False

    def _note_collision(self, pose) -> None:
        cfg = self.params.config.planner
        if self.last_move is None:
            return
        before, action = self.last_move
        if action == 'move_forward' and math.hypot(pose.x - before.x, pose.y - before.y) < \
                cfg.collision_threshold_m:
            d = (cfg.collision_stamp_near_m + cfg.collision_stamp_far_m) / 2
            self.blocked.append((before.x + d * math.cos(before.yaw),
                                 before.y + d * math.sin(before.yaw), 0.1))
            self.blocked = self.blocked[-200:]

    def _grids(self, values, geometry, pose):
        cfg = self.params.config.planner
        g = pl.grids_from_values(values, geometry, pose, cfg,
                                 pl.invalid_mask(geometry, self.blocked))
        return g

    def _view(self, grid, sem) -> 'pl.MapView':
        """The conversions of one map pair (made once, reused by every tick on it)."""
        if self.view is None or self.view[0] is not grid or self.view[1] is not sem:
            arrays = cv.grid_to_arrays(grid)
            cfg = self.params.config
            # channel reads, not a whole-map conversion (3 of the 23 channels are used)
            self.view = (grid, sem, pl.MapView(
                arrays.values, arrays.geometry,
                lambda: cv.semantic_view(sem, arrays.values, arrays.geometry, self.categories),
                lambda s: core.walls_from(s.channel(OBSTACLE_CHANNEL), s.objects_max(),
                                          cfg.planner),
                self.dilation))
        return self.view[2]

    def _decide(self, stamp, grid, sem, pose, allow_imagine: bool = True) -> None:
        """Target if mapped, else the imagined waypoint (re-imagined when the adaptive rule
        says so), else the nearest frontier. ``allow_imagine`` is false right after a call."""
        cfg = self.params.config
        if allow_imagine:
            self._note_collision(pose)
        view = self._view(grid, sem)
        thr = cfg.policy.target_threshold
        g = view.grids(pose, cfg.planner, self.blocked, view.walls(self.goal, thr))
        if not g.known.any() or not g.geometry.contains(*g.geometry.world_to_cell(pose.x, pose.y)):
            return self._turn(stamp, 'nothing mapped around the robot yet')
        target = view.target(self.goal, thr)
        if target.any():
            return self._act(stamp, g, pose, target, True, 'target')
        if cfg.policy_name == 'goal':
            goal = plan = None
            if self.waypoint_xy is not None:
                goal = pl.disk_mask(g.geometry, self.waypoint_xy, 0.0)
                plan = self._plan(g, pose, goal, False, 'waypoint')
            if allow_imagine and not isinstance(plan, Followed) and self._needs_new_waypoint(
                    pose, None if plan is None else plan.result, g.geometry):
                # Lock-step waits for the answer (the in-process agent imagines before it
                # acts); on a timer this frame is acted on at once, toward a frontier, and
                # the answer steers the next decision: no frame goes without an action.
                if self._call_imagine(stamp) and cfg.lockstep:
                    return
                goal = plan = None
            if plan is not None:
                return self._act(stamp, g, pose, goal, False, 'waypoint', plan)
        goal, forbidden = view.frontier(g, cfg.policy.frontier_min_cluster_cells,
                                        cfg.policy.frontier_min_distance_m, self.invalid)
        if not goal.any():
            goal = ~g.known & ~forbidden
        self._act(stamp, g, pose, goal, False, 'frontier')

    def _needs_new_waypoint(self, pose, result, geometry) -> bool:
        """The adaptive rule (no goal / unreachable / stuck / too close / too far)."""
        cfg = self.params.config
        self.rule.record_position((pose.x, pose.y))
        dist_cells = result.distance_m / geometry.resolution_m if result is not None else math.inf
        self.waypoint_reached |= math.isfinite(dist_cells)
        decision = self.rule.decide(self.waypoint_xy is not None, dist_cells, self.waypoint_steps)
        if not decision.update:
            return False
        if self.no_waypoint_steps > 0:     # the last call gave nothing: explore a while
            self.no_waypoint_steps -= 1
            return False
        if self.waypoint_xy is not None and decision.reason in ('deadlock', 'unreachable'):
            self.invalid.append(self.waypoint_xy + (cfg.goal_update.invalid_radius_m,))
        if decision.reason == 'unreachable' and not self.waypoint_reached:
            # Never reachable since it was chosen: the robot is most likely cut off (inside
            # mapped obstacles, a closed room), where every answer is unreachable too. As
            # after an empty answer, explore a while before asking again.
            self.stats['waypoints_never_reachable'] += 1
            self.waypoint_xy = None
            self.no_waypoint_steps = cfg.retry_imagine_steps
            return False
        self.get_logger().info(f'new waypoint needed: {decision.reason}',
                               throttle_duration_sec=5.0)
        self.waypoint_xy = None
        return True

    def _step_after_imagine(self, stamp) -> None:
        if self.latest is None or self.latest[0] != stamp:
            return self._on_tick()
        _, grid, sem = self.latest
        pose = self._pose_at(stamp)
        self._decide(stamp, grid, sem, pose, allow_imagine=False)

    def _turn(self, stamp, why: str) -> None:
        self.acted_stamp = stamp
        self.last_move = None
        self.stats['actions'] += 1
        self.get_logger().info(f'{why}: turning to look around', throttle_duration_sec=10.0)
        self._publish_cmd(stamp, 0.0, float(self.params.config.planner.max_angular_rps))
        self.pub_action.publish(String(data='turn_left'))

    def _publish_cmd(self, stamp: int, linear: float, angular: float) -> None:
        cfg = self.params.config
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = float(linear), float(angular)
        if cfg.cmd_vel_stamped:
            out = TwistStamped(twist=cmd)
            out.header.frame_id = cfg.base_frame
            out.header.stamp = self.get_clock().now().to_msg()
            cmd = out
        self.pub_cmd.publish(cmd)

    def _reframe_field(self, old, new) -> None:
        """The cached field follows a map that grew on the same lattice."""
        offset = lattice_offset(old, new)
        if offset is None:
            self.fields.clear()
        else:
            self.fields.reframe(*offset, new.shape)

    def _plan(self, g, pose, goal_mask, is_target: bool, mode: str = ''):
        """``FieldPlan``: the step and the field it descends. As in the in-process agent,
        a goal's field is reused while the path down it stays open (``DistanceFieldCache``,
        at most ``field_refresh_steps`` decisions); a new one is marched only as far as
        the agent (exact where the step and the path read it), and one of identical
        inputs (an unreachable goal on an unchanged map) is not marched again."""
        cfg = self.params.config
        geo = g.geometry
        if self.field_geometry is not None and self.field_geometry != geo:
            self._reframe_field(self.field_geometry, geo)
        self.field_geometry = geo
        # a waypoint is the same goal on a grown map; other goals are their cells
        key = ('waypoint', self.waypoint_xy) if mode == 'waypoint' else \
            (mode, mask_digest(goal_mask), bool(is_target), geo)

        request = MarchRequest(g.traversible, goal_mask, pose, geo, cfg.planner, is_target,
                               g.known, g.goal_walls, self.last_distance_m)

        def compute():
            self.marches[mode] += 1
            start = time.monotonic()
            field = march(request, self.memo)
            self.timing['march'].add(time.monotonic() - start)
            return field

        if self.ahead is not None:
            followed = self._follow(key, request, mode)
            if followed is not None:
                return followed
        field = self.fields.get(key, g.traversible, agent_cell(pose, geo), compute)
        result = plan_from_field(field, goal_mask, pose, geo, cfg.planner, is_target)
        self.last_distance_m = result.distance_m
        return FieldPlan(result, field)

    def _follow(self, key, request: MarchRequest, mode: str):
        """Timer mode (``background_march``, ``MarchAhead``'s rule): the held field's
        step while ``key``'s field is marched in the worker: a ``FieldPlan`` when it is
        ``key``'s own (only older), a ``Followed`` when it is an earlier goal's; None:
        march in the decision."""
        held = self.ahead.follow(self.fields, key, request)
        if not self.ahead.available:
            self.get_logger().warning('the march worker failed; marching in process')
            self.ahead.close()
            self.ahead = None
        if held is None:
            return None
        if held.sent is not None:
            self.marches[mode] += 1
            self.fields.miss_reasons[f'{held.sent} (in the worker)'] += 1
        result = plan_from_field(held.field, request.goal_mask, request.pose,
                                 request.geometry, request.cfg)
        if held.key != key:
            return Followed(result, held.field)
        self.last_distance_m = result.distance_m
        return FieldPlan(result, held.field)

    def _act(self, stamp, g, pose, goal_mask, is_target: bool, mode: str, plan=None) -> None:
        if plan is None:
            plan = self._plan(g, pose, goal_mask, is_target, mode)
        result = plan.result
        self.acted_stamp = stamp
        if result.stop and not self._target_still_detected(pose):
            result = core.without_stop(result, self.params.config.planner)
        self.last_move = (pose, result.action)
        self.waypoint_steps += 1
        self.stats['actions'] += 1
        if result.stop:
            self.stats['stops'] += 1
        # the path the action follows: down the same field to the goal region
        # (the descent the field cache's check made for this field and cell, when it did)
        xy = pl.cells_to_xy(g, self.fields.path(plan.field, g.agent_cell), PATH_SPACING_CELLS) \
            if goal_mask.any() else np.zeros((0, 2))
        self.pub_plan.publish(cv.xy_to_path(xy, self.frame, stamp))
        self._publish_cmd(stamp, result.velocity.linear_mps, result.velocity.angular_rps)
        self.pub_action.publish(String(data=result.action))
        if self.log_step():
            self.get_logger().info(f'step {self.stats["actions"]}: {result.action} toward '
                                   f'{mode} ({result.distance_m:.2f} m)')

    def _target_still_detected(self, pose) -> bool:
        """The stop re-check (the in-process agent's rule: a stop needs the target on the
        current map): the newest semantic map still has a goal cell within the stop
        distance of the robot (its object cells passed the detection rule)."""
        cfg = self.params.config
        _, grid, sem = self.latest
        arrays = cv.grid_to_arrays(grid)
        smap = cv.semantic_view(sem, arrays.values, arrays.geometry,
                                self.categories).semantic_map()
        reach = cfg.planner.stop_distance_m + cfg.planner.stop_tolerance_m + \
            1.5 * smap.geometry.resolution_m
        if core.target_within(smap, self.goal, (pose.x, pose.y), reach,
                              cfg.policy.target_threshold):
            return True
        self.stats['stops_withdrawn'] = self.stats.get('stops_withdrawn', 0) + 1
        self.get_logger().info(f'stop withdrawn: no {self.goal} within {reach:.2f} m on the '
                               'newest map; looking around')
        return False

    # ------------------------------------------------------------ plan_to

    @serialized
    def on_plan_to(self, request, response):
        try:
            response.plan = self._plan_to(request)
        except Exception as exc:  # noqa: BLE001 -- a bad request gets an empty plan
            self.get_logger().warning(f'plan_to: {type(exc).__name__}: {exc}')
            response.plan = Path()
            response.plan.header.frame_id = self.frame or ''
        return response

    def _plan_to(self, request) -> Path:
        cfg = self.params.config
        if self.latest is None:
            raise cv.GridError('no map yet')
        cv.check_frame(request.goal.header.frame_id, (self.frame,), 'plan_to goal')
        if request.start.header.frame_id:
            cv.check_frame(request.start.header.frame_id, (self.frame,), 'plan_to start')
            start = cv.pose_to_pose2d(request.start.pose)
        elif len(self.poses):
            start = self._pose_at(self.poses.newest_ns)
        else:
            raise cv.PoseError('no start pose given and no odom yet')
        goal = cv.pose_to_pose2d(request.goal.pose)
        arrays = cv.grid_to_arrays(self.latest[1])
        g = self._grids(arrays.values, arrays.geometry, start)
        mask = pl.disk_mask(g.geometry, (goal.x, goal.y), max(float(request.tolerance), 0.0))
        return cv.xy_to_path(pl.full_path(g, mask, cfg.planner), self.frame)

    def close(self) -> None:
        if self.ahead is not None:
            self.ahead.close()
        s = self.stats
        self.get_logger().info(
            f"summary: {s['actions']} actions ({s['stops']} stop), {s['imagine_calls']} imagine "
            f"calls ({s['imagine_failed']} without a result, {s['waypoints_forbidden']} "
            f"published waypoints inside invalid areas, {s['waypoints_never_reachable']} "
            f"waypoints never reachable), {sum(self.marches.values())} distance fields "
            f"marched ({_counts(self.marches)}; this episode: {self.fields.hits} reused, "
            f"marched for {_counts(self.fields.miss_reasons)}), "
            f'{self.input_errors.total()} bad messages dropped; '
            + '; '.join(f'{name}: {d.summary()}' for name, d in self.timing.items()))


def _counts(counter) -> str:
    """'3 frontier, 1 target' (most first; 'none' when empty)."""
    return ', '.join(f'{n} {what}' for what, n in counter.most_common()) or 'none'


def main(args=None):
    return spin_node(PlannerNode, args, threads=2, events=True)


if __name__ == '__main__':
    sys.exit(main())
