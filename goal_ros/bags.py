"""rosbag2 recording and playback with ``rosbags`` (raw CDR in, raw CDR out).

``BagRecorder`` subscribes with ``raw=True`` and writes the serialized bytes as received
(MCAP or sqlite3, bag version 9); ``BagPlayer`` publishes a bag's raw bytes in bag-time
order like ``ros2 bag play`` (rate, loop, /clock, start offset, topic filter, remapping),
offering the QoS each topic was recorded with.

Bags from elsewhere are not trusted: a type name is resolved only within the installed
message packages (``MESSAGE_PACKAGES``, plus those a sourced ROS distribution registers),
never by importing a module the bag names; a topic of an unknown type is skipped with a
warning; a corrupt chunk ends ``play()`` with a ``BagError``. The recorder never lets a
failed write escape into the executor, and ``close()`` always writes ``metadata.yaml``
(rosbags writes it only there), so a bag closed on SIGINT/SIGTERM/error is readable.
"""

from __future__ import annotations

import functools
import importlib
import logging
import re
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, FrozenSet, List, Mapping, Optional, Sequence

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from goal_ros import interrupts

# What `goal record` writes: the robot's sensors plus the episode's goal.
SENSOR_TOPICS = {
    'rgb/image': 'sensor_msgs/msg/Image',
    'depth/image': 'sensor_msgs/msg/Image',
    'labels/image': 'sensor_msgs/msg/Image',
    'camera_info': 'sensor_msgs/msg/CameraInfo',
    'odom': 'nav_msgs/msg/Odometry',
    'goal_category': 'std_msgs/msg/String',
    '/clock': 'rosgraph_msgs/msg/Clock',
}
# What the GOAL nodes publish.
OUTPUT_TOPICS = {
    'goal/cloud': 'sensor_msgs/msg/PointCloud2',
    'goal/labeled_cloud': 'sensor_msgs/msg/PointCloud2',
    'goal/semantic_map': 'sensor_msgs/msg/Image',
    'goal/semantic_map/objects': 'sensor_msgs/msg/PointCloud2',
    'goal/semantic_map/image': 'sensor_msgs/msg/Image',
    'goal/map': 'nav_msgs/msg/OccupancyGrid',
    'goal/imagined_map': 'sensor_msgs/msg/Image',
    'goal/waypoint': 'geometry_msgs/msg/PoseStamped',
    'goal/plan': 'nav_msgs/msg/Path',
    'cmd_vel': 'geometry_msgs/msg/Twist',
    'action': 'std_msgs/msg/String',
    'episode/result': 'std_msgs/msg/String',
}
LATCHED = {'goal_category', 'goal/semantic_map', 'goal/semantic_map/objects',
           'goal/semantic_map/image', 'goal/map',
           'goal/imagined_map', 'goal/waypoint', 'goal/plan', 'episode/result'}


logger = logging.getLogger(__name__)

# Message packages whose types a bag may name (ROS 2 common interfaces and rcl's own).
MESSAGE_PACKAGES = frozenset({
    'action_msgs', 'actionlib_msgs', 'builtin_interfaces', 'diagnostic_msgs', 'geometry_msgs',
    'lifecycle_msgs', 'nav_msgs', 'rcl_interfaces', 'rosgraph_msgs', 'sensor_msgs',
    'shape_msgs', 'statistics_msgs', 'std_msgs', 'stereo_msgs', 'tf2_msgs', 'trajectory_msgs',
    'type_description_interfaces', 'unique_identifier_msgs', 'visualization_msgs'})
_MSGTYPE = re.compile(r'^([a-z][a-z0-9_]*)/msg/([A-Z][A-Za-z0-9]*)$')


class BagError(RuntimeError):
    """A bag that cannot be opened, written or played."""


@functools.lru_cache(maxsize=1)
def installed_message_packages() -> FrozenSet[str]:
    """``MESSAGE_PACKAGES`` plus the interface packages a sourced ROS install registers."""
    extra = set()
    try:
        from ament_index_python import get_resources
        extra = set(get_resources('rosidl_interfaces'))
    except Exception:  # noqa: BLE001 -- no ament index (pip-installed ROS): the fixed list
        pass
    return MESSAGE_PACKAGES | {p for p in extra if re.fullmatch(r'[a-z][a-z0-9_]*', p)}


