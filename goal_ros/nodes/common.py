"""What every node shares: QoS profiles, the Jazzy main(), bad-input reporting, stamp sync."""

from __future__ import annotations

import faulthandler
import functools
import os
import signal
import sys
import time
import traceback
from collections import OrderedDict, deque
from typing import Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from goal_core.categories import UnknownCategoryError
from goal_core.threads import limit_blas_threads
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

# A whole accumulated cloud (``goal/cloud``): reliable, but only the newest one counts (it
# replaces everything before it), so writer and readers keep one. Each sample kept costs its
# size in the history (4 MiB at 260k voxels), and histories grow with the cloud.
WHOLE_CLOUD_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)


INPUT_QOS_NAMES = ('auto', 'sensor', 'reliable')
DDS_PROFILE = 'config/fastdds_goal.xml'


def use_shipped_dds_profile(env=None) -> None:
    """Point Fast DDS at the shipped transport profile (a large shared-memory segment, so a
    640x480 frame travels in one piece; msgs_doc/transport.md) unless the user chose a
    profile already or set ``GOAL_ROS_NO_DDS_PROFILE``. Call before ``rclpy.init``."""
    env = os.environ if env is None else env
    if env.get('GOAL_ROS_NO_DDS_PROFILE') or env.get('FASTRTPS_DEFAULT_PROFILES_FILE'):
        return
    from goal_core.assets import find_asset
    try:
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(find_asset(DDS_PROFILE))
    except FileNotFoundError:
        pass


def input_qos(name: str, depth: Optional[int] = None) -> QoSProfile:
    """QoS of a sensor-like subscription by name ('sensor', 'reliable'; 'auto' starts as
    'sensor' and is adapted by ``AdaptiveSubscription``), keeping ``depth`` samples when
    given (else the profile's 5)."""
    if name in ('sensor', 'auto'):
        return _with_depth(SENSOR_QOS, depth)
    if name == 'reliable':
        return _with_depth(CAMERA_PUB_QOS, depth)
    raise SystemExit(f"input_qos must be one of {', '.join(INPUT_QOS_NAMES)}, got {name!r}")


def _with_depth(qos: QoSProfile, depth: Optional[int]) -> QoSProfile:
    if depth is None or depth == qos.depth:
        return qos
    return QoSProfile(depth=int(depth), history=qos.history, reliability=qos.reliability,
                      durability=qos.durability)


class AdaptiveSubscription:
    """A subscription whose reliability follows the publishers (like ``ros2 bag record``):
    reliable when every publisher of the topic offers reliable (no frame is lost to a
    dropped fragment), best effort as soon as one publisher is best effort (it would not
    match a reliable reader). ``mode`` 'sensor'/'reliable' fixes the QoS instead;
    ``depth`` samples are kept (None: the profiles' 5).

    Publishers are re-checked every ``period_s``. A switch adds the other subscription and
    forwards only the active one's messages; nothing is ever destroyed while the node spins
    (destroying a subscription under a multi-threaded executor races with its wait set).
    """

    def __init__(self, node, msg_type, topic: str, callback, mode: str = 'auto',
                 callback_group=None, period_s: float = 1.0, depth: Optional[int] = None):
        self._node, self._type, self._topic = node, msg_type, topic
        self._callback, self._group = callback, callback_group
        self._depth = depth
        self.qos = input_qos(mode, depth)
        self.active = self.qos.reliability
        self._subs = {}
        self._subscribe(self.qos)
        self.switches = 0
        if mode == 'auto':
            self._check()
            self._timer = node.create_timer(period_s, self._check,
                                            callback_group=callback_group)

    def _subscribe(self, qos) -> None:
        kind = qos.reliability

        def forward(msg):
            if self.active == kind:
                self._callback(msg)
        self._subs[kind] = self._node.create_subscription(
            self._type, self._topic, forward, qos, callback_group=self._group)

    def _check(self) -> None:
        try:
            infos = self._node.get_publishers_info_by_topic(
                self._node.resolve_topic_name(self._topic))
        except Exception:  # noqa: BLE001 -- the graph is not ready while shutting down
            return
        infos = [i for i in infos if i.node_name != self._node.get_name()]
        if not infos:
            return
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        want = _with_depth(CAMERA_PUB_QOS if reliable else SENSOR_QOS, self._depth)
        if want.reliability == self.active:
            return
        if want.reliability not in self._subs:
            self._subscribe(want)
        self.active = want.reliability
        self.qos = want
        self.switches += 1
        self._node.get_logger().info(
            f"{self._topic}: {'reliable' if reliable else 'best-effort'} subscription "
            f"(matching {len(infos)} publisher(s))")


class Every:
    """True at most once per ``period_s`` of steady time: a throttled log for callbacks that
    run every frame, gated before the message is built. (rclpy's ``throttle_duration_sec``
    looks the caller's frame up first, 0.4-1.6 ms a call here, even when it logs nothing.)"""

    def __init__(self, period_s: float):
        self.period_s = float(period_s)
        self._next = 0.0

    def __call__(self) -> bool:
        now = time.monotonic()
        if now < self._next:
            return False
        self._next = now + self.period_s
        return True


