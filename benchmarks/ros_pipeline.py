"""ROS pipeline benchmark: camera frame -> action latency, imagine latency, per-node CPU/RSS.

Runs the four GOAL nodes as separate processes (shipped models), a camera feeder in a
process of its own that publishes rgb/depth/camera_info/odom at ``--rate`` Hz (10 by
default) along a scripted walk through the procedural world, and in this process the
recorder of each stage's arrivals plus a client that calls ``imagine`` every
``--imagine-every`` seconds. Prints a markdown table. The frames are rendered before
the timed run, so the feeder costs what a camera driver costs (sessions up to 9 rendered each
frame as it was published, ~30 ms of CPU per frame beside the nodes: ``--render-live``).

  .venv/bin/python benchmarks/ros_pipeline.py                 # 5 minutes at 10 Hz
  .venv/bin/python benchmarks/ros_pipeline.py --duration 60   # quick look
  .venv/bin/python benchmarks/ros_pipeline.py --house-side 8  # a small house: the cloud stops
                                                              # growing, so does memory?

The planner runs in timer mode (``lockstep:=false``, 10 Hz), as on a robot: it keeps acting
on the latest map while an imagine call is out.

Latency: a frame's stamp is carried by cloud -> map -> plan; the planner publishes ``plan``
and ``action`` in the same callback, so latency = time ``plan`` with stamp S arrives - time
frame S was published. Frames the pipeline cannot keep up with are dropped by design
(sensor QoS), so the table also gives the fraction of frames that produced an action. The
stage table says where a frame waits or is lost: the first arrival of stamp S on
``goal/cloud/updates`` (or ``goal/cloud``: mapping_node), ``goal/map`` (segmentation_node)
and ``goal/plan`` (planner_node). (Not ``goal/semantic_map``: one more reader of a 21 MB map
costs the publisher and this process ~50 ms of CPU per map and would skew the figures.)
Memory: RSS sampled every 5 s, each node's child processes too (planner_node's march worker);
"growth" compares the mean of the last fifth of the run with
the mean of the second fifth (after warm-up), split into anonymous memory (the process's own
heap and arrays) and shared memory (pages of Fast DDS's shared-memory segments it touched).

The feeder stands for the camera driver. ``--camera-dds shipped`` (the default) starts it
with the shipped Fast DDS profile, as the README tells a robot user to start theirs
(``FASTRTPS_DEFAULT_PROFILES_FILE=$(goal dds-profile)``); ``--camera-dds default`` leaves it on
Fast DDS's defaults (a 512 KB shared-memory segment), as every run before session 19 did:
then a frame's small messages (camera_info, odom) waited up to 0.5 s behind its images
(msgs_doc/transport.md). The nodes use the shipped profile either way. Per-frame stage
arrivals go to ``OUT/frames.json``, each node's CPU and RSS samples to
``OUT/processes.json``. Until session 20 the feeder published from this process's
main thread while a MultiThreadedExecutor served the recorder: the two shared one GIL, the
executor's wait loop held it ~20 % of the time, and a quarter of the frames left late and in
bursts (14-17 s of delay summed over 60 s), which the nodes then paid for.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PAGE = os.sysconf('SC_PAGE_SIZE')
TICKS = os.sysconf('SC_CLK_TCK')


def proc_sample(pid: int):
    """(cpu seconds, rss MiB, anonymous MiB, file-backed MiB, shared-memory MiB) of a
    process from /proc: ``RssShmem`` holds the pages of Fast DDS's shared-memory segments
    (ours and the peers' we read samples from) that the process has touched."""
    with open(f'/proc/{pid}/stat') as fh:
        parts = fh.read().rsplit(')', 1)[1].split()
    cpu = (int(parts[11]) + int(parts[12])) / TICKS
    with open(f'/proc/{pid}/statm') as fh:
        rss = int(fh.read().split()[1]) * PAGE / 2 ** 20
    kinds = {'RssAnon:': 0.0, 'RssFile:': 0.0, 'RssShmem:': 0.0}
    with open(f'/proc/{pid}/status') as fh:
        for line in fh:
            key = line.split(':', 1)[0] + ':'
            if key in kinds:
                kinds[key] = int(line.split()[1]) / 1024
    return (cpu, rss) + tuple(kinds.values())


def child_processes(pid: int):
    """[(label, pid)] of a node's child processes (planner_node's march worker and the
    resource tracker of its pool), labelled from their command lines."""
    try:
        with open(f'/proc/{pid}/task/{pid}/children') as fh:
            kids = [int(k) for k in fh.read().split()]
    except OSError:
        return []
    out = []
    for kid in kids:
        try:
            with open(f'/proc/{kid}/cmdline', 'rb') as fh:
                cmd = fh.read().replace(b'\0', b' ').decode(errors='replace')
        except OSError:
            continue
        out.append(('resource tracker' if 'resource_tracker' in cmd else 'worker', kid))
    return out


class Feeder:
    """Renders and publishes camera frames at a fixed rate along a scripted walk."""

    def __init__(self, node, house: str, width: int, height: int, house_side_m: float = 0.0):
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import CameraInfo, Image
        from std_msgs.msg import String
        from goal_ros import sim_world
        from goal_ros.nodes.common import CAMERA_PUB_QOS, LATCHED_QOS
        self.scene = sim_world.load_scene(house, house_side_m)
        self.gt = sim_world.ground_truth(self.scene)
        ep = sim_world.sample_episodes(self.scene, self.gt, 1, 0)[0]
        self.sim = sim_world.make_sim(self.scene, width, height, 79.0, 10 ** 9)
        self.sim.reset(ep.start)
        self.target = ep.target
        self.node = node
        self.pubs = {k: node.create_publisher(t, k, CAMERA_PUB_QOS) for k, t in
                     (('rgb/image', Image), ('depth/image', Image),
                      ('camera_info', CameraInfo), ('odom', Odometry))}
        node.create_publisher(String, 'goal_category', LATCHED_QOS).publish(String(data=ep.target))
        self.sent = {}
        self.k = 0
        self.rng = np.random.default_rng(0)
        self.frames = []
        self._walked = 0

    def _next_view(self):
        """(rgb, depth_m, pose) of the walk's next frame; the walk is scripted (forward until
        blocked, then a random turn), not driven by the planner."""
        frame = self.sim.observe()
        out = (frame.rgb, frame.depth_m, self.sim.pose)
        self._walked += 1
        if self._walked % 3 == 0:
            res = self.sim.step('move_forward')
            if res.collided:
                self.sim.step('turn_left' if self.rng.random() < 0.5 else 'turn_right')
        return out

    def prerender(self, n: int) -> None:
        """Render the first ``n`` frames now, so that publishing costs what a camera driver
        costs (serialising), not what rendering costs."""
        self._walked = 0
        self.frames = [self._next_view() for _ in range(n)]

    def publish(self) -> None:
        from goal_ros import convert as cv
        t_ns = 1_000_000_000 + self.k * 100_000_000
        stamp = cv.ns_to_stamp(t_ns)
        if self.k < len(self.frames):
            rgb, depth_m, pose = self.frames[self.k]
        else:
            rgb, depth_m, pose = self._next_view()
        intr = self.sim.camera_cfg.intrinsics
        self.pubs['camera_info'].publish(cv.intrinsics_to_camera_info(intr, 'cam', stamp))
        self.pubs['odom'].publish(cv.pose2d_to_odometry(pose, stamp=stamp))
        self.pubs['depth/image'].publish(cv.depth_m_to_image(depth_m, '32FC1', 'cam', stamp))
        self.pubs['rgb/image'].publish(cv.array_to_image(rgb, 'rgb8', 'cam', stamp))
        self.sent[t_ns] = time.monotonic()
        self.k += 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--duration', type=float, default=300.0, help='seconds of 10 Hz input')
    ap.add_argument('--rate', type=float, default=10.0, help='camera frames per second')
    ap.add_argument('--house', default='1000000', help='house seed (val split: no test tuning)')
    ap.add_argument('--house-side', type=float, default=0.0,
                    help='> 0: a small square house of this side (m) from the seed, whose '
                         'cloud stops growing early (memory growth without map growth)')
    ap.add_argument('--width', type=int, default=320)
    ap.add_argument('--height', type=int, default=240)
    ap.add_argument('--imagine-every', type=float, default=5.0)
    ap.add_argument('--euler-steps', type=int, default=0, help='imagination n_steps (0 = model)')
    ap.add_argument('--render-live', action='store_true',
                    help='render each frame when it is published (sessions <= 9 did): the '
                         'renderer then competes with the nodes for the CPU')
    ap.add_argument('--camera-dds', choices=('shipped', 'default'), default='shipped',
                    help="the feeder's (camera driver's) Fast DDS transport: the shipped "
                         "profile, or Fast DDS's defaults")
    ap.add_argument('--out', default='runs/bench-ros')
    ap.add_argument('--set', action='append', default=[], metavar='NODE:PARAM:=VALUE',
                    help='a parameter override, e.g. segmentation_node:semantic_encoding:=32FC')
    args = ap.parse_args(argv)

    import multiprocessing

    import rclpy
    from nav_msgs.msg import OccupancyGrid
    from nav_msgs.msg import Path as PathMsg
    from nav_msgs.srv import GetMap
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2
    from goal_ros import convert as cv
    from goal_ros.launcher import PIPELINE, Launcher, pid_domain_id
    from goal_ros.nodes.common import CAMERA_PUB_QOS, LATCHED_QOS

    if args.camera_dds == 'shipped':
        from goal_ros.nodes.common import use_shipped_dds_profile
        use_shipped_dds_profile()      # this process and the feeder; the nodes set it themselves
    domain = pid_domain_id()
    lx = Launcher(Path(args.out) / 'logs', domain)
    overrides = {'imagination_node': [f'n_steps:={args.euler_steps}'],
                 'planner_node': ['lockstep:=false', 'control_period_s:=0.1']}
    for item in args.set:
        node_name, sep, assignment = item.partition(':')
        if not sep or ':=' not in assignment or node_name not in PIPELINE:
            raise SystemExit(f'--set {item!r}: expected NODE:PARAM:=VALUE with NODE one of '
                             f'{list(PIPELINE)}')
        overrides.setdefault(node_name, []).append(assignment)
    for name in PIPELINE:
        lx.start(name, overrides.get(name, []))
    # The camera runs in a process of its own, as a driver does: in this one its publishing
    # waited for the recorder's callbacks (one GIL) and frames left in bursts.
    mp = multiprocessing.get_context('spawn')
    ready, go, done = mp.Event(), mp.Event(), mp.Event()
    results = mp.Queue()
    camera = mp.Process(target=feeder_process, name='camera feeder', daemon=True,
                        args=(vars(args), domain, ready, go, done, results))
    camera.start()
    rclpy.init(domain_id=domain, args=[])
    node = rclpy.create_node('ros_pipeline_bench')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spin = threading.Thread(target=ex.spin, daemon=True)
    spin.start()
    imagine_lat = []
    first = {'cloud': {}, 'map': {}, 'plan': {}}     # stage -> stamp -> first arrival (monotonic)

    def arrived(stage, msg):
        first[stage].setdefault(cv.stamp_to_ns(msg.header.stamp), time.monotonic())

    node.create_subscription(PathMsg, 'goal/plan', lambda m: arrived('plan', m), LATCHED_QOS)
    node.create_subscription(OccupancyGrid, 'goal/map', lambda m: arrived('map', m),
                             LATCHED_QOS)
    for topic in ('goal/cloud', 'goal/cloud/updates'):
        node.create_subscription(PointCloud2, topic, lambda m: arrived('cloud', m),
                                 CAMERA_PUB_QOS)
    client = node.create_client(GetMap, 'goal/imagine')
    print(f'waiting for the nodes (domain {domain}) ...', file=sys.stderr)
    client.wait_for_service(timeout_sec=180)
    while not ready.wait(timeout=1.0):
        if not camera.is_alive():
            raise SystemExit(f'the camera feeder exited ({camera.exitcode}) before it started')
    procs = [(p.name, p.popen.pid) for p in lx.procs] + [('camera feeder', camera.pid)]
    samples = {name: [] for name, _ in procs}
    nodes = [(p.name, p.popen.pid) for p in lx.procs]
    go.set()
    t0 = time.monotonic()
    next_sample, next_imagine, pending = t0, t0 + args.imagine_every, None
    while not done.is_set() and camera.is_alive():
        now = time.monotonic()
        if now >= next_sample:
            kids = [(f'{name} {label}', kid) for name, pid in nodes
                    for label, kid in child_processes(pid)]
            for name, pid in procs + kids:
                try:
                    samples.setdefault(name, []).append((now - t0,) + proc_sample(pid))
                except OSError:         # a child that just ended
                    pass
            next_sample += 5.0
        if pending is None and now >= next_imagine:
            pending = (client.call_async(GetMap.Request()), now)
        if pending is not None and pending[0].done():
            if pending[0].result().map.info.width > 0:
                imagine_lat.append(time.monotonic() - pending[1])
            pending, next_imagine = None, time.monotonic() + args.imagine_every
        done.wait(timeout=0.01)
    feed = results.get(timeout=30)
    camera.join(timeout=10)
    codes = lx.stop()
    ex.shutdown()
    spin.join(timeout=5)
    node.destroy_node()
    rclpy.try_shutdown()
    sent = feed['sent']
    stages = {k: {t: v[t] - sent[t] for t in v if t in sent} for k, v in first.items()}
    report(args, len(sent), stages, imagine_lat, samples, feed['elapsed_s'], codes)
    # per frame: when it was sent and when each stage first showed its stamp (seconds after)
    t_start = min(sent.values(), default=0.0)
    frames = [{'stamp_ns': t, 'sent_s': round(at - t_start, 4),
               **{k: (round(v[t], 4) if t in v else None) for k, v in stages.items()}}
              for t, at in sorted(sent.items())]
    (Path(args.out) / 'frames.json').write_text(json.dumps(frames))
    # per node, every 5 s: (seconds since start, CPU seconds, RSS MiB, of which anonymous,
    # file-backed and shared-memory MiB)
    (Path(args.out) / 'processes.json').write_text(json.dumps(
        {name: [[round(float(x), 3) for x in row] for row in rows]
         for name, rows in samples.items()}))
    return 0


def feeder_process(opts: dict, domain: int, ready, go, done, results) -> None:
    """The camera driver's process: renders the walk (unless ``render_live``), says
    ``ready`` once the nodes subscribe, publishes from ``go`` for ``duration`` s at ``rate``
    Hz and puts ``{'sent': {stamp_ns: monotonic s}, 'elapsed_s'}`` on ``results``."""
    import rclpy
    rclpy.init(domain_id=domain, args=[])
    node = rclpy.create_node('ros_pipeline_camera')
    feeder = Feeder(node, opts['house'], opts['width'], opts['height'], opts['house_side'])
    n = int(opts['duration'] * opts['rate'])
    if not opts['render_live']:
        print(f'rendering {n} frames ...', file=sys.stderr)
        feeder.prerender(n)
    while node.count_subscribers('rgb/image') == 0:
        time.sleep(0.1)
    ready.set()
    go.wait()
    t0 = next_frame = time.monotonic()
    while feeder.k < n:
        time.sleep(max(0.0, next_frame - time.monotonic()))
        feeder.publish()
        next_frame += 1.0 / opts['rate']
    results.put({'sent': feeder.sent, 'elapsed_s': time.monotonic() - t0})
    done.set()
    node.destroy_node()
    rclpy.try_shutdown()


def _pct(a, q):
    return float(np.percentile(a, q)) if len(a) else math.nan


def report(args, n_frames, stages, ilat, samples, elapsed, codes) -> None:
    """``stages``: stage -> {stamp: seconds after the frame was sent}; the plan stage's
    are the frame -> action latencies."""
    lat = list(stages['plan'].values())
    load = os.getloadavg()
    square = f' ({args.house_side:g} m square)' if args.house_side > 0 else ''
    print(f'\n## ROS pipeline: {elapsed:.0f} s at {args.rate:g} Hz, {args.width}x{args.height} '
          f'camera, house {args.house}{square}, camera driver on the {args.camera_dds} DDS '
          f'transport '
          f'(CPU, {os.cpu_count()} cores, shared; load average at the end {load[0]:.1f} / '
          f'{load[1]:.1f} / {load[2]:.1f})\n')
    print('| measure | value |')
    print('|---|---|')
    print(f'| frames published (achieved rate) | {n_frames} ({n_frames / elapsed:.1f} Hz) |')
    print(f'| frames that produced an action | {len(lat)} ({len(lat) / max(n_frames, 1):.0%}) |')
    print(f'| frame -> action latency p50 / p90 / max (s) | {_pct(lat, 50):.2f} / '
          f'{_pct(lat, 90):.2f} / {max(lat) if lat else math.nan:.2f} |')
    print(f'| imagine service latency p50 / max (s), {len(ilat)} calls | {_pct(ilat, 50):.2f} / '
          f'{max(ilat) if ilat else math.nan:.2f} |')
    print('\n| stage (first arrival of a frame\'s stamp) | frames reaching it | '
          'latency after the frame p50 / p90 (s) |')
    print('|---|---|---|')
    names = {'cloud': 'cloud update (mapping_node)', 'map': 'map (segmentation_node)',
             'plan': 'plan + action (planner_node)'}
    for key, label in names.items():
        v = list(stages[key].values())
        print(f'| {label} | {len(v)} ({len(v) / max(n_frames, 1):.0%}) | '
              f'{_pct(v, 50):.2f} / {_pct(v, 90):.2f} |')
    print('\n| node | CPU (% of one core) | RSS start (MiB) | RSS end (MiB) | '
          'growth after warm-up (MiB) | of which anonymous / shared memory | exit |')
    print('|---|---|---|---|---|---|---|')
    for name, rows in samples.items():
        if len(rows) < 2:
            continue
        a = np.array(rows)
        cpu = (a[-1, 1] - a[0, 1]) / max(a[-1, 0] - a[0, 0], 1e-9) * 100
        n = len(a)
        early = a[n // 5:2 * n // 5 or 1, 2:].mean(axis=0)
        late = a[-max(n // 5, 1):, 2:].mean(axis=0)
        grow = late - early                 # rss, anonymous, file-backed, shared memory
        print(f'| {name} | {cpu:.0f} | {a[0, 2]:.0f} | {a[-1, 2]:.0f} | {grow[0]:+.1f} | '
              f'{grow[1]:+.1f} / {grow[3]:+.1f} | {codes.get(name)} |')


if __name__ == '__main__':
    sys.exit(main())
