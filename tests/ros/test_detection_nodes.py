"""Perception without false targets, over real DDS (segmentation_node in its own process).

The published semantic map only holds object cells that pass the learned detection rule
(``goal_core.agent.detection.LEARNED_DETECTION``): a spurious labelled voxel of the target,
or an object seen in a single frame, never makes a target cell; a real object does once it
was seen in enough frames. In-process: a segmentation run only feeds new voxels (and their
window) to the network, however large the cloud has grown.
"""

import numpy as np
import pytest

from conftest import wait_for
from goal_core.categories import get_category_set
from goal_core.perception.labels import FLOOR_LABEL

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]

CATS = get_category_set()
TABLE = CATS.to_mp3d21[CATS.index('table')]          # segmentation label id of 'table'
REAL, SPURIOUS, FLASH = (1.02, 0.52), (0.27, 1.52), (2.02, 1.02)


def column(xy, n, label, z0=0.1):
    pts = np.stack([np.full(n, xy[0]), np.full(n, xy[1]), z0 + 0.05 * np.arange(n)], 1)
    return pts, np.full(n, label)


def floor():
    g = (np.arange(60) + 0.5) * 0.05
    xx, yy = np.meshgrid(g, g)
    pts = np.stack([xx.ravel(), yy.ravel(), np.zeros(xx.size)], 1)
    return pts, np.full(len(pts), FLOOR_LABEL)


def frame(k):
    """Frame k's observed voxels: the floor, a real table (8 voxels, every frame), one
    spurious table voxel (every frame) and, in frame 1 only, a table-labelled flash."""
    parts = [floor(), column(REAL, 8, TABLE), column(SPURIOUS, 1, TABLE, z0=0.4)]
    if k == 1:
        parts.append(column(FLASH, 8, TABLE))
    return (np.concatenate([p for p, _ in parts]).astype(np.float32),
            np.concatenate([lab for _, lab in parts]))


class Recorder:
    """A segmenter that records the points of every call and calls everything 'table'."""

    def __init__(self):
        self.calls = []

    def probabilities(self, points, colors):
        from goal_core.perception.labels import NUM_CLASSES
        self.calls.append(np.array(points, np.float64))
        prob = np.zeros((len(points), NUM_CLASSES), np.float32)
        prob[:, TABLE] = 1.0
        return prob


def test_only_real_objects_seen_in_enough_frames_become_target_cells(ros, launcher):
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import PointCloud2
    from goal_ros import convert as cv
    from goal_ros.nodes.common import CAMERA_PUB_QOS, LATCHED_QOS
    maps, grids = {}, {}
    # the object cells, what planner_node and imagination_node read
    ros.node.create_subscription(PointCloud2, 'goal/semantic_map/objects',
                                 lambda m: maps.__setitem__(cv.stamp_to_ns(m.header.stamp), m),
                                 LATCHED_QOS)
    ros.node.create_subscription(OccupancyGrid, 'goal/map', lambda m: grids.__setitem__(
        cv.stamp_to_ns(m.header.stamp), m), LATCHED_QOS)
    pub = ros.node.create_publisher(PointCloud2, 'goal/cloud/updates', CAMERA_PUB_QOS)
    proc = launcher.start('segmentation_node', ["label_source:='cloud'", "input_qos:='reliable'",
                                                'min_map_size_m:=2.0', 'map_margin_m:=0.5'])
    assert wait_for(lambda: pub.get_subscription_count() > 0, 60), proc.log()[-2000:]
    tables = {}
    for k in (1, 2, 3, 4):
        stamp = k * 10 ** 9
        pts, labels = frame(k)
        pub.publish(cv.arrays_to_cloud(pts, 'odom', stamp, labels=labels))
        assert wait_for(lambda: stamp in maps and stamp in grids, 30), proc.log()[-2000:]
        arrays = cv.grid_to_arrays(grids[stamp])           # the semantic map's geometry
        geo = arrays.geometry
        smap = cv.SemanticCells(maps[stamp], arrays.values, geo, CATS).semantic_map()
        tables[k] = smap.category('table') > 0.5
        assert smap.objects.max() <= 1.0

    def at(xy):
        r, c = geo.world_to_cell(*xy)
        return int(r), int(c)
    assert not tables[1].any() and not tables[2].any()    # seen in 1 and 2 frames: not yet
    for k in (3, 4):                                       # seen in 3 frames: detected
        assert tables[k].sum() == 1 and tables[k][at(REAL)], np.argwhere(tables[k])
        assert not tables[k][at(SPURIOUS)] and not tables[k][at(FLASH)]
    assert proc.popen.poll() is None


