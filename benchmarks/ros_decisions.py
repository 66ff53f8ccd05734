"""Node work per frame without DDS: the four GOAL nodes in one process, callbacks called directly.

A scripted walk (the ``ros_pipeline`` feeder's) renders frames; each frame goes through
mapping_node -> segmentation_node -> planner_node (``--ticks`` decisions per map: the first
on the new map, the rest on the same map, as a 10 Hz timer does while maps come slower) and,
when the planner asks, imagination_node's ``imagine`` (its waypoint message delivered to the
planner first, as over DDS). Other publishers are replaced by recorders,
so the figures are the nodes' own CPU time per callback, with no transport. Prints a
markdown table; ``--actions FILE`` writes the planner's actions (JSON) to compare two
versions decision for decision; ``--profile NODE`` adds a cProfile listing; ``--memory`` lists the numpy arrays each node
holds (by attribute path) after the first fifth of the frames and at the end, the growth a
longer run would show in RSS.

  .venv/bin/python benchmarks/ros_decisions.py --frames 150 --ticks 3
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--frames', type=int, default=150)
    ap.add_argument('--ticks', type=int, default=3, help='planner decisions per map')
    ap.add_argument('--house', default='1000000', help='house seed (val split)')
    ap.add_argument('--actions', default='', help='write the actions to this JSON file')
    ap.add_argument('--profile', default='', choices=('', 'mapping', 'segmentation',
                                                      'planner', 'imagine'))
    ap.add_argument('--profile-lines', type=int, default=30, help='rows of the listing')
    ap.add_argument('--memory', action='store_true',
                    help='list the numpy arrays each node holds, early and at the end')
    args = ap.parse_args(argv)
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    import rclpy
    import torch
    from nav_msgs.srv import GetMap
    from std_msgs.msg import String
    from goal_ros import convert as cv
    from goal_ros import sim_world
    from goal_ros.launcher import params_file
    from goal_ros.nodes.imagination_node import ImaginationNode
    from goal_ros.nodes.mapping_node import MappingNode
    from goal_ros.nodes.planner_node import PlannerNode
    from goal_ros.nodes.segmentation_node import SegmentationNode
    from goal_core.threads import limit_threads
    limit_threads(1)
    rclpy.init(args=['--ros-args', '--params-file', params_file(),
                     '-p', 'planner_node:lockstep:=false',
                     '-p', 'planner_node:control_period_s:=0.1',
                     '-p', 'segmentation_node:segment_async:=false'])
    scene = sim_world.load_scene(args.house)
    ep = sim_world.sample_episodes(scene, sim_world.ground_truth(scene), 1, 0)[0]
    sim = sim_world.make_sim(scene, 320, 240, 79.0, 10 ** 9)
    sim.reset(ep.start)
    rng = np.random.default_rng(0)
    mp, sg, pn, im = MappingNode(), SegmentationNode(), PlannerNode(), ImaginationNode()
    outbox, actions = {}, []

    def record(pub, key):
        pub.publish = lambda m: outbox.setdefault(key, []).append(m)
    record(mp.pub, 'cloud')
    record(mp.pub_updates, 'updates')
    record(sg.pub_map, 'map')
    record(sg.pub_objects, 'objects')
    pn.pub_action.publish = lambda m: actions.append(m.data)
    # imagination_node's waypoint reaches the planner before the answer, as over DDS
    im.pub_waypoint.publish = pn.on_waypoint
    for pub in (sg.pub_cloud, sg.pub_pic, pn.pub_cmd, pn.pub_plan, im.pub_imagined):
        pub.publish = lambda m: None
    pn.on_goal(String(data=ep.target))
    im.on_goal(String(data=ep.target))
    names = ('mapping', 'segmentation', 'planner (new map)', 'planner (same map)', 'imagine')
    times = {k: [] for k in names}
    prof = cProfile.Profile() if args.profile else None

    def timed(name, fn, *a):
        on = prof is not None and name.startswith(args.profile)
        if on:
            prof.enable()
        t = time.perf_counter()
        out = fn(*a)
        times[name].append(time.perf_counter() - t)
        if on:
            prof.disable()
        return out

    def frame_in(msgs):
        mp.on_info(msgs[0])
        mp.on_odom(msgs[1])
        mp.on_depth(msgs[2])
        mp.on_rgb(msgs[3])

    def clouds_in():
        for m in outbox.pop('cloud', []):
            sg.on_cloud(m)
        for m in outbox.pop('updates', []):
            sg.on_update(m)

    held_early, rss_early = None, float("nan")
    for k in range(args.frames):
        if args.memory and k == args.frames // 5:
            held_early = {n.get_name(): held_arrays(n) for n in (mp, sg, pn, im)}
            rss_early = rss_mib()
        stamp = cv.ns_to_stamp(1_000_000_000 + k * 100_000_000)
        frame = sim.observe()
        odom = cv.pose2d_to_odometry(sim.pose, stamp=stamp)
        msgs = [cv.intrinsics_to_camera_info(sim.camera_cfg.intrinsics, 'cam', stamp), odom,
                cv.depth_m_to_image(frame.depth_m, '32FC1', 'cam', stamp),
                cv.array_to_image(frame.rgb, 'rgb8', 'cam', stamp)]
        timed('mapping', frame_in, msgs)
        pn.on_odom(odom)
        timed('segmentation', clouds_in)
        for m in outbox.pop('map', []):
            pn.on_map(m)
            im.on_map(m)
        for m in outbox.pop('objects', []):
            pn.on_objects(m)
            im.on_objects(m)
        for i in range(args.ticks):
            timed('planner (new map)' if i == 0 else 'planner (same map)', pn._on_tick)
            if pn.pending is not None:     # serve the call at once, as a free service would
                resp = timed('imagine', im.on_imagine, GetMap.Request(), GetMap.Response())

                class Done:
                    def result(self):
                        return resp
                pn._on_imagined(Done(), pn.pending[0])
        if k % 3 == 2:
            if sim.step('move_forward').collided:
                sim.step('turn_left' if rng.random() < 0.5 else 'turn_right')
    g = sg.geometry
    load = os.getloadavg()
    print(f'\n## Node work per callback, in process ({args.frames} frames, {args.ticks} '
          f'decisions per map, {g.width}x{g.height} map at the end; load average '
          f'{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}, {os.cpu_count()} cores)\n')
    print('| callback | calls | mean (ms) | p50 | p90 | max |')
    print('|---|---|---|---|---|---|')
    for name in names:
        a = np.asarray(times[name]) * 1e3
        if len(a):
            print(f'| {name} | {len(a)} | {a.mean():.1f} | {np.percentile(a, 50):.1f} | '
                  f'{np.percentile(a, 90):.1f} | {a.max():.1f} |')
    print(f'\nplanner: {pn.stats}; {len(actions)} actions')
    if args.actions:
        Path(args.actions).write_text(json.dumps(actions))
    if args.memory:
        late = {n.get_name(): held_arrays(n) for n in (mp, sg, pn, im)}
        report_memory(held_early, late, args.frames)
        arrays = [sum(sum(d.values()) for d in h.values()) / 2 ** 20 for h in (held_early, late)]
        rss_late = rss_mib()
        print(f'\nthis process (all four nodes): RSS {rss_early:.0f} -> {rss_late:.0f} MiB '
              f'({rss_late - rss_early:+.0f}); numpy arrays held {arrays[0]:.0f} -> '
              f'{arrays[1]:.0f} MiB ({arrays[1] - arrays[0]:+.0f})')
    if prof is not None:
        pstats.Stats(prof).sort_stats('cumulative').print_stats(args.profile_lines)
    for node in (mp, sg, pn, im):
        node.destroy_node()
    rclpy.try_shutdown()
    return 0


def rss_mib() -> float:
    """This process's resident set size (MiB, Linux /proc)."""
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    return float('nan')


