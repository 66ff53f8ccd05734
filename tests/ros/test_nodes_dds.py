"""Multi-process tests over real DDS: each node is its own process, like `ros2 run`."""

import array
import json
import signal
import time

import numpy as np
import pytest

from conftest import wait_for

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]

TINY_SIM = ['house_side_m:=5.0', "house:='2000000'", 'width:=96', 'height:=72',
            'max_steps:=60', 'n_episodes:=1', 'episode_gap_s:=1.0', "target:='table'"]
FAST_NODES = {'mapping_node': ['use_label_image:=true', "fixed_frame:='odom'"],
              'segmentation_node': ["label_source:='cloud'"],
              'imagination_node': ['prior_only:=true'],
              'planner_node': ['planner.stop_distance_m:=2.5', "fixed_frame:='odom'"]}


def _start_pipeline(launcher, sim=True):
    for name, overrides in FAST_NODES.items():
        launcher.start(name, overrides)
    if sim:
        launcher.start('sim_node', TINY_SIM)


def test_episode_reaches_stop(ros, launcher):
    from std_msgs.msg import String
    from goal_ros.nodes.sim_node import RESULTS_QOS
    results, actions = [], []
    ros.node.create_subscription(String, 'episode/result', lambda m: results.append(
        json.loads(m.data)), RESULTS_QOS)
    # deeper than the episode (max_steps 60): a spinner behind under load loses no action
    sub = ros.node.create_subscription(String, 'action', lambda m: actions.append(m.data), 100)
    _start_pipeline(launcher, sim=False)
    # The sim starts only once this probe is matched to the planner's action publisher:
    # a volatile subscription misses whatever is published before the match.
    assert wait_for(lambda: sub.get_publisher_count() > 0, 120), \
        {p.name: p.log()[-2000:] for p in launcher.procs}
    launcher.start('sim_node', TINY_SIM)
    assert wait_for(lambda: results, 200), {p.name: p.log()[-2000:] for p in launcher.procs}
    assert results[0]['stopped'], results
    # The result (sim_node) and the 'stop' that ended the episode (planner_node) come from two
    # processes on two topics: the result can be taken first (seen at load ~4). Wait for the
    # planner's last action, then compare the two streams.
    steps = results[0]['steps']
    assert wait_for(lambda: len(actions) >= steps, 30), (steps, len(actions), actions[-3:])
    assert actions[-1] == 'stop' and len(actions) == steps, (steps, len(actions), actions[-3:])
    assert all(launcher.alive().values())
    codes = launcher.stop(signal.SIGTERM)
    assert set(codes.values()) == {0}, {p.name: p.log()[-1500:] for p in launcher.procs}


def _semantic_inputs(stamp_ns=5, frame='map', kind='32FC'):
    """(semantic map, grid, geometry): ``kind`` '8UC'/'32FC' gives the dense Image,
    'objects' the object-cell cloud (segmentation_node's, what the nodes read by default)."""
    from goal_core.categories import get_category_set
    from goal_core.maps import MapGeometry, SemanticMap
    from goal_ros import convert as cv
    geo = MapGeometry(40, 50, (-1.0, -1.0), 0.05)
    sm = SemanticMap.empty(geo, get_category_set())
    sm.data[0, 10:30, 10:30] = 1.0
    sm.data[1, 10:30, 30] = 1.0
    sm.data[sm.categories.channel('bed'), 12:16, 12:16] = 1.0
    sem = (cv.semantic_to_object_cells(sm, frame, stamp_ns) if kind == 'objects'
           else cv.semantic_map_to_image(sm, frame, stamp_ns, kind))
    return sem, cv.array_to_grid(cv.semantic_to_occupancy(sm), geo, frame, stamp_ns), geo


def _call(ros, client, timeout_s=30.0):
    from nav_msgs.srv import GetMap
    fut = client.call_async(GetMap.Request())
    assert wait_for(fut.done, timeout_s)
    return fut.result().map


def _imagination_inputs(ros, objects=True):
    """Latched publishers of imagination_node's inputs: semantic_map/objects (or the dense
    semantic_map), map, goal_category."""
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import Image, PointCloud2
    from std_msgs.msg import String
    from goal_ros.nodes.common import LATCHED_QOS
    sem = ((PointCloud2, 'goal/semantic_map/objects') if objects
           else (Image, 'goal/semantic_map'))
    return (ros.node.create_publisher(*sem, LATCHED_QOS),
            ros.node.create_publisher(OccupancyGrid, 'goal/map', LATCHED_QOS),
            ros.node.create_publisher(String, 'goal_category', LATCHED_QOS))


