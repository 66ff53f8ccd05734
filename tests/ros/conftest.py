"""Helpers for the ROS tests: unique domains, an in-process test node, waiting on predicates."""

import fcntl
import itertools
import os
import tempfile
import threading
import time
from pathlib import Path

import pytest

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
_COUNTER = itertools.count()


DOMAIN_LOCKS = Path(tempfile.gettempdir()) / 'goal_ros_test_domains'


class DomainClaim:
    """A ROS domain id (1..100) that no other process on this machine holds while this
    claim lives: each id is an ``flock`` on a file in ``DOMAIN_LOCKS``, tried from a
    pid-based start. Two suites run side by side never share a domain (they did, mod 100
    of their pids, and one suite's simulator drove the other's nodes)."""

    def __init__(self):
        DOMAIN_LOCKS.mkdir(exist_ok=True)
        start = (os.getpid() * 7 + next(_COUNTER)) % 100
        for k in range(100):
            domain = 1 + (start + k) % 100
            fh = open(DOMAIN_LOCKS / f'{domain}.lock', 'w')
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            self.domain_id, self._fh = domain, fh
            return
        raise RuntimeError(f'all 100 test ROS domains are held ({DOMAIN_LOCKS})')

    def release(self) -> None:
        self._fh.close()             # closing the file drops the lock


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
        self._turn = threading.Lock()       # held for each spin_once
        self.thread = threading.Thread(target=self._run, daemon=True, name='spin')
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set() and self.executor.context.ok():
            with self._turn:
                self.executor.spin_once(timeout_sec=0.05)

    def remove_node(self, node, before_destroy=None) -> None:
        """Take ``node`` off the executor and destroy it between two spins (calling
        ``before_destroy()`` once it is off). A spin_once in progress may be entering the
        node's entities into its wait set; destroying them under it raised ``InvalidHandle``
        ("destruction was requested") in the spin thread."""
        with self._turn:
            self.executor.remove_node(node)
            if before_destroy is not None:
                before_destroy()
            node.destroy_node()

    def stop(self) -> None:
        self._stop.set()
        self.thread.join(timeout=10)
        from goal_ros.nodes.common import drain_workers
        drain_workers(self.executor)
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
    claim = DomainClaim()
    yield claim.domain_id
    claim.release()


@pytest.fixture
def ros(domain_id):
    h = RosHarness(domain_id)
    yield h
    h.close()


@pytest.fixture
def launcher(domain_id, tmp_path):
    from goal_ros.launcher import Launcher
    lx = Launcher(tmp_path / 'logs', domain_id, native_stacks=True)   # a hang's C++ stacks too
    yield lx
    lx.stop(timeout_s=10)