def held_arrays(root, max_depth: int = 6) -> dict:
    """{attribute path: bytes} of the numpy arrays reachable from ``root`` through
    attributes, dict values, lists and tuples (each array counted once, at its first path;
    views count their base's bytes once)."""
    out, seen = {}, set()

    def walk(obj, path, depth):
        if id(obj) in seen or depth > max_depth:
            return
        seen.add(id(obj))
        if isinstance(obj, np.ndarray):
            base = obj if obj.base is None else obj.base
            if isinstance(base, np.ndarray) and id(base) not in seen:
                seen.add(id(base))
                out[path] = out.get(path, 0) + base.nbytes
            elif base is obj:
                out[path] = out.get(path, 0) + obj.nbytes
            return
        if isinstance(obj, (str, bytes, int, float, bool, type(None))):
            return
        if isinstance(obj, dict):
            for key, value in list(obj.items())[:10000]:
                walk(value, f'{path}[{key!r}]', depth + 1)
            return
        if isinstance(obj, (list, tuple)) or type(obj).__name__ == 'deque':
            for i, value in enumerate(list(obj)[:10000]):
                walk(value, f'{path}[{i}]', depth + 1)
            return
        mod = type(obj).__module__ or ''
        if not (mod.startswith('goal') or mod.startswith('__main__')):
            return              # rclpy handles, torch modules (weights are not growth)
        for name, value in getattr(obj, '__dict__', {}).items():
            walk(value, f'{path}.{name}', depth + 1)
    walk(root, type(root).__name__, 0)
    return out


def report_memory(early: dict, late: dict, frames: int) -> None:
    print(f'\n## numpy arrays held per node: after {frames // 5} frames -> after {frames} '
          '(MiB; top rows by size at the end)\n')
    print('| node | array (attribute path) | early | end | growth |')
    print('|---|---|---:|---:|---:|')
    mib = 1 / 2 ** 20
    for node, paths in late.items():
        before = (early or {}).get(node, {})
        total_e, total_l = sum(before.values()) * mib, sum(paths.values()) * mib
        for path, size in sorted(paths.items(), key=lambda kv: -kv[1])[:8]:
            e = before.get(path, 0) * mib
            print(f'| {node} | `{path}` | {e:.1f} | {size * mib:.1f} | {size * mib - e:+.1f} |')
        print(f'| {node} | **all arrays** | {total_e:.1f} | {total_l:.1f} | '
              f'{total_l - total_e:+.1f} |')


if __name__ == '__main__':
    sys.exit(main())
