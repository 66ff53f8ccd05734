"""SIGINT/SIGTERM handling of every node (goal_ros/nodes/signals.py): the context is shut down
before the executor is woken, so an idle node always stops on the first signal."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from goal_ros.nodes.signals import SignalShutdown

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGINT])
def test_the_flag_is_set_before_the_spin_is_woken(sig):
    """The loop in spin_node checks ``received`` after each wake-up: a wake-up that came
    before the flag (rclpy's order: wake, then shut down) would let it wait again."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    logged, seen, woken = [], [], threading.Event()
    watcher = SignalShutdown(log=logged.append)

    def wake():
        seen.append(watcher.received)
        woken.set()
    watcher.install()
    try:
        watcher.add_waker(wake)
        os.kill(os.getpid(), sig)
        assert woken.wait(5.0)
        assert seen == [sig] and watcher.received == sig
        assert logged == [f'{signal.Signals(sig).name} received: stopping']
        late = []
        watcher.add_waker(lambda: late.append(watcher.received))    # added after the signal
        assert late == [sig]
    finally:
        watcher.uninstall()
    assert {s: signal.getsignal(s) for s in before} == before
    assert not watcher._thread.is_alive()


def test_uninstall_without_a_signal_ends_the_watcher():
    watcher = SignalShutdown(log=lambda text: None)
    watcher.install()
    watcher.uninstall()
    assert not watcher._thread.is_alive() and watcher.received is None


PROBE = textwrap.dedent('''
    import os, sys, time
    import rclpy.node
    from std_msgs.msg import String
    from goal_ros.nodes.common import InputErrors, guarded, spin_node

    class SignalProbe(rclpy.node.Node):
        def __init__(self):
            super().__init__('signal_probe')
            self.input_errors = InputErrors(self.get_logger())
            if os.environ.get('PROBE_BUSY'):
                self.pub = self.create_publisher(String, 'probe', 10)
                self.create_timer(0.05, self.busy)
            self.get_logger().info('probe ready')

        def destroy_node(self):
            if os.environ.get('PROBE_BUSY'):    # a slow teardown: the publisher goes first
                self.destroy_publisher(self.pub)
                time.sleep(0.6)
            super().destroy_node()

        @guarded('probe')
        def busy(self):
            self.get_logger().info('busy starts', once=True)
            time.sleep(0.4)                # still running when the signal arrives
            self.pub.publish(String(data='done'))

        def close(self):
            if os.environ.get('PROBE_HANG_CLOSE'):
                self.get_logger().info('close hangs')
                time.sleep(600)

    t = int(sys.argv[1])                # -1: the EventsExecutor
    sys.exit(spin_node(SignalProbe, [], threads=max(t, 0), events=t < 0))
''')


def _probe(tmp_path, domain_id, threads=2, hang_close=False, sigint_ignored=False,
           busy=False):
    script = tmp_path / 'signal_probe.py'
    script.write_text(PROBE)
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    if hang_close:
        env['PROBE_HANG_CLOSE'] = '1'
    if busy:
        env['PROBE_BUSY'] = '1'
    log = tmp_path / 'probe.log'

    def ignore_sigint():              # as a node started from a background shell job
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    p = subprocess.Popen([sys.executable, str(script), str(threads)], env=env,
                         stdout=open(log, 'wb'), stderr=subprocess.STDOUT,
                         preexec_fn=ignore_sigint if sigint_ignored else None)
    deadline = time.monotonic() + 60
    while 'probe ready' not in log.read_text() and time.monotonic() < deadline:
        assert p.poll() is None, log.read_text()
        time.sleep(0.05)
    time.sleep(0.3)                                 # in the executor's wait by now
    return p, log


def _wait(p, log, timeout_s=20):
    try:
        return p.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        pytest.fail(f'no exit within {timeout_s} s:\n{log.read_text()[-2000:]}')


@pytest.mark.parametrize('threads, sig', [(2, signal.SIGTERM), (2, signal.SIGINT),
                                          (0, signal.SIGTERM), (-1, signal.SIGTERM),
                                          (-1, signal.SIGINT)])
def test_an_idle_node_stops_on_one_signal(tmp_path, domain_id, threads, sig):
    p, log = _probe(tmp_path, domain_id, threads)
    p.send_signal(sig)
    assert _wait(p, log) == 0, log.read_text()
    text = log.read_text()
    assert f'{signal.Signals(sig).name} received: stopping' in text
    assert 'shutting down' in text and 'Traceback' not in text, text
    assert 'rosout' not in text, text      # the context outlives the clean-up's log lines


def test_sigint_inherited_as_ignored_still_stops_the_node(tmp_path, domain_id):
    p, log = _probe(tmp_path, domain_id, sigint_ignored=True)
    p.send_signal(signal.SIGINT)
    assert _wait(p, log) == 0, log.read_text()


def test_a_second_signal_ends_a_hanging_clean_up(tmp_path, domain_id):
    p, log = _probe(tmp_path, domain_id, hang_close=True)
    p.send_signal(signal.SIGTERM)
    deadline = time.monotonic() + 20
    while 'close hangs' not in log.read_text() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert 'close hangs' in log.read_text(), log.read_text()
    p.send_signal(signal.SIGINT)
    assert _wait(p, log) == 128 + signal.SIGINT, log.read_text()
    assert 'second signal (SIGINT): exiting without clean-up' in log.read_text()


@pytest.mark.parametrize('threads', [2, -1])
def test_callbacks_still_running_finish_before_the_node_is_destroyed(tmp_path, domain_id,
                                                                     threads):
    """A worker thread's callback cut off by destroy_node met a destroyed publisher and
    logged an InvalidHandle traceback (segmentation_node, once in four tests/ros runs). The
    probe destroys its publisher 0.6 s before the rest, so a callback still sleeping when
    the spin ends publishes into that window unless spin_node waits for it."""
    for _ in range(3):
        p, log = _probe(tmp_path, domain_id, threads, busy=True)
        deadline = time.monotonic() + 10
        while 'busy starts' not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert 'busy starts' in log.read_text(), log.read_text()   # a callback is running
        p.send_signal(signal.SIGTERM)
        assert _wait(p, log) == 0, log.read_text()
        text = log.read_text()
        assert 'Traceback' not in text and 'InvalidHandle' not in text, text
