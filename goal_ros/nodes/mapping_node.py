"""mapping_node: RGB-D frames + camera pose -> the accumulated colour cloud ``cloud``.

Subscribes ``rgb/image`` (rgb8/bgr8/mono8), ``depth/image`` (32FC1 m or 16UC1 mm),
``camera_info``, and ``odom`` (nav_msgs/Odometry, pose_source 'odom') or ``camera_pose``
(geometry_msgs/PoseStamped of the optical frame in map, pose_source 'pose'); frames are
matched by exact ``header.stamp``. Publishes ``cloud`` (sensor_msgs/PointCloud2, map frame,
x/y/z/rgb, stamp of the newest integrated frame). The maths is ``PointCloudMapper``.
"""

from __future__ import annotations

import math
import time

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image, PointCloud2

from goal_core.geometry import camera_pose_from_base
from goal_ros import convert as cv
from goal_ros import core
from goal_ros.config import MappingNodeConfig
from goal_ros.nodes.common import (CAMERA_PUB_QOS, InputErrors, StampSync, guarded,
                                   input_qos, spin_node)
from goal_ros.params import ConfigParameters

RANGES = {'publish_period_s': (0.0, 3600.0), 'camera_height_m': (0.0, 10.0),
          'camera_tilt_deg': (-90.0, 90.0), 'sync_queue': (1, 1000),
          'max_published_points': (0, 100_000_000)}
RUNTIME = ('publish_period_s', 'max_published_points')


