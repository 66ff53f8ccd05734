"""The five executables started bare (no params file, no -p) run the ObjectNav loop: 640x480
frames get through the default QoS and transport, a map arrives and the robot acts."""

import signal

import pytest

from conftest import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
NODES = ('sim_node', 'mapping_node', 'segmentation_node', 'imagination_node', 'planner_node')


def test_bare_executables_map_and_act(ros, launcher):
    from nav_msgs.msg import OccupancyGrid
    from std_msgs.msg import String
    from goal_ros.nodes.common import LATCHED_QOS, RELIABLE_QOS
    maps, actions = [], []
    ros.node.create_subscription(OccupancyGrid, 'goal/map', maps.append, LATCHED_QOS)
    ros.node.create_subscription(String, 'action', lambda m: actions.append(m.data),
                                 RELIABLE_QOS)
    launcher.params = ''                       # defaults only: the dataclasses
    for name in NODES:
        launcher.start(name)
    logs = lambda: {p.name: p.log()[-1500:] for p in launcher.procs}  # noqa: E731
    assert wait_for(lambda: maps, 200), logs()
    assert maps[0].info.width > 0 and maps[0].header.frame_id == 'odom'
    assert wait_for(lambda: len(actions) >= 3, 150), logs()
    assert all(launcher.alive().values()), logs()
    codes = launcher.stop(signal.SIGINT, timeout_s=60)
    assert set(codes.values()) == {0}, (codes, logs())
    sim = next(p for p in launcher.procs if p.name == 'sim_node').log()
    assert 'frame copies re-sent' in sim
