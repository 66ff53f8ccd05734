"""What every node shares: QoS profiles, the Jazzy main(), bad-input reporting, stamp sync."""

from __future__ import annotations

import functools
import sys
import traceback
from collections import OrderedDict
from typing import Callable, Dict, Optional, Sequence, Tuple

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from goal_core.categories import UnknownCategoryError
from goal_ros.convert import ConversionError, stamp_to_ns

SENSOR_QOS = qos_profile_sensor_data
LATCHED_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
# Raw camera frames from the simulator: reliable so a lock-stepped frame is never lost
# (a best-effort subscriber still matches it).
CAMERA_PUB_QOS = QoSProfile(depth=5, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.VOLATILE)



def input_qos(name: str) -> QoSProfile:
    """QoS of a sensor-like subscription by name ('sensor' or 'reliable')."""
    if name == 'sensor':
        return SENSOR_QOS
    if name == 'reliable':
        return CAMERA_PUB_QOS
    raise SystemExit(f"input_qos must be 'sensor' or 'reliable', got {name!r}")


BAD_INPUT_ERRORS = (ConversionError, UnknownCategoryError, ValueError)


class InputErrors:
    """Logs one clear error per cause (topic + error type + message) and counts repeats."""

    def __init__(self, logger):
        self._logger = logger
        self.counts: Dict[Tuple[str, str, str], int] = OrderedDict()

    def report(self, topic: str, exc: BaseException) -> None:
        key = (topic, type(exc).__name__, str(exc))
        n = self.counts.get(key, 0)
        self.counts[key] = n + 1
        if len(self.counts) > 256:
            self.counts.pop(next(iter(self.counts)))
        if n == 0:
            self._logger.error(f'bad input on {topic}: {type(exc).__name__}: {exc} '
                               '(dropped; further identical errors are counted, not logged)')

    def total(self) -> int:
        return sum(self.counts.values())


def guarded(topic: str):
    """Decorator for a node callback: bad input is reported and dropped; a bug is logged
    with its traceback; the node keeps running either way."""
    def wrap(fn: Callable):
        @functools.wraps(fn)
        def inner(self, *args, **kwargs):
            try:
                return fn(self, *args, **kwargs)
            except BAD_INPUT_ERRORS as exc:
                self.input_errors.report(topic, exc)
            except Exception as exc:  # noqa: BLE001 -- a node must survive its own bugs
                if not self.context.ok():     # shutting down: publishers are going away
                    return None
                self.input_errors.report(topic, exc)
                self.get_logger().error(traceback.format_exc(), throttle_duration_sec=10.0)
            return None
        return inner
    return wrap


class StampSync:
    """Exact-stamp synchroniser for a few topics (no message_filters in the wheels).

    ``add(slot, msg)`` returns the complete tuple (in slot order) once every slot has a
    message with the same ``header.stamp``; older incomplete stamps are dropped.
    """

    def __init__(self, slots: Sequence[str], queue: int = 10):
        self.slots = tuple(slots)
        self.queue = max(1, int(queue))
        self._pending: 'OrderedDict[int, dict]' = OrderedDict()

    def add(self, slot: str, msg) -> Optional[tuple]:
        t = stamp_to_ns(msg.header.stamp)
        entry = self._pending.setdefault(t, {})
        entry[slot] = msg
        if len(entry) == len(self.slots):
            for old in [k for k in self._pending if k <= t]:
                del self._pending[old]
            return tuple(entry[s] for s in self.slots)
        while len(self._pending) > self.queue:
            self._pending.popitem(last=False)
        return None

    def reset(self) -> None:
        self._pending.clear()


def spin_node(make_node: Callable, args=None, threads: int = 0) -> int:
    """The Jazzy ``main()``: init, spin, clean shutdown on SIGINT/SIGTERM, exit code 0."""
    import rclpy
    from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                 SingleThreadedExecutor)
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    try:
        node = make_node()
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else \
            SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001 -- work cut off by a shutdown signal is not an error
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.get_logger().info('shutting down')
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