class MappingNode(Node):
    def __init__(self, **kwargs):
        super().__init__('mapping_node', **kwargs)
        self.input_errors = InputErrors(self.get_logger())
        self.params = ConfigParameters(self, MappingNodeConfig(), RANGES, RUNTIME)
        cfg = self.params.config
        if cfg.pose_source not in ('odom', 'pose'):
            raise SystemExit(f"pose_source must be 'odom' or 'pose', got {cfg.pose_source!r}")
        mapping = cfg.mapping
        if cfg.use_label_image and not mapping.n_label_classes:
            from dataclasses import replace
            from goal_core.perception.labels import NUM_CLASSES
            mapping = replace(mapping, n_label_classes=NUM_CLASSES)
        self.mapper = core.make_mapper(mapping)
        self.intrinsics = None
        self.waiting = None
        self.frames = 0
        self.skipped = 0
        self.last_publish = -math.inf
        self.last_stamp = -1
        slots = ('rgb', 'depth', 'pose') + (('labels',) if cfg.use_label_image else ())
        self.sync = StampSync(slots, cfg.sync_queue)
        qos = input_qos(cfg.input_qos)
        self.pub = self.create_publisher(PointCloud2, 'cloud', CAMERA_PUB_QOS)
        self.create_subscription(Image, 'rgb/image', self.on_rgb, qos)
        self.create_subscription(Image, 'depth/image', self.on_depth, qos)
        self.create_subscription(CameraInfo, 'camera_info', self.on_info, qos)
        if cfg.use_label_image:
            self.create_subscription(Image, 'labels/image', self.on_labels, qos)
        if cfg.pose_source == 'odom':
            self.create_subscription(Odometry, 'odom', self.on_odom, qos)
        else:
            self.create_subscription(PoseStamped, 'camera_pose', self.on_pose, qos)
        self.get_logger().info(f'mapping: pose from {cfg.pose_source}, cloud in {cfg.map_frame}')

    @guarded('camera_info')
    def on_info(self, msg: CameraInfo) -> None:
        self.intrinsics = cv.camera_info_to_intrinsics(msg)
        if self.waiting is not None:      # a frame that came before its camera_info
            frame, self.waiting = self.waiting, None
            self._integrate(*frame)

    @guarded('rgb/image')
    def on_rgb(self, msg: Image) -> None:
        rgb = cv.image_to_rgb(msg)
        self._add('rgb', msg, rgb)

    @guarded('depth/image')
    def on_depth(self, msg: Image) -> None:
        depth = cv.image_to_depth_m(msg)
        self._add('depth', msg, depth)

    @guarded('labels/image')
    def on_labels(self, msg: Image) -> None:
        self._add('labels', msg, cv.image_to_array(msg, ('16SC1',)).astype(np.int64))

    @guarded('odom')
    def on_odom(self, msg: Odometry) -> None:
        cfg = self.params.config
        cv.check_frame(msg.header.frame_id, cfg.pose_frames, 'odom')
        base = cv.odometry_to_pose2d(msg)
        T = camera_pose_from_base(base, cfg.camera_height_m, math.radians(cfg.camera_tilt_deg))
        self._add('pose', msg, T)

    @guarded('camera_pose')
    def on_pose(self, msg: PoseStamped) -> None:
        cv.check_frame(msg.header.frame_id, self.params.config.pose_frames, 'camera_pose')
        self._add('pose', msg, cv.pose_to_matrix(msg.pose))

    def _add(self, slot, msg, value) -> None:
        stamp = cv.stamp_to_ns(msg.header.stamp)
        if stamp < self.last_stamp:
            self.get_logger().info('time went backwards: new episode or bag loop; map reset')
            self.mapper.reset()
            self.sync.reset()
            self.last_publish = -math.inf
        self.last_stamp = max(stamp, self.last_stamp) if stamp >= self.last_stamp else stamp
        msg_value = _Stamped(msg.header, value)
        done = self.sync.add(slot, msg_value)
        if done is not None:
            self._integrate(*done)

    def _integrate(self, rgb, depth, pose, labels=None) -> None:
        if self.intrinsics is None:
            self.get_logger().warning('no camera_info yet; holding the newest frame',
                                      throttle_duration_sec=5.0)
            self.waiting = (rgb, depth, pose, labels)
            return
        if rgb.value.shape[:2] != depth.value.shape:
            raise cv.ImageError(f'rgb {rgb.value.shape[:2]} and depth {depth.value.shape} '
                                'sizes differ')
        if depth.value.shape != (self.intrinsics.height, self.intrinsics.width):
            raise cv.CameraInfoError(f'camera_info is {self.intrinsics.width}x'
                                     f'{self.intrinsics.height}, images are '
                                     f'{depth.value.shape[1]}x{depth.value.shape[0]}')
        if labels is not None and labels.value.shape != depth.value.shape:
            raise cv.ImageError(f'labels {labels.value.shape} and depth {depth.value.shape} '
                                'sizes differ')
        result = self.mapper.integrate(rgb.value, depth.value, self.intrinsics, pose.value,
                                       labels=None if labels is None else labels.value)
        self.frames += 1
        if result.skipped:
            self.skipped += 1
            self.get_logger().warning(f'frame skipped: {result.skipped_reason}',
                                      throttle_duration_sec=5.0)
        self._publish(depth.header)

    def _publish(self, header) -> None:
        cfg = self.params.config
        now = time.monotonic()
        if now - self.last_publish < cfg.publish_period_s:
            return
        self.last_publish = now
        points, colors = self.mapper.cloud()
        labels = core.cloud_labels(self.mapper) if cfg.use_label_image else None
        if cfg.max_published_points and len(points) > cfg.max_published_points:
            keep = np.linspace(0, len(points) - 1, cfg.max_published_points).astype(np.int64)
            points, colors = points[keep], colors[keep]
            labels = None if labels is None else labels[keep]
        self.pub.publish(cv.arrays_to_cloud(points, cfg.map_frame, header.stamp, colors=colors,
                                            labels=labels))
        self.get_logger().info(f'frame {self.frames}: cloud of {len(points)} points',
                               throttle_duration_sec=10.0)


    def close(self) -> None:
        self.get_logger().info(
            f'summary: integrated {self.frames} RGB-D frames ({self.skipped} skipped), cloud of '
            f'{len(self.mapper)} voxels, {self.input_errors.total()} bad messages dropped')


class _Stamped:
    """A converted payload that keeps its message header (for ``StampSync``)."""

    __slots__ = ('header', 'value')

    def __init__(self, header, value):
        self.header = header
        self.value = value


def main(args=None):
    return spin_node(MappingNode, args)


if __name__ == '__main__':
    main()
