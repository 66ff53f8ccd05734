"""Helpers for the ROS tests: unique domains, an in-process test node, waiting on predicates."""

import itertools
import os
import threading
import time

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
_COUNTER = itertools.count()


def unique_domain_id() -> int:
    """Distinct per test and per pytest process: 1..100, or a 50-wide band from
    ``GOAL_TEST_DOMAIN_BAND`` (0 or 1) so two suites can run side by side."""
    band = os.environ.get('GOAL_TEST_DOMAIN_BAND')
    if band is not None:
        return 1 + 50 * int(band) + (os.getpid() * 7 + next(_COUNTER)) % 50
    return 1 + (os.getpid() * 7 + next(_COUNTER)) % 100


def wait_for(predicate, timeout_s: float = 30.0, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


class Spinner:
    """Spins ``executor`` in a thread until ``stop()``.

    ``stop()`` ends the loop, waits for the callbacks already handed to a
    MultiThreadedExecutor's worker threads, then shuts the executor down. rclpy's own
    ``Executor.shutdown`` (Jazzy) does not wait for them: it destroys the guard condition
    their handlers trigger, and a handler still running raised ``InvalidHandle`` in the
    spin thread ("cannot use Destroyable") at the end of a test."""

    def __init__(self, executor):
        self.executor = executor
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True, name='spin')
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set() and self.executor.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=10)
        workers = getattr(self.executor, '_executor', None)   # MultiThreadedExecutor's pool
        if workers is not None:
            workers.shutdown(wait=True)
        self.executor.shutdown()


class RosHarness:
    """rclpy context + node + executor spinning in a thread, for one domain."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        self.domain_id = domain_id
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id, args=[])
        self.node = rclpy.create_node('test_harness', context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(self.node)
        self.spinner = Spinner(self.executor)

    def close(self) -> None:
        import rclpy
        self.spinner.stop()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def domain_id():
    return unique_domain_id()


@pytest.fixture
def ros(domain_id):
    h = RosHarness(domain_id)
    yield h
    h.close()


@pytest.fixture
def launcher(domain_id, tmp_path):
    from goal_ros.launcher import Launcher
    lx = Launcher(tmp_path / 'logs', domain_id)
    yield lx
    lx.stop(timeout_s=10)