def test_imagine_service_answers_and_fails_cleanly(ros, launcher):
    from nav_msgs.srv import GetMap
    from std_msgs.msg import String
    proc = launcher.start('imagination_node', ['prior_only:=true', "fixed_frame:='map'"])
    client = ros.node.create_client(GetMap, 'goal/imagine')
    assert client.wait_for_service(timeout_sec=60)
    empty = _call(ros, client)                      # no map, no goal: empty, node stays up
    assert empty.info.width == 0 and empty.header.frame_id == 'map'
    from sensor_msgs.msg import Image
    from goal_ros import convert as cv
    from goal_ros.nodes.common import LATCHED_QOS
    imagined = []
    ros.node.create_subscription(Image, 'goal/imagined_map', imagined.append, LATCHED_QOS)
    pub_sem, pub_map, pub_goal = _imagination_inputs(ros)
    sem, grid, geo = _semantic_inputs(kind='objects')    # segmentation_node's output
    pub_sem.publish(sem)
    pub_map.publish(grid)
    pub_goal.publish(String(data='chair'))
    assert wait_for(lambda: 'goal category: chair' in proc.log(), 20)
    answer = None

    def served():
        nonlocal answer
        answer = _call(ros, client)
        return answer.info.width > 0
    assert wait_for(served, 30, period_s=0.5), proc.log()[-3000:]
    assert (answer.info.width, answer.info.height) == (geo.width, geo.height)
    assert answer.info.origin.position.x == -1.0 and answer.header.stamp.nanosec == 5
    vals = np.asarray(answer.data, np.int8)
    assert vals.min() >= 0 and vals.max() <= 100
    assert 'not served: no goal category' in proc.log()
    # the whole imagined map goes to whoever listens, float32, in the map's geometry
    assert wait_for(lambda: imagined, 20)
    from goal_core.categories import get_category_set
    full = cv.image_to_semantic_map(imagined[-1], geo, get_category_set())
    assert imagined[-1].encoding == '32FC23' and imagined[-1].header.stamp.nanosec == 5
    assert full.data[0, 10:30, 10:30].min() > 0.99          # observed cells kept
    assert proc.popen.poll() is None


def test_a_call_before_the_goal_category_waits_for_it(ros, launcher):
    """The planner can hear the simulator's goal before imagination_node does: a call made
    in that gap is held (``wait_for_map_s``) and served once the goal arrives, not answered
    empty (which made a live run and its replay choose different waypoints)."""
    import threading
    from nav_msgs.srv import GetMap
    from std_msgs.msg import String
    # the dense Image input of another mapper (segmentation_node's encoding)
    proc = launcher.start('imagination_node', ['prior_only:=true', "fixed_frame:='map'",
                                               "semantic_input:='image'"])
    client = ros.node.create_client(GetMap, 'goal/imagine')
    assert client.wait_for_service(timeout_sec=60)
    pub_sem, pub_map, pub_goal = _imagination_inputs(ros, objects=False)
    sem, grid, geo = _semantic_inputs(kind='8UC')
    pub_sem.publish(sem)
    pub_map.publish(grid)
    assert wait_for(lambda: pub_map.get_subscription_count() > 0, 20)
    time.sleep(1.0)                                  # the maps are in; the goal is not
    timer = threading.Timer(1.0, lambda: pub_goal.publish(String(data='chair')))
    timer.start()
    try:
        answer = _call(ros, client)
    finally:
        timer.cancel()
    assert (answer.info.width, answer.info.height) == (geo.width, geo.height), proc.log()[-2000:]
    assert 'not served' not in proc.log()


