"""Lock-step replay: play a bag one camera frame at a time, each frame only once the planner
acted on the one before, so a replay takes the same decisions as the run that was recorded.

Frames are told apart by the camera image's header stamp. The gate waits (for the
``action`` the previous frame led to) only before an image of a newer stamp; every other
message passes at once. A recorder writes one frame's messages in whatever order they
arrived, and a robot's odometry is stamped apart from its images, so nothing else can mark
a frame boundary: waiting after the image instead held back that frame's own depth or
odometry, or a ``goal_category`` recorded after the first frame, until the timeout, and the
replay lost the first decision. A copy of an image already played (the simulator re-sends
an unanswered frame with its stamp) does not wait again.
"""

from __future__ import annotations

import logging
import threading
from typing import Callable, Dict, Optional

from goal_ros import interrupts

log = logging.getLogger(__name__)

# a message type -> its stamp in ns, or None (no header); built once per type
StampReader = Callable[[bytes], Optional[int]]


def header_stamp_reader(msgtype: str) -> StampReader:
    """The stamp (ns) of a raw CDR message of ``msgtype`` with a ``header``; None otherwise."""
    from rclpy.serialization import deserialize_message
    from goal_ros.bags import message_class
    from goal_ros.convert import stamp_to_ns
    cls = message_class(msgtype)
    if 'header' not in cls.get_fields_and_field_types():
        return lambda _raw: None
    return lambda raw: stamp_to_ns(deserialize_message(raw, cls).header.stamp)


class LockStepGate:
    """``before_publish(topic, msgtype, raw)`` of a lock-step replay.

    ``acted`` is an Event set by every ``action`` the planner publishes; the gate clears it
    when an image goes out and waits on it (``timeout_s``) before the next newer image."""

    def __init__(self, acted: threading.Event, frame_topic: str = 'rgb/image',
                 timeout_s: float = 60.0,
                 stamp_reader: Callable[[str], StampReader] = header_stamp_reader):
        self.acted = acted
        self.frame_topic = frame_topic.lstrip('/')
        self.timeout_s = timeout_s
        self._make_reader = stamp_reader
        self._readers: Dict[str, StampReader] = {}
        self.frame_stamp: Optional[int] = None   # ns of the last image played
        self.frames = 0                          # frames waited for
        self.timeouts = 0                        # of them, the ones no action answered

    def __call__(self, topic: str, msgtype: str, raw: bytes) -> None:
        if topic.lstrip('/') != self.frame_topic:
            return
        reader = self._readers.get(msgtype)
        if reader is None:
            reader = self._readers[msgtype] = self._make_reader(msgtype)
        stamp = reader(raw)
        if stamp is None or (self.frame_stamp is not None and stamp <= self.frame_stamp):
            return
        if self.frame_stamp is not None:         # a newer image: the previous one first
            self.frames += 1
            if not interrupts.wait(self.acted, self.timeout_s):
                self.timeouts += 1
                log.warning('lock-step replay: no action %.0f s after the frame at %d ns; '
                            'going on', self.timeout_s, self.frame_stamp)
        self.frame_stamp = stamp
        self.acted.clear()


def subscribe_actions(node) -> threading.Event:
    """An Event set by every ``action`` message ``node`` hears (reliable, as the planner's)."""
    from std_msgs.msg import String
    from goal_ros.nodes.common import RELIABLE_QOS
    acted = threading.Event()
    node.create_subscription(String, 'action', lambda _m: acted.set(), RELIABLE_QOS)
    return acted
