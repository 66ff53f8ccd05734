"""mapping_node: RGB-D frames + camera pose -> the accumulated colour cloud ``cloud``.

Subscribes ``rgb/image`` (rgb8/bgr8/rgba8/bgra8/mono8/...), ``depth/image`` (32FC1 m,
16UC1 or mono16 mm), ``camera_info``, and ``odom`` (nav_msgs/Odometry, pose_source 'odom')
or ``camera_pose`` (geometry_msgs/PoseStamped of the optical frame, pose_source 'pose').
rgb, depth and camera_info are matched by approximate time (``sync_slop_s``); the pose at
the image stamp is interpolated from a buffer of poses (``pose_max_age_s``). Publishes
``cloud`` (sensor_msgs/PointCloud2, x/y/z/rgb[/label], in the poses' frame unless
``fixed_frame`` says otherwise, stamp of the newest integrated frame). The maths is
``PointCloudMapper``; the time handling is ``goal_core.timesync``.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from goal_core.extrinsics import base_to_optical
from goal_core.timesync import ApproximateSync, PoseBuffer, StampWatch
from goal_ros import convert as cv
from goal_ros import core
from goal_ros.config import MappingNodeConfig
from goal_ros.nodes.common import (CAMERA_PUB_QOS, WHOLE_CLOUD_QOS, AdaptiveSubscription,
                                   Every, InputErrors, guarded, spin_node)
from goal_ros.params import ConfigParameters

RANGES = {'publish_period_s': (0.0, 3600.0), 'sync_queue': (1, 1000),
          'max_published_points': (0, 100_000_000), 'sync_slop_s': (0.0, 10.0),
          'pose_max_age_s': (0.0, 60.0), 'max_image_pixels': (1, 100_000_000),
          'full_cloud_every': (1, 100_000)}
RUNTIME = ('publish_period_s', 'max_published_points', 'sync_slop_s', 'pose_max_age_s')
NS = 1_000_000_000


class MappingNode(Node):
    def __init__(self, **kwargs):
        super().__init__('mapping_node', **kwargs)
        self.input_errors = InputErrors(self.get_logger())
        self.params = ConfigParameters(self, MappingNodeConfig(), RANGES, RUNTIME,
                                       on_change=self._on_params)
        cfg = self.params.config
        if cfg.pose_source not in ('odom', 'pose'):
            raise SystemExit(f"pose_source must be 'odom' or 'pose', got {cfg.pose_source!r}")
        try:
            self.t_base_optical = base_to_optical(cfg.camera_xyz_m, cfg.camera_rpy_deg)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
        mapping = cfg.mapping
        if cfg.use_label_image and not mapping.n_label_classes:
            from dataclasses import replace
            from goal_core.perception.labels import NUM_CLASSES
            mapping = replace(mapping, n_label_classes=NUM_CLASSES)
        self.mapper = core.make_mapper(mapping)
        self.frames = 0
        self.log_cloud = Every(10.0)
        self.skipped = 0
        self.resets = 0
        self.no_pose = 0
        self.last_publish = -math.inf
        self.last_integrated = None
        self.last_cloud = None
        self.pose_frame = cfg.fixed_frame or None
        slots = ('rgb', 'depth', 'info') + (('labels',) if cfg.use_label_image else ())
        self.sync = ApproximateSync(slots, int(cfg.sync_slop_s * NS), cfg.sync_queue)
        self.poses = PoseBuffer(int(cfg.pose_max_age_s * NS))
        self.watch = StampWatch()
        self.waiting = deque()          # matched frames waiting for a pose
        self.pub = self.create_publisher(PointCloud2, 'goal/cloud', WHOLE_CLOUD_QOS)
        self.pub_updates = self.create_publisher(PointCloud2, 'goal/cloud/updates',
                                                 CAMERA_PUB_QOS)
        self.since_full = 0
        mode = cfg.input_qos
        self.inputs = [AdaptiveSubscription(self, Image, 'rgb/image', self.on_rgb, mode),
                       AdaptiveSubscription(self, Image, 'depth/image', self.on_depth, mode),
                       AdaptiveSubscription(self, CameraInfo, 'camera_info', self.on_info,
                                            mode)]
        if cfg.use_label_image:
            self.inputs.append(AdaptiveSubscription(self, Image, 'labels/image',
                                                    self.on_labels, mode))
        if cfg.pose_source == 'odom':
            self.inputs.append(AdaptiveSubscription(self, Odometry, 'odom', self.on_odom, mode))
        else:
            self.inputs.append(AdaptiveSubscription(self, PoseStamped, 'camera_pose',
                                                    self.on_pose, mode))
        self.create_subscription(Clock, '/clock', self.on_clock, qos_profile_sensor_data)
        self.get_logger().info(
            f'mapping: pose from {cfg.pose_source}, cloud in '
            f'{cfg.fixed_frame or "the poses frame"}, rgb/depth/camera_info within '
            f'{cfg.sync_slop_s * 1e3:.0f} ms, poses interpolated (max age '
            f'{cfg.pose_max_age_s * 1e3:.0f} ms)')

    def _on_params(self, cfg) -> None:
        self.sync.slop_ns = int(cfg.sync_slop_s * NS)
        self.poses.max_age_ns = int(cfg.pose_max_age_s * NS)

    # ------------------------------------------------------------ time

    def _stamp(self, topic: str, msg) -> int:
        """The message stamp; resets the map when this topic's own stamps jump back."""
        stamp = cv.stamp_to_ns(msg.header.stamp)
        if self.watch.jumped_back(topic, stamp):
            self.reset(f'{topic} stamps jumped back')
        return stamp

    def reset(self, why: str) -> None:
        self.get_logger().info(f'{why}: new episode or bag loop; map reset')
        self.resets += 1
        self.mapper.reset()
        self.sync.reset()
        self.poses.reset()
        self.waiting.clear()
        self.last_publish = -math.inf
        self.last_integrated = None
        self.last_cloud = None

    @guarded('/clock')
    def on_clock(self, msg: Clock) -> None:
        t = cv.stamp_to_ns(msg.clock)
        if self.watch.jumped_back('/clock', t):
            self.reset('/clock jumped back')

    # ------------------------------------------------------------ inputs

    def _image(self, slot: str, topic: str, msg) -> None:
        stamp = self._stamp(topic, msg)
        if msg.width * msg.height > self.params.config.max_image_pixels:
            raise cv.ImageError(f'{msg.width}x{msg.height} image is larger than '
                                f'max_image_pixels {self.params.config.max_image_pixels}')
        match = self.sync.add(slot, stamp, msg)
        if match is not None:
            self.waiting.append(match)
            while len(self.waiting) > self.params.config.sync_queue:
                self.waiting.popleft()
                self.no_pose += 1
            self._drain()

    # Each message is validated on arrival (a view, no copy), so a bad one is reported
    # under its own topic; the conversion itself waits until the frame is matched.

    @guarded('rgb/image')
    def on_rgb(self, msg: Image) -> None:
        cv.check_color_image(msg)
        self._image('rgb', 'rgb/image', msg)

    @guarded('depth/image')
    def on_depth(self, msg: Image) -> None:
        cv.check_depth_image(msg)
        self._image('depth', 'depth/image', msg)

    @guarded('camera_info')
    def on_info(self, msg: CameraInfo) -> None:
        cv.camera_info_to_intrinsics(msg)
        self._image('info', 'camera_info', msg)

    @guarded('labels/image')
    def on_labels(self, msg: Image) -> None:
        cv.image_to_array(msg, ('16SC1',))
        self._image('labels', 'labels/image', msg)

    def _check_pose_frame(self, frame: str, topic: str) -> None:
        if not frame:
            raise cv.FrameError(f'{topic}: empty header.frame_id')
        if self.pose_frame is None:
            self.pose_frame = frame
            self.get_logger().info(f'cloud frame: {frame} (the frame of {topic})')
        elif frame != self.pose_frame:
            what = 'fixed_frame' if self.params.config.fixed_frame else f'the first {topic}'
            raise cv.FrameError(f'{topic}: frame_id {frame!r} is not {self.pose_frame!r} '
                                f'({what}); without tf2 every pose must be in one frame')

    @guarded('odom')
    def on_odom(self, msg: Odometry) -> None:
        self._check_pose_frame(msg.header.frame_id, 'odom')
        base = cv.odometry_to_pose2d(msg)
        stamp = self._stamp('odom', msg)            # only a valid message may reset
        self.poses.add(stamp, base.matrix() @ self.t_base_optical)
        self._drain()

    @guarded('camera_pose')
    def on_pose(self, msg: PoseStamped) -> None:
        self._check_pose_frame(msg.header.frame_id, 'camera_pose')
        t = cv.pose_to_matrix(msg.pose)
        self.poses.add(self._stamp('camera_pose', msg), t)
        self._drain()

    # ------------------------------------------------------------ integrating

    def _drain(self) -> None:
        """Integrate the matched frames whose pose is known, oldest first."""
        while self.waiting:
            match = self.waiting[0]
            look = self.poses.lookup(match.stamp_ns)
            if look.status == 'waiting':
                return
            self.waiting.popleft()
            if not look.ok:
                self.no_pose += 1
                self.get_logger().warning(
                    f'no pose within {self.poses.max_age_ns / 1e6:.0f} ms of a frame '
                    f'({look.status}); frame dropped', throttle_duration_sec=5.0)
                continue
            try:
                self._integrate(match, look.matrix)
            except cv.ConversionError as exc:
                self.input_errors.report('rgb/depth/camera_info', exc)

    def _check_frames(self, rgb, depth, info) -> None:
        want = self.params.config.camera_frame
        frames = {'rgb/image': rgb.header.frame_id, 'depth/image': depth.header.frame_id,
                  'camera_info': info.header.frame_id}
        if want and any(f != want for f in frames.values()):
            raise cv.FrameError(f'camera frames {frames} must all be camera_frame {want!r}')
        if len(set(frames.values())) > 1:
            raise cv.FrameError(
                f'rgb, depth and camera_info are in different frames {frames}: the depth must '
                'be registered to the colour camera (RealSense: align_depth.enable:=true and '
                'remap depth/image to .../aligned_depth_to_color/image_raw)')

    def _integrate(self, match, t_fixed_optical) -> None:
        cfg = self.params.config
        rgb_msg, depth_msg, info_msg = match.values[:3]
        labels_msg = match.values[3] if len(match.values) > 3 else None
        self._check_frames(rgb_msg, depth_msg, info_msg)
        intr = cv.camera_info_to_intrinsics(info_msg)
        rgb = cv.image_to_rgb(rgb_msg)
        depth = cv.image_to_depth_m(depth_msg)
        if rgb.shape[:2] != depth.shape:
            raise cv.ImageError(f'rgb {rgb.shape[:2]} and depth {depth.shape} sizes differ')
        if depth.shape != (intr.height, intr.width):
            raise cv.CameraInfoError(f'camera_info is {intr.width}x{intr.height}, images are '
                                     f'{depth.shape[1]}x{depth.shape[0]}')
        labels = None
        if labels_msg is not None:
            labels = cv.image_to_array(labels_msg, ('16SC1',)).astype(np.int64)
            if labels.shape != depth.shape:
                raise cv.ImageError(f'labels {labels.shape} and depth {depth.shape} sizes '
                                    'differ')
        result = self.mapper.integrate(rgb, depth, intr, t_fixed_optical, labels=labels)
        self.frames += 1
        self.last_integrated = match.stamp_ns
        if result.skipped:
            self.skipped += 1
            self.get_logger().warning(f'frame skipped: {result.skipped_reason}',
                                      throttle_duration_sec=5.0)
        self._publish(rgb_msg.header.stamp, bool(result.skipped))

    def _publish(self, stamp, skipped: bool = False) -> None:
        """The whole cloud on ``goal/cloud`` (every frame, or every ``full_cloud_every``-th
        with ``incremental_cloud``), else this frame's new/changed voxels on
        ``goal/cloud/updates``."""
        cfg = self.params.config
        full = (not cfg.incremental_cloud or self.last_cloud is None
                or self.since_full + 1 >= cfg.full_cloud_every)
        if not full:
            # a skipped frame changed nothing, but its (empty) update still carries its stamp
            rows = np.zeros(0, np.int64) if skipped else core.changed_voxels(self.mapper)
            points, colors = core.cloud_rows(self.mapper, rows)
            labels = core.cloud_labels(self.mapper, rows) if cfg.use_label_image else None
            self.since_full += 1
            self.last_cloud = (self.pub_updates, cv.arrays_to_cloud(
                points, self.pose_frame, stamp, colors=colors, labels=labels))
            self.pub_updates.publish(self.last_cloud[1])
            return
        now = time.monotonic()
        if now - self.last_publish < cfg.publish_period_s:
            return
        points, colors = self.mapper.cloud()
        labels = core.cloud_labels(self.mapper) if cfg.use_label_image else None
        self.last_publish = now
        self.since_full = 0
        if cfg.max_published_points and len(points) > cfg.max_published_points:
            keep = np.linspace(0, len(points) - 1, cfg.max_published_points).astype(np.int64)
            points, colors = points[keep], colors[keep]
            labels = None if labels is None else labels[keep]
        self.last_cloud = (self.pub, cv.arrays_to_cloud(points, self.pose_frame, stamp,
                                                        colors=colors, labels=labels))
        self.pub.publish(self.last_cloud[1])
        if self.log_cloud():
            self.get_logger().info(f'frame {self.frames}: cloud of {len(points)} points')

    def close(self) -> None:
        c = self.sync.counts
        self.get_logger().info(
            f'summary: integrated {self.frames} RGB-D frames ({self.skipped} skipped), cloud of '
            f'{len(self.mapper)} voxels; sync: {c.matched} matched, {c.unmatched} unmatched, '
            f'{c.late} late, {c.duplicates} duplicates, {self.no_pose} without a pose; '
            f'{self.resets} resets, {self.input_errors.total()} bad messages dropped')


def main(args=None):
    return spin_node(MappingNode, args, events=True)


if __name__ == '__main__':
    sys.exit(main())