class Durations:
    """Wall times of one kind of callback (seconds in, milliseconds out) for a node's
    summary: count, p50 / p90 / max, and how many took longer than ``slow_s``. Keeps the
    last ``keep`` samples (a long run does not grow the node)."""

    def __init__(self, slow_s: float, keep: int = 20000):
        self.slow_s = float(slow_s)
        self._last = deque(maxlen=int(keep))
        self.count = 0
        self.slow = 0

    def add(self, seconds: float) -> None:
        self.count += 1
        self.slow += seconds > self.slow_s
        self._last.append(float(seconds))

    def summary(self) -> str:
        if not self._last:
            return 'none'
        p50, p90 = np.percentile(self._last, [50, 90]) * 1e3
        return (f'{self.count}, p50 / p90 / max {p50:.0f} / {p90:.0f} / '
                f'{max(self._last) * 1e3:.0f} ms, {self.slow} over {self.slow_s * 1e3:.0f} ms')


def steady_timer(node, period_s: float, callback, callback_group=None):
    """A timer on the steady clock: it keeps ticking with ``use_sim_time`` while /clock
    stands still (housekeeping, lock-step re-publication, timeouts)."""
    from rclpy.clock import Clock, ClockType
    return node.create_timer(period_s, callback, callback_group=callback_group,
                             clock=Clock(clock_type=ClockType.STEADY_TIME))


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


def drain_workers(executor) -> None:
    """Wait for the callbacks a MultiThreadedExecutor's worker threads are still running
    (rclpy Jazzy's ``Executor.shutdown`` does not), so none of them meets a destroyed
    publisher: a callback cut off that way logged an ``InvalidHandle`` traceback. A
    callback that never returns is what the second signal is for."""
    workers = getattr(executor, '_executor', None)       # the pool (Jazzy attribute)
    if workers is not None:
        workers.shutdown(wait=True)


class StartupError(Exception):
    """A node cannot start with the parameters it was given (exit code 2)."""


EXIT_BAD_PARAMETER = 2


def startup_failure(name: str, exc: BaseException) -> int:
    """One clear line on stderr for a node that cannot start; returns the exit code."""
    msg = exc.code if isinstance(exc, SystemExit) else f'{type(exc).__name__}: {exc}'
    sys.stderr.write(f'[FATAL] [{name}]: cannot start: {msg}\n')
    sys.stderr.flush()
    return EXIT_BAD_PARAMETER


MALLOC_MMAP_THRESHOLD_BYTES = 1 << 20
MALLOC_ARENA_MAX = 2


def tune_allocator() -> bool:
    """glibc malloc settings for a node that receives large messages (a semantic map is
    tens of MB) on several executor threads. By default glibc raises its mmap threshold
    after the first large free (up to 32 MB), so later maps are carved from per-thread heap
    arenas that keep the freed pages: RSS grew ~200 MiB a minute per node
    (benchmarks/results/ros_pipeline.md). A fixed 1 MiB threshold returns every large
    buffer to the OS when freed; two arenas bound the per-thread heaps. ``GOAL_ROS_MALLOC=
    default`` (or a non-glibc libc) leaves malloc alone. Returns whether it applied."""
    if os.environ.get('GOAL_ROS_MALLOC') == 'default' or not sys.platform.startswith('linux'):
        return False
    try:
        import ctypes
        libc = ctypes.CDLL('libc.so.6')
        m_arena_max, m_mmap_threshold = -8, -3
        return bool(libc.mallopt(m_mmap_threshold, MALLOC_MMAP_THRESHOLD_BYTES)
                    and libc.mallopt(m_arena_max, MALLOC_ARENA_MAX))
    except (OSError, AttributeError):
        return False


#: Environment override of the executor every node picks (``spin_node``): ``events`` or
#: ``wait_set``; unset = each node's own choice.
EXECUTOR_ENV = 'GOAL_ROS_EXECUTOR'
EXECUTOR_CHOICES = ('events', 'wait_set')
#: An idle EventsExecutor wakes this often to see a shutdown signal (seconds).
EVENTS_POLL_S = 0.1


def executor_kind(events: bool, env=None) -> str:
    """``'events'`` or ``'wait_set'``: the node's own choice unless ``GOAL_ROS_EXECUTOR``
    names one; any other value is a ``StartupError``."""
    env = os.environ if env is None else env
    value = env.get(EXECUTOR_ENV, '').strip()
    if not value:
        return 'events' if events else 'wait_set'
    if value not in EXECUTOR_CHOICES:
        raise StartupError(f'{EXECUTOR_ENV}={value!r}: must be one of {EXECUTOR_CHOICES}')
    return value