def test_a_segmentation_run_feeds_only_new_voxels_to_the_network(ros):
    from rclpy.parameter import Parameter
    from goal_ros import convert as cv
    from goal_ros.nodes.segmentation_node import SegmentationNode
    node = SegmentationNode(context=ros.context, parameter_overrides=[
        Parameter('label_source', value='model'), Parameter('model_path', value='/nonexistent'),
        Parameter('segment_async', value=False), Parameter('segment_every', value=1),
        Parameter('incremental.min_new_voxels', value=1),
        Parameter('publish_gap_ratio', value=0.0)])           # one map per cloud here
    try:
        rec = Recorder()
        node.segmenter = node.incremental.segmenter = rec
        total = 0
        for k in range(6):                                  # the cloud grows patch by patch
            g = (np.arange(10) + 0.5) * 0.05
            xx, yy = np.meshgrid(3.0 * k + g, g)
            patch = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.3)], 1)
            for t in (0, 1, 2):                             # each patch seen in 3 frames
                node._cloud(cv.arrays_to_cloud(patch, 'odom', (10 * k + t + 1) * 10 ** 8),
                            full=False)
            total += len(patch)
            assert len(node.store) == total
            # one run per new patch, on that patch only (plus no context: it lies alone)
            assert len(rec.calls) == k + 1 and len(rec.calls[-1]) == len(patch)
            assert np.abs(rec.calls[-1][:, 0] - 3.0 * k).max() < 0.5
        assert node.segmented_voxels == total and node.segmentations == 6
        assert node.last_outputs, 'no map published'
        out = node.last_outputs
        smap = cv.SemanticCells(out['objects'], cv.grid_to_arrays(out['map']).values,
                                node.geometry, CATS).semantic_map()
        assert smap.obstacle.any()                          # the patches at 0.30 m
        # every patch: 100 table voxels at 0.30 m seen in 3 frames, 1 per cell: < 5 per cell
        assert not smap.objects.any()
    finally:
        node.destroy_node()


class Unsure:
    """A segmenter whose labels and confidences depend on the call: every pass relabels
    the voxels of its window (and the context fusion mixes them with earlier passes)."""

    def __init__(self):
        self.calls = 0

    def probabilities(self, points, colors):
        from goal_core.perception.labels import NUM_CLASSES
        self.calls += 1
        prob = np.full((len(points), NUM_CLASSES), 1e-4, np.float32)
        object_like = points[:, 2] > 0.15
        x = points[object_like, 0]
        table = np.where(x < 1.5, 0.99, np.cos(self.calls + 3 * x) ** 2)  # table or floor
        prob[object_like, TABLE] = table
        prob[object_like, FLOOR_LABEL] = 1 - table
        prob[~object_like, FLOOR_LABEL] = 1.0
        return prob / prob.sum(axis=1, keepdims=True)


