"""Node helpers without DDS: stamp sync, error reporting, label memory, planning masks."""

import logging
from pathlib import Path

import numpy as np
import pytest
from std_msgs.msg import Header

from goal_core.categories import get_category_set
from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry, SemanticMap
from goal_ros import convert as cv
from goal_ros import planning as pl
from goal_ros.nodes.common import InputErrors, StampSync
from goal_ros.viz import semantic_map_picture

from conftest import DomainClaim   # at import: other folders' conftest.py take the name later


class _Msg:
    def __init__(self, ns):
        self.header = Header(stamp=cv.ns_to_stamp(ns))


def test_stamp_sync_matches_exact_stamps_and_drops_old():
    s = StampSync(('a', 'b'), queue=2)
    assert s.add('a', _Msg(1)) is None
    assert s.add('a', _Msg(2)) is None
    done = s.add('b', _Msg(2))
    assert done is not None and cv.stamp_to_ns(done[0].header.stamp) == 2
    assert s.add('b', _Msg(1)) is None       # stamp 1 was dropped with the match at 2
    for t in (3, 4, 5):
        s.add('a', _Msg(t))
    assert len(s._pending) <= 3


def test_input_errors_log_once_per_cause(caplog):
    log = logging.getLogger('t')
    errs = InputErrors(log)
    with caplog.at_level(logging.ERROR):
        for _ in range(3):
            errs.report('odom', cv.FrameError('bad frame'))
        errs.report('odom', cv.PoseError('nan'))
    assert len(caplog.records) == 2 and errs.total() == 4


def test_waypoint_from_probability_respects_forbidden():
    prob = np.zeros((4, 5))
    prob[1, 2], prob[3, 4] = 0.9, 0.5
    forb = np.zeros((4, 5), bool)
    assert pl.waypoint_from_probability(prob, forb) == (1, 2)
    forb[1, 2] = True
    assert pl.waypoint_from_probability(prob, forb) == (3, 4)
    assert pl.waypoint_from_probability(np.zeros((2, 2)), np.zeros((2, 2), bool)) is None


def test_disk_mask_and_grids():
    geo = MapGeometry(20, 20, (0.0, 0.0), 0.1)
    m = pl.disk_mask(geo, (1.0, 1.0), 0.2)
    assert m[10, 10] and m.sum() in (9, 12, 13) and not m[0, 0]
    values = np.zeros((20, 20), np.int8)
    values[:, 15] = 100
    g = pl.grids_from_values(values, geo, Pose2D(0.5, 0.5, 0.0),
                             __import__('goal_core.planning.config',
                                        fromlist=['PlannerConfig']).PlannerConfig())
    assert g.occupied[:, 15].all() and g.agent_cell == (5, 5)
    assert not g.traversible[:, 15].any()


def test_picture_is_north_up():
    sm = SemanticMap.empty(MapGeometry(3, 2), get_category_set('hm3d6'))
    sm.data[1, 0, 0] = 1.0   # obstacle at the lowest row
    pic = semantic_map_picture(sm)
    assert pic.shape == (3, 2, 3)
    assert tuple(pic[2, 0]) != tuple(pic[0, 0])   # drawn at the bottom of the picture


@pytest.mark.ros
def test_every_node_module_has_main():
    import importlib
    for n in ('mapping', 'segmentation', 'imagination', 'planner', 'sim'):
        assert callable(importlib.import_module(f'goal_ros.nodes.{n}_node').main)
    from goal_ros import bringup
    assert callable(bringup.main)


def test_planner_stops_beside_a_target_across_other_furniture():
    """The stop region grows across object cells (a counter in front of the target) but
    not across walls: the node derives ``walls`` from the semantic map, not from every
    occupied cell."""
    from goal_core.planning.config import PlannerConfig
    from goal_ros import core
    cats = get_category_set('hm3d6')
    geo = MapGeometry(60, 60)
    sm = SemanticMap.empty(geo, cats)
    target, other = cats.channel('bed'), cats.channel('sofa')
    sm.data[target, 25:36, 10:15] = 1.0          # the target
    sm.data[other, 5:56, 15:20] = 1.0            # a long sofa right in front of it
    sm.data[1] = sm.data[2:].max(axis=0)         # obstacle channel: every object cell
    sm.data[0] = (sm.data[1] == 0).astype(np.float32)
    values = np.where(sm.data[1] > 0, 100, 0).astype(np.int8)
    pose = Pose2D(*geo.cell_to_world(30, 30), 0.0)   # 0.8 m from the bed, beyond the sofa
    cfg = PlannerConfig()
    g = pl.grids_from_values(values, geo, pose, cfg)
    goal = sm.data[target] > 0
    assert g.walls is None and g.goal_walls is g.occupied
    blocked = core.plan_step(g.traversible, goal, pose, geo, cfg, True, g.known, g.goal_walls)
    assert not blocked.stop                      # every occupied cell counted as a wall
    g.walls = core.wall_mask(sm, cfg) & g.occupied
    assert not g.walls.any()                     # only furniture here, no walls
    result = core.plan_step(g.traversible, goal, pose, geo, cfg, True, g.known, g.goal_walls)
    assert result.stop
    sm.data[1, :, 21] = 1.0                      # a real wall between the sofa and the robot
    values[:, 21] = 100
    g = pl.grids_from_values(values, geo, pose, cfg)
    g.walls = core.wall_mask(sm, cfg) & g.occupied
    assert g.walls[:, 21].all()
    assert not core.plan_step(g.traversible, goal, pose, geo, cfg, True, g.known,
                              g.goal_walls).stop


def test_domain_claims_are_exclusive_across_processes():
    """Two suites side by side never share a domain: a claimed id is skipped by another
    process starting from the same id, and freed on release."""
    import subprocess
    import sys
    here = str(Path(__file__).resolve().parent)
    a, b = DomainClaim(), DomainClaim()
    try:
        assert a.domain_id != b.domain_id
        # the other process claims every id it can get (other suites may hold a few)
        code = ('import sys; sys.path.insert(0, %r); import conftest\n'
                'ids, held = set(), []\n'
                'while True:\n'
                '    try: held.append(conftest.DomainClaim())\n'
                '    except RuntimeError: break\n'
                '    ids.add(held[-1].domain_id)\n'
                'print(%d in ids, %d in ids, len(ids) >= 90)' % (here, a.domain_id, b.domain_id))
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             timeout=60)
        assert out.stdout.split() == ['False', 'False', 'True'], out.stdout + out.stderr
    finally:
        a.release()
        b.release()
    again = DomainClaim()
    again.release()


def test_every_says_yes_once_per_period(monkeypatch):
    from goal_ros.nodes import common
    now = [100.0]
    monkeypatch.setattr(common.time, 'monotonic', lambda: now[0])
    gate = common.Every(5.0)
    seen = []
    for t in (100.0, 101.0, 104.9, 105.0, 106.0, 111.0):
        now[0] = t
        seen.append(gate())
    assert seen == [True, False, False, True, False, True]
