"""A bag as another tool writes it: a bare MCAP file (the ``mcap`` library, zstd chunks, ros2msg
schemas, CDR) of a RealSense D435 on a diff-drive base turning in a 5 x 4 m room.

Topics and encodings follow realsense-ros 4.x: ``/camera/camera/color/image_raw`` (rgb8),
``/camera/camera/aligned_depth_to_color/image_raw`` (16UC1 mm, 0 = invalid; or 32FC1 m with
NaN), ``/camera/camera/color/camera_info``, and ``/odom`` (nav_msgs/Odometry, odom ->
base_link). Timing as on a robot: the camera runs at 30 Hz and each message is logged 40 ms
after its stamp (exposure + USB); the aligned depth carries a stamp 3 ms after the colour's;
odometry runs at 50 Hz on its own clock phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOM_X = (-2.5, 2.5)        # walls of the room in odom (the robot starts at the origin)
ROOM_Y = (-2.0, 2.0)
CEILING_M = 2.5
CAMERA_XYZ = (0.12, 0.0, 0.25)      # = config/robots/realsense_d435_diffdrive.yaml
CAMERA_RPY_DEG = (0.0, 5.0, 0.0)
TOPICS = {
    'rgb': '/camera/camera/color/image_raw',
    'depth': '/camera/camera/aligned_depth_to_color/image_raw',
    'info': '/camera/camera/color/camera_info',
    'odom': '/odom',
}
T0_NS = 1_700_000_000_000_000_000


@dataclass
class BagSpec:
    duration_s: float = 4.0
    turn_rps: float = 2 * math.pi / 4.0
    camera_hz: float = 30.0
    odom_hz: float = 50.0
    latency_s: float = 0.040
    width: int = 160
    height: int = 120
    depth_encoding: str = '16UC1'


def base_pose(t_s: float, spec: BagSpec):
    """(x, y, yaw) of base_link in odom at ``t_s`` seconds: turning in place with a slow
    forward creep."""
    yaw = spec.turn_rps * t_s
    return 0.1 * math.sin(yaw / 2), 0.0, yaw


def intrinsics(spec: BagSpec):
    fx = fy = spec.width / (2 * math.tan(math.radians(60.0) / 2))
    return fx, fy, (spec.width - 1) / 2, (spec.height - 1) / 2


def render(t_s: float, spec: BagSpec):
    """(rgb uint8 (H, W, 3), depth metres float32 (H, W)) seen by the camera at ``t_s``."""
    from goal_core.extrinsics import base_to_optical
    from goal_core.geometry import Pose2D
    x, y, yaw = base_pose(t_s, spec)
    t = Pose2D(x, y, yaw).matrix() @ base_to_optical(CAMERA_XYZ, CAMERA_RPY_DEG)
    fx, fy, cx, cy = intrinsics(spec)
    u, v = np.meshgrid(np.arange(spec.width), np.arange(spec.height))
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u, float)], -1)   # optical
    d = rays @ t[:3, :3].T
    o = t[:3, 3]
    best = np.full(u.shape, np.inf)
    surface = np.zeros(u.shape, np.int64)
    planes = [(0, ROOM_X[0], 1), (0, ROOM_X[1], 1), (1, ROOM_Y[0], 2), (1, ROOM_Y[1], 2),
              (2, 0.0, 3), (2, CEILING_M, 4)]
    with np.errstate(divide='ignore', invalid='ignore'):
        for axis, value, kind in planes:
            s = (value - o[axis]) / d[..., axis]
            hit = (s > 0) & (s < best)
            best[hit] = s[hit]
            surface[hit] = kind
    depth = best.astype(np.float32)                # rays have optical z = 1: s is the depth
    colours = np.array([[0, 0, 0], [200, 200, 190], [180, 190, 200], [120, 90, 60],
                        [240, 240, 240]], np.uint8)
    rgb = colours[surface]
    hit_pts = o + d * best[..., None]
    stripes = (np.floor(hit_pts[..., 2] * 4) % 2 == 0) & (surface <= 2)
    rgb[stripes] = (rgb[stripes] * 0.8).astype(np.uint8)
    return rgb, depth


def _schemas():
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    return {name: ts.generate_msgdef(name, ros_version=2)[0]
            for name in ('sensor_msgs/msg/Image', 'sensor_msgs/msg/CameraInfo',
                         'nav_msgs/msg/Odometry')}


def write_bag(path, spec: BagSpec = BagSpec()) -> Path:
    """Writes the bag to ``path`` (a ``.mcap`` file) and returns it."""
    from mcap.writer import CompressionType, Writer
    from rclpy.serialization import serialize_message
    from goal_core.geometry import CameraIntrinsics, Pose2D
    from goal_ros import convert as cv
    path = Path(path)
    schemas = _schemas()
    fx, fy, cx, cy = intrinsics(spec)
    intr = CameraIntrinsics(spec.width, spec.height, fx, fy, cx, cy)
    rng = np.random.default_rng(0)
    records = []                                    # (log_ns, topic, msg)
    frame = 'camera_color_optical_frame'
    n_cam = int(spec.duration_s * spec.camera_hz)
    for k in range(n_cam):
        t = k / spec.camera_hz
        stamp = T0_NS + int(t * 1e9)
        rgb, depth = render(t, spec)
        invalid = rng.random(depth.shape) < 0.02
        if spec.depth_encoding == '16UC1':
            mm = np.clip(np.round(depth * 1000), 0, 65535).astype(np.uint16)
            mm[invalid] = 0
            dmsg = cv.array_to_image(mm, '16UC1', frame, stamp + 3_000_000)
        else:
            dm = depth.copy()
            dm[invalid] = np.nan
            dmsg = cv.array_to_image(dm, '32FC1', frame, stamp + 3_000_000)
        info = cv.intrinsics_to_camera_info(intr, frame, stamp)
        log = stamp + int(spec.latency_s * 1e9)
        records += [(log, TOPICS['rgb'], cv.array_to_image(rgb, 'rgb8', frame, stamp)),
                    (log + 1000, TOPICS['depth'], dmsg), (log + 2000, TOPICS['info'], info)]
    n_odom = int(spec.duration_s * spec.odom_hz)
    for j in range(n_odom):
        t = j / spec.odom_hz + 0.007                 # its own phase
        stamp = T0_NS + int(t * 1e9)
        odom = cv.pose2d_to_odometry(Pose2D(*base_pose(t, spec)), 'odom', 'base_link', stamp)
        records.append((stamp + 2_000_000, TOPICS['odom'], odom))
    records.sort(key=lambda r: r[0])
    types = {TOPICS['rgb']: 'sensor_msgs/msg/Image', TOPICS['depth']: 'sensor_msgs/msg/Image',
             TOPICS['info']: 'sensor_msgs/msg/CameraInfo', TOPICS['odom']: 'nav_msgs/msg/Odometry'}
    with open(path, 'wb') as fh:
        w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=256 * 1024)
        w.start(profile='ros2', library='goal-test-foreign-writer')
        schema_ids = {name: w.register_schema(name=name, encoding='ros2msg',
                                              data=text.encode())
                      for name, text in schemas.items()}
        channels = {topic: w.register_channel(topic=topic, message_encoding='cdr',
                                              schema_id=schema_ids[msgtype])
                    for topic, msgtype in types.items()}
        for seq, (log, topic, msg) in enumerate(records):
            w.add_message(channels[topic], log_time=log, data=serialize_message(msg),
                          publish_time=log, sequence=seq)
        w.finish()
    return path