class Wakeup:
    """Runs ``callback`` once, soon, as a callback of its own after ``trigger()`` (several
    triggers before it runs give one run), on either executor: a guard condition on a
    wait-set executor; on the EventsExecutor, which has no guard conditions, a timer that
    ``trigger`` starts and the callback stops. Trigger from a callback of the node (the
    EventsExecutor's timers are not for other threads)."""

    def __init__(self, node, callback, callback_group=None, events: bool = False):
        self._callback = callback
        if events:
            self._timer = node.create_timer(1e-4, self._fire, callback_group=callback_group,
                                            autostart=False)
            self.trigger = self._timer.reset
        else:
            self._timer = None
            guard = node.create_guard_condition(callback, callback_group=callback_group)
            self.trigger = guard.trigger

    def _fire(self) -> None:
        self._timer.cancel()
        self._callback()


def spin_node(make_node: Callable, args=None, threads: int = 0,
              events: bool = False) -> int:
    """The Jazzy ``main()``: init, spin, clean shutdown on SIGINT/SIGTERM. Exit code 0, or 2
    when the node cannot start (a bad parameter, a missing file), with the reason. The
    signals are taken by ``SignalShutdown`` (goal_ros/nodes/signals.py), not by rclpy's
    handlers, whose wake-up can come before the shutdown it announces; the context is shut
    down here, after the node's ``close()``.

    ``make_node`` may take ``events`` (bool: the executor is the EventsExecutor). The
    executor (``executor_kind``): with ``events``, rclpy's EventsExecutor: callbacks on one
    thread, taken from an event queue kept in C++ instead of a wait set rebuilt in Python on
    every spin (in the four-node pipeline the wait set was 15-25 % of a node's CPU;
    benchmarks/results/ros_pipeline.md, session 15); it has no guard conditions, so the
    loop wakes every ``EVENTS_POLL_S`` to see a signal. Otherwise a MultiThreadedExecutor
    of ``threads`` threads (> 1) or a SingleThreadedExecutor, woken by a guard condition.
    ``GOAL_ROS_EXECUTOR=events|wait_set`` overrides the node's choice."""
    import rclpy
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.executors import (ExternalShutdownException, MultiThreadedExecutor,
                                 SingleThreadedExecutor)
    from rclpy.signals import SignalHandlerOptions
    from goal_ros.nodes.signals import SignalShutdown
    name = getattr(make_node, '__name__', 'node')
    use_shipped_dds_profile()
    tune_allocator()
    # numpy's OpenBLAS would start a spinning thread per core for a node's small matrix
    # products; a node that runs a network raises it with its torch_threads parameter
    limit_blas_threads(1)
    # `kill -USR1 <pid>` (and Launcher.stop before a SIGKILL): every thread's stack to stderr
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    signals = SignalShutdown(log=lambda text: (
        node.get_logger() if node is not None else rclpy.logging.get_logger(name)).info(text))
    signals.install()
    try:
        try:
            kind = executor_kind(events)
            node = make_node(events=True) if _takes_events(make_node) and kind == 'events' \
                else make_node()
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0
        except SystemExit as exc:
            if exc.code in (None, 0):
                return 0
            return startup_failure(name, exc)
        except Exception as exc:  # noqa: BLE001 -- every start-up failure gets one line
            if signals.received is not None:      # cut short by SIGINT/SIGTERM
                return 0
            return startup_failure(name, exc)
        if kind == 'events':
            from rclpy.experimental import EventsExecutor
            executor = EventsExecutor()
            spin_once = functools.partial(executor.spin_once, timeout_sec=EVENTS_POLL_S)
        else:
            executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else \
                SingleThreadedExecutor()
            spin_once = executor.spin_once
            # A guard condition of its own group (always in the wait set, even while the
            # default group is busy) ends the wait on a signal; the loop then sees
            # `received`.
            stop = node.create_guard_condition(lambda: None, ReentrantCallbackGroup())
            signals.add_waker(stop.trigger)
        executor.add_node(node)
        try:
            while rclpy.ok() and signals.received is None:
                spin_once()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except SystemExit as exc:
            return 0 if exc.code in (None, 0) else int(exc.code) if isinstance(
                exc.code, int) else 1
        except Exception:  # noqa: BLE001 -- work cut off by a shutdown signal is not an error
            if rclpy.ok() and signals.received is None:
                raise
    finally:
        if executor is not None:
            drain_workers(executor)
            # rclpy's documented order: the executor first, then the node. Removing the node
            # makes the EventsExecutor take its callbacks off the node's rmw entities, and
            # shutting the executor down drops the suspended wait generator of a
            # MultiThreadedExecutor and the wait set it holds on them; with either still in
            # place, destroy_node was seen to hang in the rmw node's destruction
            # (imagination_node on a MultiThreadedExecutor, load ~4, session 17;
            # segmentation_node on the EventsExecutor, 1 of 7 test runs, session 20).
            if node is not None:
                try:
                    executor.remove_node(node)
                except Exception:  # noqa: BLE001 -- a node half-built or already removed
                    pass
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.get_logger().info('shutting down')
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        signals.uninstall()
    return 0


def _takes_events(make_node) -> bool:
    """Whether ``make_node`` (a Node class or a factory) accepts ``events=``."""
    import inspect
    try:
        return 'events' in inspect.signature(make_node).parameters
    except (TypeError, ValueError):
        return False