def _bad_messages():
    """(topic, message, cause) for every subscribed topic and every kind of bad input."""
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import CameraInfo
    from std_msgs.msg import String
    from goal_core.geometry import Pose2D
    from goal_ros import convert as cv
    rgb = cv.array_to_image(np.zeros((4, 4, 3), np.uint8), 'rgb8', 'cam')
    rgb.encoding = 'xyz8'                                            # unknown encoding
    depth = cv.depth_m_to_image(np.ones((4, 4)), '32FC1', 'cam')
    depth.data = array.array('B', bytes(depth.data)[:-3])            # truncated
    info = CameraInfo(width=4, height=4)                             # uncalibrated
    odom = cv.pose2d_to_odometry(Pose2D(0, 0, 0), 'world')           # unknown frame
    odom_nan = cv.pose2d_to_odometry(Pose2D(0, 0, 0))
    odom_nan.pose.pose.position.x = float('nan')                     # NaN
    cloud = cv.arrays_to_cloud(np.zeros((5, 3)), 'odom')
    cloud.point_step = 8                                             # point_step mismatch
    huge = cv.arrays_to_cloud(np.zeros((1, 3)), 'odom')
    huge.width, huge.row_step = 10 ** 9, 12 * 10 ** 9                # absurd size
    sem, grid, _ = _semantic_inputs(frame='odom', kind='objects')
    cells = cv.cloud_to_array(sem).copy()
    cells['channel'][0] = 40                                         # no category channel
    sem = cv.array_to_cloud(cells, 'odom')
    grid.info.width = 10 ** 8                                        # absurd size
    wp = PoseStamped()
    wp.header.frame_id = 'base_link'                                 # unknown frame
    return [
        ('mapping_node', 'rgb/image', rgb, "wrong encoding 'xyz8'"),
        ('mapping_node', 'depth/image', depth, 'ImageError: truncated'),
        ('mapping_node', 'camera_info', info, 'CameraInfoError'),
        ('mapping_node', 'odom', odom, 'FrameError'),
        ('mapping_node', 'odom', odom_nan, 'PoseError'),
        ('segmentation_node', 'goal/cloud', cloud, 'point_step'),
        ('segmentation_node', 'goal/cloud', huge, 'absurd'),
        ('imagination_node', 'goal/semantic_map/objects', sem, 'channel 40'),
        ('imagination_node', 'goal/map', grid, 'absurd'),
        ('imagination_node', 'goal_category', String(data='unicorn'), 'unknown category'),
        ('planner_node', 'goal_category', String(data='unicorn'), 'unknown category'),
        ('planner_node', 'goal/semantic_map/objects', sem, 'channel 40'),
        ('planner_node', 'goal/map', grid, 'absurd'),
        ('sim_node', 'action', String(data='fly'), "unknown action 'fly'"),
        ('planner_node', 'goal/waypoint', wp, 'FrameError'),
        ('planner_node', 'odom', odom, 'FrameError'),
    ]


def test_bad_input_logged_once_per_cause_nodes_keep_serving(ros, launcher):
    from nav_msgs.srv import GetMap
    from goal_ros.nodes.common import LATCHED_QOS
    _start_pipeline(launcher, sim=False)
    launcher.start('sim_node', TINY_SIM[:-1] + ['max_steps:=1000'])   # a live robot meanwhile
    procs = {p.name: p for p in launcher.procs}
    cases = _bad_messages()
    pubs = {}
    for _, topic, msg, _ in cases:
        if topic not in pubs:
            latched = topic in ('goal/semantic_map/objects', 'goal/map', 'goal_category',
                                'goal/waypoint')
            pubs[topic] = ros.node.create_publisher(type(msg), topic,
                                                    LATCHED_QOS if latched else 10)
    readers = {t: len({n for n, tt, _, _ in cases if tt == t}) for t in pubs}
    assert wait_for(lambda: all(p.get_subscription_count() >= readers[t]
                                for t, p in pubs.items()), 60)
    for node, topic, msg, cause in cases:
        def logged():
            return f'bad input on {topic}' in procs[node].log() and cause in procs[node].log()
        for _ in range(20):   # latched readers keep one message: the live robot's may win
            for _ in range(3):                   # repeated: still one log line per cause
                pubs[topic].publish(msg)
            if wait_for(logged, 1.0):
                break
        assert logged(), (node, topic, procs[node].log()[-1500:])
    for node, topic, msg, cause in cases:
        lines = [ln for ln in procs[node].log().splitlines()
                 if f'bad input on {topic}:' in ln and cause in ln]
        assert len(lines) == 1, (node, topic, lines)
    assert all(launcher.alive().values())
    # Still serving: once the pipeline has published a map of its own (under load the
    # first one can come after the bad inputs are all logged), a call is answered in it.
    from nav_msgs.msg import OccupancyGrid
    grids = []
    ros.node.create_subscription(OccupancyGrid, 'goal/map', lambda m: grids.append(
        m.info.width) if m.info.width < 10 ** 8 else None, LATCHED_QOS)
    assert wait_for(lambda: grids, 120), procs['segmentation_node'].log()[-1500:]
    client = ros.node.create_client(GetMap, 'goal/imagine')
    assert client.wait_for_service(timeout_sec=20)
    # That first map can still miss imagination_node: its latched readers keep one sample,
    # and the bad object cells published for planner_node's case on the same topic can
    # replace it before the node takes it (seen at load ~4: "no semantic_map received yet").
    # Until the node holds a map of the live pipeline it refuses (an empty map, logged); ask
    # until it answers in one.
    answers = []

    def served():
        answers.append(_call(ros, client))
        return answers[-1].info.width > 0
    assert wait_for(served, 120, period_s=1.0), procs['imagination_node'].log()[-1500:]
    assert answers[-1].header.frame_id == 'odom', procs['imagination_node'].log()[-1500:]
    # clean shutdown: SIGINT for two, SIGTERM for two
    for i, p in enumerate(launcher.procs):
        p.popen.send_signal(signal.SIGINT if i % 2 else signal.SIGTERM)
    codes = {p.name: p.popen.wait(timeout=60) for p in launcher.procs}
    assert set(codes.values()) == {0}, codes
    assert all('shutting down' in p.log() for p in launcher.procs)
    assert not any('Traceback' in p.log() for p in launcher.procs), \
        {p.name: p.log()[p.log().find('Traceback'):][:1500] for p in launcher.procs
         if 'Traceback' in p.log()}