def message_class(msgtype: str):
    """``'sensor_msgs/msg/Image'`` -> the rclpy message class.

    Only ``<package>/msg/<Name>`` of an installed message package resolves; the module
    imported is always ``<package>.msg`` of such a package, never a name taken as given."""
    m = _MSGTYPE.match(msgtype) if isinstance(msgtype, str) else None
    if m is None or m.group(1) not in installed_message_packages():
        raise BagError(f'unknown message type {msgtype!r} (not a message of an installed '
                       'message package)')
    try:
        cls = getattr(importlib.import_module(f'{m.group(1)}.msg'), m.group(2))
    except (ImportError, AttributeError):
        raise BagError(f'unknown message type {msgtype!r}') from None
    if not (isinstance(cls, type) and hasattr(cls, 'get_fields_and_field_types')):
        raise BagError(f'unknown message type {msgtype!r} (not a message class)')
    return cls


def _rosbags_qos(latched: bool):
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    zero = QosTime(sec=0, nsec=0)
    return Qos(history=QosHistory.KEEP_LAST, depth=1 if latched else 10,
               reliability=QosReliability.RELIABLE,
               durability=QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE,
               deadline=zero, lifespan=zero, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)


def _storage(path: Path):
    from rosbags.rosbag2.enums import StoragePlugin
    return StoragePlugin.SQLITE3 if str(path).endswith('.db3') else StoragePlugin.MCAP


def _resolved(node, topic: str) -> str:
    return node.resolve_topic_name(topic)