def test_maps_from_the_changed_rows_equal_maps_from_the_whole_cloud(ros):
    """segmentation_node updates its map and detections from the rows the store's messages
    wrote and the segmenter relabelled; after every cloud they equal the projection and the
    detection rule of the whole labelled cloud."""
    from rclpy.parameter import Parameter
    from goal_core.agent.detection import detect_voxel_cells
    from goal_core.perception.projection import category_index, project_to_map
    from goal_ros import convert as cv
    from goal_ros.nodes.segmentation_node import SegmentationNode
    node = SegmentationNode(context=ros.context, parameter_overrides=[
        Parameter('label_source', value='model'), Parameter('model_path', value='/nonexistent'),
        Parameter('segment_async', value=False), Parameter('segment_every', value=1),
        Parameter('incremental.min_new_voxels', value=1),
        Parameter('publish_gap_ratio', value=0.0)])
    hints = []
    update = node.live.update

    def recording_update(*args, rows=None):
        hints.append(rows is not None)
        return update(*args, rows=rows)
    try:
        node.segmenter = node.incremental.segmenter = Unsure()
        node.live.update = recording_update
        rng = np.random.default_rng(11)
        xy = rng.uniform(0, 3, (30, 2))
        columns = np.c_[np.repeat(xy, 8, axis=0), np.tile(0.2 + 0.05 * np.arange(8), 30)]
        floor_pts = np.c_[rng.uniform(0, 3, (300, 2)), np.zeros(300)]
        node._cloud(cv.arrays_to_cloud(np.r_[columns, floor_pts].astype(np.float32), 'odom',
                                       10 ** 8), full=False)
        for k in range(1, 25):
            stamp = (k + 1) * 10 ** 8
            if k % 2:                       # columns seen again: only their sightings change
                pts = columns.reshape(30, 8, 3)[rng.random(30) < 0.5].reshape(-1, 3)
            else:                           # a few voxels beside one column: the pass
                j = rng.integers(30)        # relabels the column, which is not in the message
                pts = np.c_[xy[j] + rng.uniform(0.1, 0.2, (6, 2)) * rng.choice([-1, 1], 2),
                            0.3 + 0.05 * np.arange(6)]
            node._cloud(cv.arrays_to_cloud(pts.astype(np.float32), 'odom', stamp), full=False)
            if k == 12:                     # the whole cloud, in place (every row written)
                node._cloud(cv.arrays_to_cloud(node.store.points.copy(), 'odom', stamp + 1),
                            full=True)
            cfg = node.params.config
            labels, conf = node.incremental.labels_of()
            want_map = project_to_map(node.store.points, labels, conf, node.geometry,
                                      cfg.projection, CATS)
            np.testing.assert_array_equal(node.live.semantic_map().data, want_map.semantic.data)
            np.testing.assert_array_equal(cv.grid_to_arrays(node.last_outputs['map']).values,
                                          cv.semantic_to_occupancy(want_map.semantic))
            want = detect_voxel_cells(node.store.points, category_index(labels, CATS), conf,
                                      node.store.sightings, node.geometry, len(CATS),
                                      cfg.detection)
            got = node.detections.detections()
            np.testing.assert_array_equal(got.cells, want.cells)
            np.testing.assert_array_equal(got.candidates, want.candidates)
        assert want.cells.size > 0 and (labels == TABLE).any() and node.segmentations > 5
        assert len(hints) >= 25                     # every cloud made a map
        assert sum(hints) >= len(hints) - 4         # all but a few maps read changed rows only
    finally:
        node.destroy_node()


def test_clouds_queued_behind_a_slow_map_are_merged_into_the_next_one(ros):
    """publish_gap_ratio: while the gap after a map runs, clouds are only merged; the map
    that follows carries all of them and the newest stamp (no backlog of whole maps)."""
    from rclpy.parameter import Parameter
    from goal_ros import convert as cv
    from goal_ros.nodes.segmentation_node import SegmentationNode
    node = SegmentationNode(context=ros.context, parameter_overrides=[
        Parameter('label_source', value='cloud'), Parameter('publish_gap_ratio', value=100.0)])
    try:
        g = (np.arange(10) + 0.5) * 0.05
        xx, yy = np.meshgrid(g, g)
        patch = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, 0.3)], 1)
        node._cloud(cv.arrays_to_cloud(patch, 'odom', 10 ** 8), full=False)
        assert cv.stamp_to_ns(node.last_outputs['map'].header.stamp) == 10 ** 8  # at once
        first = node.last_outputs
        for k in range(1, 5):                       # arrive during the gap: merged only
            node._cloud(cv.arrays_to_cloud(patch + [k, 0, 0], 'odom', (k + 1) * 10 ** 8),
                        full=False)
        assert node.last_outputs is first and node.deferred == 3 and len(node.store) == 500
        node.next_publish_t = 0.0                   # the gap has passed
        node._publish_pending()
        grid = node.last_outputs['map']
        assert cv.stamp_to_ns(grid.header.stamp) == 5 * 10 ** 8
        values = cv.grid_to_arrays(grid).values
        assert (values != -1).sum() == 500          # all five patches in the one map
        node._publish_pending()                     # nothing new: nothing published
        assert node.last_outputs['map'] is grid
        # nobody views the dense map, the picture or the labelled cloud: none is built
        assert set(node.last_outputs) == {'map', 'objects'}
        from sensor_msgs.msg import Image, PointCloud2
        from goal_ros.nodes.common import CAMERA_PUB_QOS, LATCHED_QOS
        for topic in ('goal/semantic_map', 'goal/semantic_map/image'):
            ros.node.create_subscription(Image, topic, lambda m: None, LATCHED_QOS)
        ros.node.create_subscription(PointCloud2, 'goal/labeled_cloud', lambda m: None,
                                     CAMERA_PUB_QOS)
        assert wait_for(lambda: node.pub_pic.get_subscription_count() > 0
                        and node.pub_sem.get_subscription_count() > 0
                        and node.pub_cloud.get_subscription_count() > 0, 30)
        node._cloud(cv.arrays_to_cloud(patch, 'odom', 6 * 10 ** 8), full=False)
        node.next_publish_t = 0.0
        node._publish_pending()
        out = node.last_outputs
        assert set(out) == {'map', 'objects', 'semantic_map', 'labeled_cloud', 'picture'}
        assert out['semantic_map'].encoding == '8UC23'                  # the default
        # the dense map and grid + object cells are the same map
        arrays = cv.grid_to_arrays(out['map'])
        dense = cv.image_to_semantic_map(out['semantic_map'], arrays.geometry, CATS)
        cells = cv.SemanticCells(out['objects'], arrays.values, arrays.geometry,
                                 CATS).semantic_map()
        assert np.array_equal(dense.data[:2], cells.data[:2])
        assert np.abs(dense.data - cells.data).max() <= 1 / 510 + 1e-6
        cloud = node.last_outputs['labeled_cloud']
        assert cloud.width * cloud.height == 500 and 'label' in [f.name for f in cloud.fields]
    finally:
        node.destroy_node()


