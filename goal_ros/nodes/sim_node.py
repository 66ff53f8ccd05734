"""sim_node: the procedural world (``goal_core.world``) as a robot on ROS topics.

Per step it publishes ``rgb/image`` (rgb8), ``depth/image`` (32FC1 or 16UC1),
``camera_info``, ``odom`` (nav_msgs/Odometry, odom -> base_link) and ``/clock``, all with
the same stamp, then waits for one ``action`` (std_msgs/String) or ``cmd_vel``
(geometry_msgs/Twist or TwistStamped) and executes it; without one for
``republish_period_s`` it re-sends the same frame (a lost frame is replaced). Each episode is announced on ``goal_category``
(latched) and its result (JSON: success, SPL, distance to success) goes to
``episode/result``. Every episode's clock restarts, so the other nodes see time go
backwards and reset, as they do when a bag loops.
"""

from __future__ import annotations

import json
import math
import sys
import time

from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, QoSCompatibility, QoSProfile, ReliabilityPolicy,
                       qos_check_compatible)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

from goal_core.atomic import atomic_write_json
from goal_ros import convert as cv
from goal_ros import sim_world
from goal_ros.config import SimNodeConfig
from goal_ros.nodes.common import (CAMERA_PUB_QOS, LATCHED_QOS, RELIABLE_QOS, InputErrors,
                                   guarded, spin_node, steady_timer)
from goal_ros.params import ConfigParameters

RANGES = {'n_episodes': (0, 1_000_000), 'max_steps': (1, 100_000), 'width': (8, 4096),
          'height': (8, 4096), 'hfov_deg': (1.0, 179.0), 'action_timeout_s': (0.1, 3600.0),
          'step_period_s': (0.001, 60.0), 'episode_gap_s': (0.0, 60.0),
          'republish_period_s': (0.05, 3600.0),
          'success_distance_m': (0.0, 100.0)}
RESULTS_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
EPISODE_START_NS = 1_000_000_000
RETRY_NS = 1_000_000


