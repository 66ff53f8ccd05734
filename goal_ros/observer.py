"""The demo's observer: an in-process node that records a bag, counts what every node did,
collects episode results and (optionally) logs a rerun recording."""

from __future__ import annotations

import json
import logging
import threading
from collections import Counter
from typing import Dict, List, Optional

from rclpy.node import Node
from std_msgs.msg import String

from goal_ros.bags import BagRecorder
from goal_ros.nodes.common import RELIABLE_QOS
from goal_ros.nodes.sim_node import RESULTS_QOS

logger = logging.getLogger(__name__)


class Observer(Node):
    """Watches the pipeline: ``results``, ``actions`` and per-topic message counts."""

    def __init__(self, bag_path=None, bag_topics: Optional[Dict[str, str]] = None,
                 rrd_path=None, **kwargs):
        super().__init__('goal_observer', **kwargs)
        self.results: List[dict] = []
        self.actions: Counter = Counter()
        self.first_waypoint = None
        self.done = threading.Event()
        self.expected = 0
        self.recorder = BagRecorder(self, bag_path, bag_topics) if bag_path else None
        self.rerun = _RerunLog(self, rrd_path) if rrd_path else None
        self.create_subscription(String, 'episode/result', self._on_result, RESULTS_QOS)
        self.create_subscription(String, 'action', self._on_action, RELIABLE_QOS)

    def _on_result(self, msg: String) -> None:
        self.results.append(json.loads(msg.data))
        if self.expected and len(self.results) >= self.expected:
            self.done.set()

    def _on_action(self, msg: String) -> None:
        self.actions[msg.data] += 1

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        if self.rerun is not None:
            self.rerun.close()


class _RerunLog:
    """Camera, top-down semantic map, imagined target probability, plan and pose in rerun."""

    def __init__(self, node: Node, path):
        try:
            import rerun as rr
        except ImportError as exc:
            logger.warning('rerun-sdk not installed (%s); no recording', exc)
            self.rr = None
            return
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path
        from sensor_msgs.msg import Image
        from goal_ros.nodes.common import LATCHED_QOS, SENSOR_QOS
        self.rr = rr
        self.rec = rr.RecordingStream('goal_demo')
        self.rec.save(str(path))
        self.rec.log('map', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        node.create_subscription(Image, 'rgb/image', self._on_rgb, SENSOR_QOS)
        node.create_subscription(Image, 'goal/semantic_map/image', self._on_picture, LATCHED_QOS)
        node.create_subscription(Path, 'goal/plan', self._on_plan, LATCHED_QOS)
        node.create_subscription(PoseStamped, 'goal/waypoint', self._on_waypoint, LATCHED_QOS)
        self.n_rgb = 0

    def _time(self, stamp) -> None:
        from goal_ros.convert import stamp_to_ns
        self.rec.set_time('ros_time', duration=stamp_to_ns(stamp) / 1e9)

    def _on_rgb(self, msg) -> None:
        from goal_ros.convert import image_to_rgb
        self.n_rgb += 1
        if self.n_rgb % 2:
            return
        self._time(msg.header.stamp)
        self.rec.log('camera/rgb', self.rr.Image(image_to_rgb(msg)))

    def _on_picture(self, msg) -> None:
        from goal_ros.convert import image_to_rgb
        self._time(msg.header.stamp)
        self.rec.log('semantic_map', self.rr.Image(image_to_rgb(msg)))

    def _on_plan(self, msg) -> None:
        from goal_ros.convert import path_to_xy
        xy = path_to_xy(msg)
        if len(xy):
            self._time(msg.header.stamp)
            pts = [[x, y, 0.05] for x, y in xy]
            self.rec.log('map/plan', self.rr.LineStrips3D([pts], radii=0.02))
            self.rec.log('map/robot', self.rr.Points3D([pts[0]], radii=0.15))

    def _on_waypoint(self, msg) -> None:
        self._time(msg.header.stamp)
        p = msg.pose.position
        self.rec.log('map/waypoint', self.rr.Points3D([[p.x, p.y, 0.1]], radii=0.2,
                                                      colors=[[255, 60, 60]]))

    def close(self) -> None:
        if self.rr is not None:
            self.rec.flush()