class BagRecorder:
    """Records ``topics`` ({topic: msgtype}) seen by ``node`` into a new bag at ``path``."""

    def __init__(self, node, path, topics: Mapping[str, str], storage: str = 'mcap'):
        from rosbags.rosbag2 import Writer
        from rosbags.rosbag2.enums import StoragePlugin
        from rosbags.typesys import Stores, get_typestore
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists; rosbag2 writers never overwrite')
        plugin = StoragePlugin.SQLITE3 if storage == 'sqlite3' else StoragePlugin.MCAP
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        self._writer.open()
        self._lock = threading.Lock()
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self.counts: Dict[str, int] = {}
        self._conns = {}
        self._subs = []
        self._closed = False
        self.errors = 0
        from goal_ros.nodes.common import LATCHED_QOS, SENSOR_QOS
        for topic, msgtype in topics.items():
            name = _resolved(node, topic)
            self._conns[name] = self._writer.add_connection(
                name, msgtype, typestore=self._typestore,
                offered_qos_profiles=[_rosbags_qos(topic in LATCHED)])
            qos = LATCHED_QOS if topic in LATCHED else SENSOR_QOS
            self._subs.append(node.create_subscription(
                message_class(msgtype), topic, self._callback(name), qos, raw=True))
            self.counts[name] = 0
        self._node = node

    def _callback(self, name):
        def write(raw: bytes) -> None:
            with self._lock:
                if self._closed:
                    return
                try:
                    self._writer.write(self._conns[name], time.time_ns(), raw)
                except Exception as exc:  # noqa: BLE001 -- a failed write must not stop the run
                    self.errors += 1
                    if self.errors in (1, 10) or self.errors % 1000 == 0:
                        logger.error('%s: writing %s failed (%d so far): %s', self.path, name,
                                     self.errors, exc)
                    return
                self.counts[name] += 1
        return write

    def close(self) -> None:
        """Stop recording and write ``metadata.yaml`` (safe to call twice, after rclpy
        shut down, or from a signal's cleanup)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            for sub in self._subs:
                try:
                    self._node.destroy_subscription(sub)
                except Exception:  # noqa: BLE001 -- context already shut down
                    pass
            try:
                self._writer.close()
            except Exception as exc:  # noqa: BLE001
                raise BagError(f'{self.path}: closing the bag failed: {exc}') from exc


@dataclass
class PlayOptions:
    """``ros2 bag play``-like options."""

    rate: float = 1.0
    loop: bool = False
    clock: bool = False
    start_offset_s: float = 0.0
    topics: Sequence[str] = ()
    remap: Mapping[str, str] = field(default_factory=dict)
    wait_for_subscribers_s: float = 0.0
    # called with (bag topic, message type, raw CDR) before each message is published
    # (lock-step replay: goal_ros.lockstep)
    before_publish: Optional[Callable[[str, str, bytes], None]] = None


class BagPlayer:
    """Publishes a bag's messages (raw CDR) from ``node`` in bag-time order."""

    def __init__(self, node, path, options: PlayOptions = PlayOptions()):
        from rosbags.rosbag2 import Reader
        if not options.rate > 0:
            raise BagError(f'rate must be > 0, got {options.rate}')
        self.node = node
        self.options = options
        self.path = Path(path)
        try:
            self.reader = Reader(self.path)
            self.reader.open()
        except Exception as exc:  # noqa: BLE001 -- rosbags raises several types
            raise BagError(f'cannot open bag {self.path}: {exc}') from None
        wanted = {t.lstrip('/') for t in options.topics}
        chosen = [c for c in self.reader.connections
                  if not wanted or c.topic.lstrip('/') in wanted]
        if not chosen:
            self.reader.close()
            raise BagError(f'{self.path}: none of the topics {sorted(wanted)} is in the bag '
                           f'({sorted(c.topic for c in self.reader.connections)})')
        self.skipped: Dict[str, str] = {}     # topic -> message type nobody here knows
        self.connections, classes = [], {}
        for c in chosen:
            try:
                classes[c.topic] = message_class(c.msgtype)
            except BagError:
                self.skipped[c.topic] = c.msgtype
                continue
            self.connections.append(c)
        for topic, msgtype in self.skipped.items():
            logger.warning('%s: skipping topic %s of unknown message type %s', self.path,
                           topic, msgtype)
        if not self.connections:
            self.reader.close()
            raise BagError(f'{self.path}: no topic of a known message type to play '
                           f'(skipped {self.skipped})')
        self.publishers = {}
        for c in self.connections:
            if c.topic not in self.publishers:
                out = options.remap.get(c.topic, options.remap.get(c.topic.lstrip('/'), c.topic))
                self.publishers[c.topic] = node.create_publisher(
                    classes[c.topic], out, self._qos(c))
        self.clock_pub = None
        if options.clock:
            from rosgraph_msgs.msg import Clock
            from goal_ros.nodes.sim_node import CLOCK_QOS
            self.clock_pub = node.create_publisher(Clock, '/clock', CLOCK_QOS)
        self.published = 0
        self.stopped = threading.Event()

    @staticmethod
    def _qos(conn) -> QoSProfile:
        offers = list(getattr(conn.ext, 'offered_qos_profiles', []) or [])
        durable = bool(offers) and all(int(getattr(q.durability, 'value', q.durability)) == 1
                                       for q in offers)
        return QoSProfile(depth=1 if durable else 10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL if durable
                          else DurabilityPolicy.VOLATILE)

    def wait_for_subscribers(self, topics: Sequence[str], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        pubs = [self.publishers[t] for t in self.publishers
                if not topics or t.lstrip('/') in {x.lstrip('/') for x in topics}]
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs):
                return True
            interrupts.check()
            time.sleep(0.05)
        return False

    def play(self) -> int:
        """Blocks until the bag is played (``loop`` plays until ``stop()``); returns count.

        Raises ``BagError`` when the bag turns out corrupt (what was published stays so)."""
        try:
            return self._play()
        except BagError:
            raise
        except Exception as exc:  # noqa: BLE001 -- rosbags raises ReaderError, ValueError, ...
            raise BagError(f'{self.path}: corrupt or unreadable bag after {self.published} '
                           f'messages ({type(exc).__name__}: {exc})') from None

    def _play(self) -> int:
        start = self.reader.start_time + int(self.options.start_offset_s * 1e9)
        while not self.stopped.is_set():
            t0_wall = time.monotonic()
            for conn, t_ns, raw in self.reader.messages(connections=self.connections,
                                                        start=start):
                delay = (t_ns - start) / 1e9 / self.options.rate - (time.monotonic() - t0_wall)
                if delay > 0 and interrupts.wait(self.stopped, delay):
                    break
                interrupts.check()
                if self.clock_pub is not None:
                    from rosgraph_msgs.msg import Clock
                    from goal_ros.convert import ns_to_stamp
                    self.clock_pub.publish(Clock(clock=ns_to_stamp(t_ns)))
                if self.options.before_publish is not None:
                    self.options.before_publish(conn.topic, conn.msgtype, bytes(raw))
                self.publishers[conn.topic].publish(bytes(raw))
                self.published += 1
            if not self.options.loop:
                break
        return self.published

    def stop(self) -> None:
        self.stopped.set()

    def close(self) -> None:
        try:
            self.reader.close()
        except Exception as exc:  # noqa: BLE001 -- closing a corrupt bag
            logger.warning('%s: closing the reader: %s', self.path, exc)


def bag_topics(path) -> Dict[str, int]:
    """{topic: message count} of a bag (for reports and tests)."""
    from rosbags.rosbag2 import Reader
    with Reader(Path(path)) as reader:
        return {c.topic: c.msgcount for c in reader.connections}


def read_messages(path, topic: str) -> List:
    """Decoded rclpy messages of one topic (tests, reports)."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader
    out = []
    with Reader(Path(path)) as reader:
        conns, classes = [], {}
        for c in reader.connections:
            if c.topic.lstrip('/') != topic.lstrip('/'):
                continue
            try:
                classes[c.id] = message_class(c.msgtype)
            except BagError:
                logger.warning('%s: skipping topic %s of unknown message type %s', path,
                               c.topic, c.msgtype)
                continue
            conns.append(c)
        if not conns:
            return out
        for conn, _, raw in reader.messages(connections=conns):
            out.append(deserialize_message(bytes(raw), classes[conn.id]))
    return out
