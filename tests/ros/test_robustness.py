"""A typo does not kill a node: bad start-up parameters exit 2 with the reason; runtime changes
are validated before they apply; absurd inputs are capped; QoS and interfaces interoperate."""

import os
import shutil
import subprocess

import numpy as np
import pytest

from conftest import Spinner, wait_for

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

BAD = [('mapping_node', "input_qos:='fast'"), ('mapping_node', 'camera_xyz_m:=[0.1, 0.2]'),
       ('segmentation_node', "label_source:='magic'"),
       ('imagination_node', "goal_category:='unicorn'"),
       ('planner_node', 'imagine_timeout_s:=-3.0'), ('sim_node', "command_source:='joystick'"),
       ('bringup', "planner_node:goal_category:='unicorn'")]


def test_every_executable_exits_2_on_a_bad_parameter(launcher):
    procs = []
    for name, override in BAD:
        param = override if name == 'bringup' else f'{name}:{override}'
        procs.append((launcher.start(name, extra=['-p', param]), override))
    for proc, override in procs:
        try:
            code = proc.popen.wait(timeout=120)
        except subprocess.TimeoutExpired:
            code = None
        assert code == 2, (proc.name, override, code, proc.log()[-1500:])
        assert 'cannot start' in proc.log(), (proc.name, proc.log()[-1500:])


def _set(ros, node, name, value, answer_s=30):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    client = ros.node.create_client(SetParameters, f'/{node}/set_parameters')
    assert client.wait_for_service(timeout_sec=60)
    req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    fut = client.call_async(req)
    assert wait_for(fut.done, answer_s)
    return fut.result().results[0]


def test_runtime_typo_refused_node_lives_and_volatile_goal_accepted(ros, launcher):
    from nav_msgs.srv import GetMap
    from std_msgs.msg import String
    planner = launcher.start('planner_node')
    imag = launcher.start('imagination_node', ['prior_only:=true'])
    for node, proc in (('planner_node', planner), ('imagination_node', imag)):
        res = _set(ros, node, 'goal_category', 'unicorn')
        assert not res.successful and 'unicorn' in res.reason, res
        assert _set(ros, node, 'goal_category', 'chair').successful
        assert wait_for(lambda: 'goal category: chair' in proc.log(), 20), proc.log()[-1500:]
    # a volatile publisher (as `ros2 topic pub`) is heard too
    pub = ros.node.create_publisher(String, 'goal_category', 10)
    assert wait_for(lambda: pub.get_subscription_count() >= 2, 30)   # the volatile ones

    def heard():
        pub.publish(String(data='bed'))
        return all('goal category: bed' in p.log() for p in (planner, imag))
    assert wait_for(heard, 30, period_s=0.5), (planner.log()[-1000:], imag.log()[-1000:])
    client = ros.node.create_client(GetMap, 'goal/imagine')
    assert client.wait_for_service(timeout_sec=30)
    fut = client.call_async(GetMap.Request())
    assert wait_for(fut.done, 30)                    # still answering
    assert planner.popen.poll() is None and imag.popen.poll() is None


def test_parameter_service_answers_while_every_tick_is_slow(ros):
    """A tick that takes longer than its 20 ms period keeps its callback group busy all the
    time. rclpy offers a ready timer before a ready service, so a parameter service sharing
    that group was starved and set_parameters never answered (seen in CI under load)."""
    import time as _time
    from rclpy.executors import MultiThreadedExecutor
    from goal_ros.nodes.planner_node import PlannerNode

    class SlowTicks(PlannerNode):
        def _on_tick(self):
            _time.sleep(0.03)

    node = SlowTicks(context=ros.context)
    executor = MultiThreadedExecutor(num_threads=2, context=ros.context)
    executor.add_node(node)
    spinner = Spinner(executor)
    try:
        _time.sleep(0.5)                                  # the tick is running back to back
        t0 = _time.monotonic()
        assert _set(ros, 'planner_node', 'goal_category', 'chair', answer_s=10).successful
        assert _time.monotonic() - t0 < 10
        assert node.goal == 'chair'
    finally:
        spinner.stop()
        node.destroy_node()


