"""rosbag2 record/replay: raw CDR both ways, sqlite3 and MCAP, and live == replayed waypoint."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import wait_for

pytestmark = pytest.mark.ros


def _write_sqlite_bag(path, n=5):
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import Writer
    from rosbags.rosbag2.enums import StoragePlugin
    from rosbags.typesys import Stores, get_typestore
    from std_msgs.msg import String
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        a = w.add_connection('/chatter', 'std_msgs/msg/String', typestore=ts)
        b = w.add_connection('/other', 'std_msgs/msg/String', typestore=ts)
        for i in range(n):
            w.write(a, 1_000_000_000 + i * 10_000_000, serialize_message(String(data=f'm{i}')))
            w.write(b, 1_000_000_000 + i * 10_000_000, serialize_message(String(data='x')))


def test_player_sqlite3_filter_remap_offset_and_clock(ros, tmp_path):
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String
    from goal_ros.bags import BagPlayer, PlayOptions
    bag = tmp_path / 'bag'
    _write_sqlite_bag(bag)
    got, clocks = [], []
    ros.node.create_subscription(String, 'renamed', lambda m: got.append(m.data), 10)
    ros.node.create_subscription(String, 'other', lambda m: got.append('other'), 10)
    from rclpy.qos import qos_profile_sensor_data
    ros.node.create_subscription(Clock, '/clock', clocks.append, qos_profile_sensor_data)
    player = BagPlayer(ros.node, bag, PlayOptions(rate=2.0, clock=True, topics=['/chatter'],
                                                  remap={'/chatter': 'renamed'},
                                                  start_offset_s=0.015))
    assert player.wait_for_subscribers((), 10)
    assert player.play() == 3
    assert wait_for(lambda: len(got) == 3, 10)
    assert got == ['m2', 'm3', 'm4'] and clocks
    player.close()


def test_recorder_writes_mcap_that_rosbags_reads(ros, tmp_path):
    from std_msgs.msg import String
    from goal_ros.bags import BagRecorder, bag_topics, read_messages
    pub = ros.node.create_publisher(String, 'chatter', 10)
    rec = BagRecorder(ros.node, tmp_path / 'out', {'chatter': 'std_msgs/msg/String'})
    assert wait_for(lambda: pub.get_subscription_count() > 0, 10)
    for i in range(4):
        pub.publish(String(data=str(i)))
    assert wait_for(lambda: rec.counts['/chatter'] == 4, 10)
    rec.close()
    assert list((tmp_path / 'out').glob('*.mcap'))
    assert bag_topics(tmp_path / 'out') == {'/chatter': 4}
    assert [m.data for m in read_messages(tmp_path / 'out', 'chatter')] == ['0', '1', '2', '3']


SIM = ['--width', '96', '--height', '72', '--max-steps', '12']
NODES = ['--set', "segmentation_node:label_source:='cloud'",
         '--set', 'imagination_node:n_steps:=2', '--set', 'planner_node:retry_imagine_steps:=0']


@pytest.mark.timeout(280)
def test_recorded_bag_replays_to_the_same_waypoint(tmp_path, domain_id):
    from goal_ros.bags import bag_topics, read_messages
    from goal_ros.convert import stamp_to_ns
    goal = [sys.executable, '-m', 'goal_ros.cli']
    live = tmp_path / 'live'
    r = subprocess.run(goal + ['record', '--out', str(live), '--domain-id', str(domain_id)]
                       + SIM + NODES, capture_output=True, text=True, timeout=200)
    assert r.returncode == 0, r.stdout + r.stderr
    topics = bag_topics(live)
    assert topics['/rgb/image'] > 3 and topics['/odom'] == topics['/rgb/image']
    live_wp = {stamp_to_ns(m.header.stamp): (m.pose.position.x, m.pose.position.y)
               for m in read_messages(live, 'goal/waypoint')}
    out = tmp_path / 'replayed'
    sensors = ['/rgb/image', '/depth/image', '/labels/image', '/camera_info', '/odom',
               '/goal_category']
    r = subprocess.run(goal + ['replay', str(live), '--lockstep', '--record', str(out),
                               '--topics', *sensors, '--linger', '5',
                               '--domain-id', str(domain_id)] + NODES,
                       capture_output=True, text=True, timeout=200)
    assert r.returncode == 0, r.stdout + r.stderr
    replay_wp = {stamp_to_ns(m.header.stamp): (m.pose.position.x, m.pose.position.y)
                 for m in read_messages(out, 'goal/waypoint')}
    assert live_wp, 'the live run produced no waypoint'
    common = sorted(set(live_wp) & set(replay_wp))
    assert common, (live_wp, replay_wp)
    for stamp in common:       # lock-step replay: decision for decision
        np.testing.assert_allclose(replay_wp[stamp], live_wp[stamp], atol=1e-9)
    assert bag_topics(out).get('/goal/map', 0) > 0