def test_planner_withdraws_a_stop_when_the_newest_map_lost_the_target(ros):
    from rclpy.parameter import Parameter
    from goal_core.geometry import Pose2D
    from goal_core.maps import MapGeometry, SemanticMap
    from goal_core.planning.actions import VelocityCommand
    from goal_core.planning.local import ShortTermGoal
    from goal_core.planning.planner import PlanResult
    from goal_ros import convert as cv
    from goal_ros import core
    from goal_ros.nodes.planner_node import PlannerNode
    node = PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('goal_category', value='table'), Parameter('planner.stop_distance_m',
                                                             value=0.8)])
    try:
        geo = MapGeometry(60, 60, (-1.0, -1.0), 0.05)

        def pair(stamp, with_table):
            sm = SemanticMap.empty(geo, CATS)
            sm.data[0] = 1.0
            if with_table:
                sm.category('table')[20:24, 20:24] = 1.0        # around (0.1, 0.1)
            return (stamp, cv.array_to_grid(cv.semantic_to_occupancy(sm), geo, 'map', stamp),
                    cv.semantic_to_object_cells(sm, 'map', stamp))
        node.latest = pair(5, True)
        assert node._target_still_detected(Pose2D(0.8, 0.1, 0.0))       # 0.65 m away
        assert not node._target_still_detected(Pose2D(1.5, 1.5, 0.0))   # 1.9 m away
        node.latest = pair(6, False)                  # the newest map dropped the table
        assert not node._target_still_detected(Pose2D(0.8, 0.1, 0.0))
        assert node.stats['stops_withdrawn'] == 2
        stop = PlanResult('stop', VelocityCommand(0.0, 0.0),
                          ShortTermGoal((0, 0), 0.0, True, np.zeros((1, 2), int)), 0.0, True, True)
        turn = core.without_stop(stop, node.params.config.planner)
        assert (turn.action, turn.stop, turn.velocity.linear_mps) == ('turn_left', False, 0.0)
        assert turn.velocity.angular_rps > 0
    finally:
        node.destroy_node()


def test_planner_timer_only_fills_the_gaps_between_maps(ros, monkeypatch):
    """Timer mode: a new map is decided on at once; the timer acts again only when no
    decision came within the control period (it does not add decisions on top of maps)."""
    from rclpy.parameter import Parameter
    from goal_ros.nodes import planner_node as pn
    node = pn.PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=False), Parameter('control_period_s', value=0.5)])
    try:
        ticks, now = [], [100.0]
        monkeypatch.setattr(pn.time, 'monotonic', lambda: now[0])
        monkeypatch.setattr(node, '_on_tick', lambda: ticks.append(now[0]))
        node.last_decision_t = 100.0                    # a map was just decided on
        for t in (100.1, 100.3, 100.5, 100.7):
            now[0] = t
            node._on_timer()
        assert ticks == [100.5, 100.7]                  # 0.5 s after it, each period
        node2 = pn.PlannerNode(context=ros.context, parameter_overrides=[
            Parameter('lockstep', value=True)])
        try:
            monkeypatch.setattr(node2, '_on_tick', lambda: ticks.append('lockstep'))
            node2.last_decision_t = now[0]
            node2._on_timer()                           # lock-step polls every tick
            assert ticks[-1] == 'lockstep'
        finally:
            node2.destroy_node()
    finally:
        node.destroy_node()


