"""The demo's observer: an in-process node that records a bag, counts what every node did,
collects episode results and (optionally) logs a rerun recording.

Every callback is guarded (``guarded``): a malformed message (bad JSON, an image of an
unknown encoding, ...) is logged and counted in ``callback_errors``, never raised into the
executor, so one bad message cannot end the spin thread and stall a demo or a recording."""

from __future__ import annotations

import functools
import json
import logging
import threading
from collections import Counter
from typing import Callable, Dict, List, Optional

from rclpy.node import Node
from std_msgs.msg import String

from goal_ros.bags import BagRecorder
from goal_ros.nodes.common import RELIABLE_QOS
from goal_ros.nodes.sim_node import RESULTS_QOS

logger = logging.getLogger(__name__)

def guarded(fn: Callable, errors: Counter) -> Callable:
    """Wrap a subscription callback: exceptions are counted in ``errors`` (by callback name)
    and logged (the first three, then every 100th), never propagated into the executor."""
    name = getattr(fn, '__qualname__', repr(fn))

    @functools.wraps(fn)
    def call(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:  # noqa: BLE001 -- that is the point
            errors[name] += 1
            n = errors[name]
            if n <= 3 or n % 100 == 0:
                logger.error('%s: bad message ignored (%d so far): %s: %s', name, n,
                             type(exc).__name__, exc)
            return None
    return call


def check_result(result) -> dict:
    """An episode result must be a JSON object (readers use ``.get`` for its fields)."""
    if not isinstance(result, dict):
        raise ValueError(f'episode/result is {type(result).__name__}, not an object')
    return result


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
        self.errors: Counter = Counter()     # callback -> bad messages ignored
        self.recorder = BagRecorder(self, bag_path, bag_topics) if bag_path else None
        self.rerun = _RerunLog(self, rrd_path) if rrd_path else None
        self.create_subscription(String, 'episode/result',
                                 guarded(self._on_result, self.errors), RESULTS_QOS)
        self.create_subscription(String, 'action', guarded(self._on_action, self.errors),
                                 RELIABLE_QOS)

    def _on_result(self, msg: String) -> None:
        self.results.append(check_result(json.loads(msg.data)))
        if self.expected and len(self.results) >= self.expected:
            self.done.set()

    def _on_action(self, msg: String) -> None:
        self.actions[msg.data] += 1

    def close(self) -> None:
        """Close the bag (always, even if the rerun recording fails) and the recording."""
        try:
            if self.rerun is not None:
                try:
                    self.rerun.close()
                except Exception as exc:  # noqa: BLE001 -- the bag matters more
                    logger.error('closing the rerun recording failed: %s', exc)
        finally:
            if self.recorder is not None:
                self.recorder.close()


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
        errors = getattr(node, 'errors', Counter())
        self.rec = rr.RecordingStream('goal_demo')
        self.rec.save(str(path))
        self.rec.log('map', rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for msg_type, topic, cb, qos in (
                (Image, 'rgb/image', self._on_rgb, SENSOR_QOS),
                (Image, 'goal/semantic_map/image', self._on_picture, LATCHED_QOS),
                (Path, 'goal/plan', self._on_plan, LATCHED_QOS),
                (PoseStamped, 'goal/waypoint', self._on_waypoint, LATCHED_QOS)):
            node.create_subscription(msg_type, topic, guarded(cb, errors), qos)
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
