"""DDS transport probe: do 640x480 camera frames arrive between two processes?

A publisher process sends ``--frames`` frames (rgb8 640x480, depth 32FC1, camera_info, odom)
at ``--rate`` Hz with reliable QoS (as sim_node does); a subscriber in this process counts
what arrives for each subscriber QoS (best-effort sensor QoS, reliable) and each transport
setting (Fast DDS defaults, the shipped profile ``config/fastdds_goal.xml``). Prints a
markdown table (msgs_doc/transport.md quotes it).

  .venv/bin/python benchmarks/ros_transport.py            # all four combinations
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
TOPICS = ('rgb/image', 'depth/image', 'camera_info', 'odom')


def publisher(frames: int, rate: float, width: int, height: int) -> int:
    import numpy as np
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import CameraInfo, Image
    from goal_core.geometry import CameraIntrinsics, Pose2D
    from goal_ros import convert as cv
    from goal_ros.nodes.common import CAMERA_PUB_QOS
    rclpy.init(args=[])
    node = rclpy.create_node('transport_probe_pub')
    pubs = {t: node.create_publisher(c, t, CAMERA_PUB_QOS)
            for t, c in zip(TOPICS, (Image, Image, CameraInfo, Odometry))}
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(p.get_subscription_count() == 0
                                              for p in pubs.values()):
        time.sleep(0.05)
    time.sleep(1.0)                      # let the endpoints finish matching
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 5, (height, width)).astype(np.float32)
    intr = CameraIntrinsics(width, height, 300.0, 300.0, width / 2, height / 2)
    for k in range(frames):
        stamp = cv.ns_to_stamp(1_000_000_000 + k * 100_000_000)
        pubs['camera_info'].publish(cv.intrinsics_to_camera_info(intr, 'cam', stamp))
        pubs['odom'].publish(cv.pose2d_to_odometry(Pose2D(k * 0.1, 0, 0), stamp=stamp))
        pubs['depth/image'].publish(cv.depth_m_to_image(depth, '32FC1', 'cam', stamp))
        pubs['rgb/image'].publish(cv.array_to_image(rgb, 'rgb8', 'cam', stamp))
        time.sleep(1.0 / rate)
    time.sleep(2.0)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def probe(sub_qos: str, profile: str, args, domain: int) -> dict:
    """Counts per topic for one combination; ``profile`` says which side uses the shipped
    profile ('none', 'both', 'subscriber', 'publisher')."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(ROOT), GOAL_ROS_NO_DDS_PROFILE='1')
    env.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    with_profile = dict(env, FASTRTPS_DEFAULT_PROFILES_FILE=str(ROOT / 'config' /
                                                                'fastdds_goal.xml'))
    sub_env = with_profile if profile in ('both', 'subscriber') else env
    pub_env = with_profile if profile in ('both', 'publisher') else env
    # the subscriber runs in a child too, so each combination gets its own participant setup
    code = (f'import sys; sys.path.insert(0, {str(ROOT)!r});'
            'from benchmarks.ros_transport import subscriber; '
            f'subscriber({sub_qos!r}, {args.frames}, {args.rate})')
    sub = subprocess.Popen([sys.executable, '-c', code], env=sub_env, stdout=subprocess.PIPE,
                           text=True)
    pub = subprocess.Popen([sys.executable, __file__, '--publisher', '--frames',
                            str(args.frames), '--rate', str(args.rate), '--width',
                            str(args.width), '--height', str(args.height)], env=pub_env)
    out, _ = sub.communicate(timeout=120)
    pub.wait(timeout=60)
    counts = dict(zip(TOPICS, (int(x) for x in out.split()[-4:])))
    return counts


def subscriber(sub_qos: str, frames: int, rate: float) -> None:
    import rclpy
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import CameraInfo, Image
    from goal_ros.nodes.common import input_qos
    rclpy.init(args=[])
    node = rclpy.create_node('transport_probe_sub')
    counts = {t: 0 for t in TOPICS}

    def cb(topic):
        def f(_msg):
            counts[topic] += 1
        return f
    for t, c in zip(TOPICS, (Image, Image, CameraInfo, Odometry)):
        node.create_subscription(c, t, cb(t), input_qos(sub_qos))
    deadline = time.monotonic() + 35 + frames / rate + 5
    while time.monotonic() < deadline and counts['rgb/image'] < frames:
        rclpy.spin_once(node, timeout_sec=0.1)
        if counts['odom'] >= frames and time.monotonic() > deadline - 30:
            break
    end = time.monotonic() + 2.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    print(' '.join(str(counts[t]) for t in TOPICS), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--publisher', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--frames', type=int, default=20)
    ap.add_argument('--rate', type=float, default=5.0)
    ap.add_argument('--width', type=int, default=640)
    ap.add_argument('--height', type=int, default=480)
    ap.add_argument('--combos', type=int, default=6, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publisher:
        return publisher(args.frames, args.rate, args.width, args.height)
    load = os.getloadavg()
    print(f'{args.frames} frames {args.width}x{args.height} at {args.rate} Hz, reliable '
          f'publisher; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} '
          f'({os.cpu_count()} cores)\n')
    print('| subscriber QoS | transport | rgb | depth | camera_info | odom |')
    print('|---|---|---|---|---|---|')
    domain = 101 + os.getpid() % 100
    combos = [('sensor', 'none'), ('reliable', 'none'), ('sensor', 'both'),
              ('reliable', 'both'), ('sensor', 'subscriber'), ('sensor', 'publisher')]
    names = {'none': 'Fast DDS defaults', 'both': 'config/fastdds_goal.xml (both sides)',
             'subscriber': 'profile on the subscriber only',
             'publisher': 'profile on the publisher only'}
    for qos, profile in combos[:args.combos]:
        c = probe(qos, profile, args, domain)
        domain += 1
        print(f'| {qos} | {names[profile]} | ' + ' | '.join(f'{c[t]}/{args.frames}'
                                                          for t in TOPICS) + ' |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