class SimNode(Node):
    def __init__(self, **kwargs):
        super().__init__('sim_node', **kwargs)
        self.input_errors = InputErrors(self.get_logger())
        self.params = ConfigParameters(self, SimNodeConfig(), RANGES)
        cfg = self.params.config
        if cfg.depth_encoding not in ('32FC1', '16UC1'):
            raise SystemExit(f'depth_encoding must be 32FC1 or 16UC1, got {cfg.depth_encoding!r}')
        if cfg.command_source not in ('action', 'cmd_vel', 'cmd_vel_stamped'):
            raise SystemExit("command_source must be 'action', 'cmd_vel' or 'cmd_vel_stamped', "
                             f'got {cfg.command_source!r}')
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('use_sim_time is true, but sim_node is the /clock source: '
                                      'it runs on wall time and publishes /clock itself')
        self.scene = sim_world.load_scene(cfg.house, cfg.house_side_m)
        self.gt = sim_world.ground_truth(self.scene)
        n = cfg.n_episodes or 1000
        self.episodes = sim_world.sample_episodes(self.scene, self.gt, n, cfg.episode_seed,
                                                  cfg.target)
        if not self.episodes:
            raise SystemExit(f'house {cfg.house!r} has no reachable target for an episode')
        self.sim = sim_world.make_sim(self.scene, cfg.width, cfg.height, cfg.hfov_deg,
                                      cfg.max_steps)
        self.intrinsics = self.sim.camera_cfg.intrinsics
        self.results = []
        self.index = -1
        self.state = 'next'
        self.command = None
        self.retries = 0
        self.republished = 0
        self.frame_msgs = []
        self.t_state = self.t_sent = time.monotonic()
        self.pub_rgb = self.create_publisher(Image, 'rgb/image', CAMERA_PUB_QOS)
        self.pub_depth = self.create_publisher(Image, 'depth/image', CAMERA_PUB_QOS)
        self.pub_info = self.create_publisher(CameraInfo, 'camera_info', CAMERA_PUB_QOS)
        self.pub_odom = self.create_publisher(Odometry, 'odom', CAMERA_PUB_QOS)
        self.pub_labels = self.create_publisher(Image, 'labels/image', CAMERA_PUB_QOS) \
            if cfg.publish_labels else None
        self.pub_clock = self.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.pub_goal = self.create_publisher(String, 'goal_category', LATCHED_QOS)
        self.pub_result = self.create_publisher(String, 'episode/result', RESULTS_QOS)
        self.sensor_pubs = [p for p in (self.pub_rgb, self.pub_depth, self.pub_info,
                                        self.pub_odom, self.pub_labels) if p is not None]
        if cfg.command_source == 'action':
            self.create_subscription(String, 'action', self.on_action, RELIABLE_QOS)
        elif cfg.command_source == 'cmd_vel':
            self.create_subscription(Twist, 'cmd_vel', self.on_cmd_vel, RELIABLE_QOS)
        else:
            self.create_subscription(TwistStamped, 'cmd_vel', self.on_cmd_vel_stamped,
                                     RELIABLE_QOS)
        steady_timer(self, 0.02, self.tick)
        self.get_logger().info(f'house {cfg.house}: {self.scene.width_m:.1f} x '
                               f'{self.scene.depth_m:.1f} m, {len(self.scene.objects)} objects; '
                               f'{len(self.episodes)} episode(s) ready')

    # ------------------------------------------------------------ commands

    @guarded('action')
    def on_action(self, msg: String) -> None:
        from goal_core.embodiment import ACTIONS
        name = msg.data.strip()
        if name not in ACTIONS:
            raise ValueError(f'unknown action {name!r}; known: {", ".join(ACTIONS)}')
        self.command = name

    @guarded('cmd_vel')
    def on_cmd_vel_stamped(self, msg: TwistStamped) -> None:
        self._velocity(msg.twist)

    @guarded('cmd_vel')
    def on_cmd_vel(self, msg: Twist) -> None:
        self._velocity(msg)

    def _velocity(self, msg: Twist) -> None:
        v, w = msg.linear.x, msg.angular.z
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError(f'cmd_vel is not finite: linear.x={v}, angular.z={w}')
        if abs(w) > 0.2 and abs(w) >= abs(v):
            self.command = 'turn_left' if w > 0 else 'turn_right'
        elif v > 0.02:
            self.command = 'move_forward'
        else:
            self.command = 'stop'

    # ------------------------------------------------------------ the loop
    # (a steady-clock timer: with use_sim_time the node clock would wait for /clock, which
    # this node itself publishes)

    @guarded('sim step')
    def tick(self) -> None:
        cfg = self.params.config
        now = time.monotonic()
        if self.state == 'next':
            self._start_next()
        elif self.state == 'gap' and now - self.t_state >= cfg.episode_gap_s and \
                self._subscribers_ready():
            self.command = None
            self._publish_frame()
            self.state = 'wait'
        elif self.state == 'wait':
            if self.command is not None:
                self._execute(self.command)
            elif now - self.t_state > cfg.action_timeout_s:
                self.retries += 1
                self.get_logger().warning(f'no action for {cfg.action_timeout_s} s; '
                                          're-publishing the frame with a new stamp')
                self._publish_frame()
            elif now - self.t_sent > cfg.republish_period_s and self.frame_msgs:
                # Same stamp: a node that has this frame ignores the copy; one that lost a
                # part of it (a best-effort reader) completes it.
                self.republished += 1
                self._send(self.frame_msgs)

    def _subscribers_ready(self) -> bool:
        """May the episode's first frame go out? At least one rgb subscriber; with
        ``wait_for_nodes``, also each named node on every camera and odometry topic, and every
        QoS-compatible subscriber in the graph matched to this publisher (a frame sent before
        a reader is matched never reaches it)."""
        if self.pub_rgb.get_subscription_count() == 0:
            return False
        need = set(self.params.config.wait_for_nodes)
        if not need:
            return True
        for pub in self.sensor_pubs:
            infos = self.get_subscriptions_info_by_topic(pub.topic_name)
            missing = need - {i.node_name for i in infos}
            readers = sum(qos_check_compatible(pub.qos_profile, i.qos_profile)[0]
                          != QoSCompatibility.ERROR for i in infos)
            if missing or pub.get_subscription_count() < readers:
                self.get_logger().info(
                    f'waiting for {", ".join(sorted(missing)) or "matching"} on '
                    f'{pub.topic_name} before the first frame', throttle_duration_sec=5)
                return False
        return True

    def _start_next(self) -> None:
        cfg = self.params.config
        self.index += 1
        if (cfg.n_episodes and self.index >= cfg.n_episodes) or self.index >= len(self.episodes):
            self.state = 'done'
            self._summary()
            if cfg.exit_when_done:
                raise SystemExit(0)
            return
        ep = self.episodes[self.index]
        self.sim.reset(ep.start)
        self.retries = 0
        self.t_wall = time.monotonic()
        self.pub_goal.publish(String(data=ep.target))
        self.get_logger().info(f'episode {ep.episode_id}: find {ep.target} '
                               f'({ep.geodesic_m:.1f} m away)')
        self.state = 'gap'
        self.t_state = time.monotonic()

    def _stamp_ns(self) -> int:
        cfg = self.params.config
        return (EPISODE_START_NS + int(self.sim.state.steps * cfg.step_period_s * 1e9)
                + self.retries * RETRY_NS)

    def _publish_frame(self) -> None:
        cfg = self.params.config
        stamp = cv.ns_to_stamp(self._stamp_ns())
        frame = self.sim.observe()
        msgs = [(self.pub_clock, Clock(clock=stamp)),
                (self.pub_info, cv.intrinsics_to_camera_info(self.intrinsics, cfg.camera_frame,
                                                             stamp)),
                (self.pub_odom, cv.pose2d_to_odometry(self.sim.pose, cfg.odom_frame,
                                                      cfg.base_frame, stamp)),
                (self.pub_depth, cv.depth_m_to_image(frame.depth_m, cfg.depth_encoding,
                                                     cfg.camera_frame, stamp))]
        if self.pub_labels is not None:
            msgs.append((self.pub_labels, cv.array_to_image(frame.labels.astype('int16'),
                                                            '16SC1', cfg.camera_frame, stamp)))
        msgs.append((self.pub_rgb, cv.array_to_image(frame.rgb, 'rgb8', cfg.camera_frame,
                                                     stamp)))
        self.frame_msgs = msgs
        self._send(msgs)
        self.t_state = time.monotonic()

    def _send(self, msgs) -> None:
        for pub, msg in msgs:
            pub.publish(msg)
        self.t_sent = time.monotonic()

    def _execute(self, action: str) -> None:
        self.command = None
        self.frame_msgs = []
        self.sim.step(action)
        st = self.sim.state
        if action == 'stop' or st.steps >= self.params.config.max_steps:
            self._finish(action == 'stop')
        else:
            self._publish_frame()

    def _finish(self, stopped: bool) -> None:
        cfg = self.params.config
        ep = self.episodes[self.index]
        st = self.sim.state
        dts = sim_world.distance_to_target(self.gt, ep.target, (st.pose.x, st.pose.y),
                                           cfg.success_distance_m)
        success = bool(stopped and dts <= 0.0)
        geo = max(ep.geodesic_m, 1e-6)
        spl = float(success) * geo / max(st.path_length_m, geo)
        result = {'episode_id': ep.episode_id, 'target': ep.target, 'success': success,
                  'spl': spl, 'dts_m': dts, 'stopped': stopped, 'steps': st.steps,
                  'path_length_m': st.path_length_m, 'geodesic_m': ep.geodesic_m,
                  'collisions': st.collisions, 'wall_s': time.monotonic() - self.t_wall}
        self.results.append(result)
        self.pub_result.publish(String(data=json.dumps(result)))
        self.get_logger().info(f'episode {ep.episode_id} done: success={success} '
                               f'spl={spl:.2f} dts={dts:.2f} m steps={st.steps}')
        if cfg.results_path:
            atomic_write_json(cfg.results_path, self.results)
        self.state = 'next'

    def _summary(self) -> None:
        n = len(self.results)
        if n:
            sr = sum(r['success'] for r in self.results) / n
            spl = sum(r['spl'] for r in self.results) / n
            dts = sum(r['dts_m'] for r in self.results) / n
            self.get_logger().info(f'all {n} episodes done: SR {sr:.2f} SPL {spl:.2f} '
                                   f'DTS {dts:.2f} m')


    def close(self) -> None:
        n = len(self.results)
        ok = sum(r['success'] for r in self.results)
        self.get_logger().info(f'summary: {n} episode(s) finished, {ok} successful, '
                               f'{self.republished} frame copies re-sent, {self.retries} '
                               'frames re-stamped after the action timeout')


def main(args=None):
    return spin_node(SimNode, args)


if __name__ == '__main__':
    sys.exit(main())