def test_plan_to_service_plans_and_refuses_cleanly(ros, launcher):
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import OccupancyGrid, Odometry
    from nav_msgs.srv import GetPlan
    from sensor_msgs.msg import PointCloud2
    from goal_core.geometry import Pose2D
    from goal_ros import convert as cv
    from goal_ros.nodes.common import LATCHED_QOS
    proc = launcher.start('planner_node')
    client = ros.node.create_client(GetPlan, 'goal/plan_to')
    assert client.wait_for_service(timeout_sec=60)

    def call(goal_xy, frame='map'):
        req = GetPlan.Request()
        req.start = cv.pose2d_to_pose_stamped(Pose2D(-0.4, -0.4, 0.0))
        req.goal = PoseStamped()
        req.goal.header.frame_id = frame
        req.goal.pose = cv.pose2d_to_pose(Pose2D(*goal_xy, 0.0))
        req.tolerance = 0.1
        fut = client.call_async(req)
        assert wait_for(fut.done, 20)
        return fut.result().plan
    assert len(call((0.3, -0.4)).poses) == 0            # no map yet: empty plan, node up
    sem, grid, geo = _semantic_inputs(kind='objects')
    ros.node.create_publisher(PointCloud2, 'goal/semantic_map/objects', LATCHED_QOS).publish(sem)
    ros.node.create_publisher(OccupancyGrid, 'goal/map', LATCHED_QOS).publish(grid)
    ros.node.create_publisher(Odometry, 'odom', 10)
    plan = None

    def planned():
        nonlocal plan
        plan = call((0.3, -0.4))
        return len(plan.poses) > 1
    assert wait_for(planned, 30, period_s=0.5), proc.log()[-2000:]
    end = plan.poses[-1].pose.position
    assert abs(end.x - 0.3) < 0.15 and abs(end.y + 0.4) < 0.15 and plan.header.frame_id == 'map'
    assert len(call((0.3, -0.4), frame='world').poses) == 0   # unknown frame refused
    assert "frame_id 'world'" in proc.log() and proc.popen.poll() is None


def test_bringup_runs_everything_in_one_process(ros, launcher):
    import json
    from std_msgs.msg import String
    from goal_ros.nodes.sim_node import RESULTS_QOS
    results = []
    ros.node.create_subscription(String, 'episode/result', lambda m: results.append(
        json.loads(m.data)), RESULTS_QOS)
    args = [f'-p sim_node:{o}' for o in TINY_SIM + ['max_steps:=8']]
    args += [f'-p {n}:{o}' for n, items in FAST_NODES.items() for o in items]
    launcher.params = ''
    proc = launcher.start('bringup', extra=' '.join(args).split())
    assert wait_for(lambda: results, 150), proc.log()[-3000:]
    assert results[0]['steps'] <= 8
    proc.popen.send_signal(signal.SIGINT)
    assert proc.popen.wait(timeout=30) == 0


def test_sim_holds_the_first_frame_until_the_named_recorder_is_matched(ros, launcher):
    """`goal record` names its recorder in wait_for_nodes: frames sent before its readers are
    matched would be missing from the bag (the replay then decided on other frames)."""
    import time
    import rclpy
    from sensor_msgs.msg import CameraInfo, Image
    from nav_msgs.msg import Odometry
    from goal_ros.nodes.common import CAMERA_PUB_QOS
    got = []
    ros.node.create_subscription(Image, 'rgb/image', got.append, CAMERA_PUB_QOS)
    proc = launcher.start('sim_node', TINY_SIM + ["wait_for_nodes:=['late_recorder']"])
    assert wait_for(lambda: 'waiting for late_recorder' in proc.log(), 60), proc.log()[-1500:]
    time.sleep(2.0)
    assert got == []                          # an rgb subscriber alone is not enough now
    recorder = rclpy.create_node('late_recorder', context=ros.context)
    heard = {}
    for topic, cls in (('rgb/image', Image), ('depth/image', Image), ('labels/image', Image),
                       ('camera_info', CameraInfo), ('odom', Odometry)):
        recorder.create_subscription(cls, topic, lambda m, t=topic: heard.setdefault(t, m),
                                     CAMERA_PUB_QOS)
    ros.executor.add_node(recorder)
    try:
        assert wait_for(lambda: len(heard) == 5, 60), (sorted(heard), proc.log()[-1500:])
        first = min(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in got)
        assert heard['rgb/image'].header.stamp == got[0].header.stamp   # the first frame
        assert first == 1.0
    finally:
        ros.spinner.remove_node(recorder)