def test_far_outlier_does_not_make_a_giant_map(ros, launcher):
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import PointCloud2
    from goal_ros import convert as cv
    from goal_ros.nodes.common import CAMERA_PUB_QOS, LATCHED_QOS
    proc = launcher.start('segmentation_node', ["label_source:='cloud'"])
    maps = []
    ros.node.create_subscription(OccupancyGrid, 'goal/map', maps.append, LATCHED_QOS)
    pub = ros.node.create_publisher(PointCloud2, 'goal/cloud', CAMERA_PUB_QOS)
    rng = np.random.default_rng(0)
    pts = np.concatenate([rng.uniform(-2, 2, (2000, 3)) * [1, 1, 0.2] + [0, 0, 0.5],
                          [[1e6, -1e6, 0.5]]]).astype(np.float32)
    assert wait_for(lambda: pub.get_subscription_count() > 0, 30)

    def got():
        pub.publish(cv.arrays_to_cloud(pts, 'odom', 1_000_000_000 + len(maps)))
        return bool(maps)
    assert wait_for(got, 60, period_s=1.0), proc.log()[-1500:]
    m = maps[-1]
    assert m.info.width * m.info.resolution <= 200.5 and m.info.height * m.info.resolution \
        <= 200.5
    assert m.header.frame_id == 'odom'
    assert 'far points left out' in proc.log()


def test_rviz_default_qos_sees_every_output(ros, launcher):
    """rviz2 and Foxglove subscribe reliable + volatile by default: every output matches."""
    from rclpy.qos import QoSProfile
    from goal_ros.bags import OUTPUT_TOPICS, message_class
    for name in ('mapping_node', 'segmentation_node', 'imagination_node', 'planner_node'):
        launcher.start(name)
    topics = [t for t in OUTPUT_TOPICS if t not in ('episode/result',)]
    assert wait_for(lambda: all(ros.node.count_publishers(t) > 0 for t in topics), 90)
    # rviz2's default subscription on every output; kept until the harness closes (destroying
    # a subscription while the harness spins races with its wait set in Jazzy's rclpy)
    subs = {t: ros.node.create_subscription(message_class(OUTPUT_TOPICS[t]), t, lambda m: None,
                                            QoSProfile(depth=5)) for t in topics}

    def unmatched():
        return [t for t, sub in subs.items()
                if sub.get_publisher_count() < ros.node.count_publishers(t)]
    assert wait_for(lambda: not unmatched(), 60), unmatched()
    from rclpy.qos import ReliabilityPolicy
    incompatible = [t for t in topics
                    for info in ros.node.get_publishers_info_by_topic(
                        ros.node.resolve_topic_name(t))
                    if info.qos_profile.reliability != ReliabilityPolicy.RELIABLE]
    assert not incompatible, incompatible


def test_a_node_that_does_not_stop_leaves_its_stacks_in_its_log(launcher):
    """Launcher.stop on a process still running at the deadline: SIGUSR1 first (spin_node
    registers faulthandler), so a hang at shutdown is diagnosable, then SIGKILL."""
    proc = launcher.start('imagination_node', ['prior_only:=true'])
    assert wait_for(lambda: 'imaginer:' in proc.log(), 60), proc.log()[-2000:]
    codes = launcher.stop(sig=0, timeout_s=1.0)        # signal 0: a node that ignores the stop
    assert codes == {'imagination_node': -9}
    log = proc.log()
    assert 'most recent call first' in log and 'spin_node' in log, log[-3000:]


@pytest.mark.skipif(shutil.which('gdb') is None, reason='gdb is not installed')
def test_native_stacks_of_a_node_that_does_not_stop(domain_id, tmp_path):
    """With native_stacks, gdb's backtraces of every thread follow the Python ones (a hang
    in rclpy's C++ shows no Python frame below the call)."""
    from goal_ros.launcher import Launcher
    lx = Launcher(tmp_path / 'logs', domain_id, native_stacks=True)
    proc = lx.start('imagination_node', ['prior_only:=true'])
    try:
        assert wait_for(lambda: 'imaginer:' in proc.log(), 60), proc.log()[-2000:]
        codes = lx.stop(sig=0, timeout_s=1.0)
    finally:
        lx.stop(timeout_s=1.0)
    assert codes == {'imagination_node': -9}
    log = proc.log()
    python_at, native_at = log.find('most recent call first'), log.find('--- native stacks')
    assert 0 <= python_at < native_at, log[-3000:]
    native = log[native_at:]
    assert 'Thread 1' in native and '#0 ' in native, native[:3000]


def test_native_stacks_without_gdb_says_so(tmp_path, monkeypatch):
    from goal_ros import launcher as lm
    monkeypatch.setattr(lm.shutil, 'which', lambda name: None)
    assert lm.write_native_stacks(os.getpid(), tmp_path / 'x.log') is False
    assert not (tmp_path / 'x.log').exists()
