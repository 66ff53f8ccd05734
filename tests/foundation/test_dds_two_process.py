"""Two separate processes exchange a latched message and a service call over Fast DDS."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip('rclpy')

pytestmark = pytest.mark.ros
PEER = Path(__file__).with_name('dds_peer.py')


def wait_for(predicate, timeout: float = 20.0, period: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return predicate()


def test_message_and_service_across_processes():
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    domain = 20 + os.getpid() % 70
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    token = f'{os.getpid()}-{time.time_ns()}'
    peer = subprocess.Popen([sys.executable, str(PEER), token], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init(context=ctx, domain_id=domain)
    node = Node('dds_test', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        received = []
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(String, 'greeting', lambda m: received.append(m.data), qos)
        assert wait_for(lambda: received, 30.0), 'no latched message from the peer process'
        assert received[0] == f'hello {token}'

        client = node.create_client(Trigger, 'ping')
        assert client.wait_for_service(timeout_sec=30.0)
        for k in (1, 2):
            future = client.call_async(Trigger.Request())
            assert wait_for(future.done, 20.0)
            assert future.result().success and future.result().message == f'pong {k}'
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        peer.send_signal(signal.SIGINT)
        try:
            rc = peer.wait(timeout=20)
        except subprocess.TimeoutExpired:
            peer.kill()
            rc = peer.wait()
    assert rc == 0, f'peer did not shut down cleanly (rc={rc}): {peer.stdout.read()[-2000:]}'
