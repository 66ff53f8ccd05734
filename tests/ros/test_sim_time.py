"""use_sim_time:=true on every node: the lock-stepped episode still runs (internal timers run on
the steady clock; sim_node, the /clock source, says it runs on wall time)."""

import json
import signal

import pytest

from conftest import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

SIM = ['house_side_m:=5.0', "house:='2000000'", 'width:=96', 'height:=72', 'max_steps:=6',
       'n_episodes:=1', 'episode_gap_s:=1.0', "target:='table'"]
NODES = {'mapping_node': ['use_label_image:=true'], 'segmentation_node': ["label_source:='cloud'"],
         'imagination_node': ['prior_only:=true'], 'planner_node': []}


def test_episode_runs_on_sim_time(ros, launcher):
    from std_msgs.msg import String
    from goal_ros.nodes.sim_node import RESULTS_QOS
    results = []
    ros.node.create_subscription(String, 'episode/result',
                                 lambda m: results.append(json.loads(m.data)), RESULTS_QOS)
    for name, overrides in NODES.items():
        launcher.start(name, overrides, extra=['-p', 'use_sim_time:=true'])
    sim = launcher.start('sim_node', SIM, extra=['-p', 'use_sim_time:=true'])
    assert wait_for(lambda: results, 200), {p.name: p.log()[-1500:] for p in launcher.procs}
    assert results[0]['steps'] >= 1
    assert 'sim_node is the /clock source' in sim.log()
    codes = launcher.stop(signal.SIGINT)
    assert set(codes.values()) == {0}, {p.name: p.log()[-3000:] for p in launcher.procs
                                        if codes[p.name] != 0}