def test_planner_on_a_timer_acts_on_the_frame_that_asks_for_a_waypoint(ros, monkeypatch):
    """Lock-step holds the frame that calls ``imagine`` until the answer (the in-process
    agent imagines before it acts); on a timer the same frame is acted on at once, toward a
    frontier, so no frame goes without an action while the call is out."""
    from rclpy.parameter import Parameter
    from goal_core.geometry import Pose2D
    from goal_core.maps import MapGeometry, SemanticMap
    from goal_ros import convert as cv
    from goal_ros.nodes.planner_node import PlannerNode
    geo = MapGeometry(60, 60, (-1.0, -1.0), 0.05)
    sm = SemanticMap.empty(geo, CATS)
    sm.data[0][:, :30] = 1.0                         # the left half seen, free; no table
    grid = cv.array_to_grid(cv.semantic_to_occupancy(sm), geo, 'map', 5)
    sem = cv.semantic_to_object_cells(sm, 'map', 5)
    pose = Pose2D(-0.5, 0.5, 0.0)
    for lockstep, acted in ((True, []), (False, ['frontier'])):
        node = PlannerNode(context=ros.context, parameter_overrides=[
            Parameter('goal_category', value='table'), Parameter('lockstep', value=lockstep)])
        try:
            calls, modes = [], []
            monkeypatch.setattr(node, '_call_imagine', lambda stamp: calls.append(stamp) or True)
            monkeypatch.setattr(node, '_act', lambda stamp, g, p, goal, is_target, mode,
                                plan=None: modes.append((stamp, mode)))
            node.latest = (5, grid, sem)
            node._decide(5, grid, sem, pose, allow_imagine=True)
            assert calls == [5]
            assert modes == [(5, m) for m in acted]
        finally:
            node.destroy_node()


def test_planner_does_not_take_a_published_waypoint_inside_an_invalid_area(ros):
    """imagination_node does not know which waypoints proved unreachable: the planner keeps
    its published waypoint only outside the invalid areas, else takes the most likely cell
    outside them (before, the same unreachable waypoint came back on every call)."""
    from goal_core.maps import MapGeometry
    from goal_ros import convert as cv
    from goal_ros.nodes.planner_node import PlannerNode
    node = PlannerNode(context=ros.context)
    try:
        geo = MapGeometry(40, 40, (0.0, 0.0), 0.1)
        values = np.zeros((40, 40), np.float32)
        values[10, 30] = 0.9                  # the peak: where the node's waypoint lies
        values[30, 5] = 0.5                   # the next best cell
        grid = cv.array_to_grid(cv.probability_to_grid_values(values), geo, 'map', 7)
        peak = tuple(float(v) for v in geo.cell_to_world(10, 30))
        node.waypoints[7] = peak
        assert node._choose_waypoint(grid) == peak
        node.invalid.append(peak + (0.5,))
        x, y = node._choose_waypoint(grid)
        assert geo.world_to_cell(x, y) == (30, 5)
        assert node.stats['waypoints_forbidden'] == 1
    finally:
        node.destroy_node()


def test_planner_backs_off_when_a_fresh_waypoint_was_never_reachable(ros):
    """A waypoint unreachable since it was chosen (the robot cut off) is dropped and the
    next ``retry_imagine_steps`` decisions explore without a call; one that was reachable
    once and then is not is replaced at once, as the rule says."""
    import math
    from goal_core.geometry import Pose2D
    from goal_core.maps import MapGeometry
    from goal_ros.nodes.planner_node import PlannerNode
    node = PlannerNode(context=ros.context)
    try:
        geo = MapGeometry(40, 40, (0.0, 0.0), 0.1)
        retry = node.params.config.retry_imagine_steps

        class Plan:
            def __init__(self, d):
                self.distance_m = d
        node.waypoint_xy, node.waypoint_reached = (1.0, 1.0), False
        assert not node._needs_new_waypoint(Pose2D(3.0, 3.0, 0.0), Plan(math.inf), geo)
        assert node.waypoint_xy is None and node.no_waypoint_steps == retry
        assert node.stats['waypoints_never_reachable'] == 1
        assert node.invalid and node.invalid[-1][:2] == (1.0, 1.0)
        for _ in range(retry):                       # no goal: explore, no call
            assert not node._needs_new_waypoint(Pose2D(3.0, 3.0, 0.0), None, geo)
        assert node._needs_new_waypoint(Pose2D(3.0, 3.0, 0.0), None, geo)
        node.waypoint_xy, node.waypoint_reached = (2.0, 2.0), False
        assert not node._needs_new_waypoint(Pose2D(3.0, 3.0, 0.0), Plan(1.0), geo)
        assert node.waypoint_reached                 # reachable once ...
        assert node._needs_new_waypoint(Pose2D(3.0, 3.0, 0.0), Plan(math.inf), geo)
        assert node.stats['waypoints_never_reachable'] == 1 and node.no_waypoint_steps == 0
    finally:
        node.destroy_node()
