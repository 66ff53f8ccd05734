"""ROS sub-commands of ``goal``: ``record``, ``replay`` and ``demo`` (rclpy imported lazily).

* ``goal demo``: sim_node + the four nodes as separate processes over DDS, a few ObjectNav
  episodes, SR/SPL/DTS, what each node did; leaves a rerun recording and an MCAP bag.
* ``goal record``: drives sim_node episodes through the nodes; MCAP bag of the sensor topics.
* ``goal replay BAG``: plays any rosbag2 (sqlite3 or MCAP) into the nodes like ``ros2 bag
  play`` and can record the nodes' outputs to a second bag.

Ctrl-C, SIGTERM or an error at any point (while the nodes start, while episodes run, while
a bag plays) stops the nodes and closes the bags, so what is left is a bag that ``goal
replay`` and rosbags read: interrupted runs exit with 130, failed ones with 1.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from goal_ros import interrupts
from goal_ros.config import SimNodeConfig
from goal_ros.lockstep import LockStepGate, subscribe_actions

INTERRUPTED = 130       # exit status after SIGINT/SIGTERM (the shell's 128 + SIGINT)


def _common_sim(p: argparse.ArgumentParser, episodes: int, max_steps: int) -> None:
    p.add_argument('--episodes', type=int, default=episodes, help='ObjectNav episodes')
    p.add_argument('--house', default='2000000',
                   help="house seed (test split by default) or scene file")
    p.add_argument('--house-side', type=float, default=0.0,
                   help='> 0: a small square house of this side in metres')
    p.add_argument('--max-steps', type=int, default=max_steps,
                   help='steps per episode (default: %(default)s)')
    p.add_argument('--width', type=int, default=160, help='camera width (pixels)')
    p.add_argument('--height', type=int, default=120, help='camera height (pixels)')
    p.add_argument('--target', default='', help='fixed target category (default: sampled)')
    p.add_argument('--timeout', type=float, default=900.0, help='give up after this many s')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID (default: '
                   'from the pid)')
    _set_option(p)


def _set_option(p) -> None:
    p.add_argument('--set', action='append', default=[], metavar='NODE:NAME:=VALUE',
                   help='parameter override for one node (repeatable), e.g. '
                        "--set imagination_node:prior_only:=true")


def register(subparsers) -> None:
    p = subparsers.add_parser('demo', help='end-to-end ObjectNav demo over DDS (5 processes)')
    # the benchmark's step budget (the embodiment's, 500): a shorter one caps what any policy
    # can reach (frontier finds 31 % of the benchmark's targets within 100 steps, 85 % in 500)
    _common_sim(p, episodes=3, max_steps=SimNodeConfig().max_steps)
    p.add_argument('--out', default=None, help='output folder (default runs/demo-<time>)')
    p.add_argument('--no-rerun', action='store_true', help='skip the rerun recording')
    p.add_argument('--euler-steps', type=int, default=0,
                   help='imagination Euler steps per call (0 = the model card\'s, as in the '
                        'benchmark; the paper uses 96: ~1 min per call on 2 CPU cores)')
    p.set_defaults(func=run_demo)

    p = subparsers.add_parser('record', help='drive sim_node episodes; MCAP bag of sensors')
    _common_sim(p, episodes=1, max_steps=100)
    p.add_argument('--out', required=True, help='bag folder to create')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    p.set_defaults(func=run_record)

    p = subparsers.add_parser('replay', help='play a rosbag2 into the nodes (ros2 bag play)')
    p.add_argument('bag', help='rosbag2 folder (sqlite3 or MCAP)')
    p.add_argument('--rate', type=float, default=1.0, help='playback speed factor (> 0)')
    p.add_argument('--loop', action='store_true',
                   help='play again from the start until Ctrl-C (time jumps back; nodes reset)')
    p.add_argument('--clock', action='store_true', help='publish /clock from bag time')
    p.add_argument('--start-offset', type=float, default=0.0, help='seconds into the bag')
    p.add_argument('--topics', nargs='*', default=(), help='only these topics')
    p.add_argument('--remap', nargs='*', default=(), metavar='OLD:=NEW',
                   help='publish a bag topic under another name')
    p.add_argument('--record', default=None, help="record the nodes' outputs to this bag")
    p.add_argument('--no-nodes', action='store_true', help='only play (nodes run elsewhere)')
    p.add_argument('--linger', type=float, default=10.0,
                   help='seconds to keep the nodes after the last message')
    p.add_argument('--domain-id', type=int, default=None)
    p.add_argument('--lockstep', action='store_true',
                   help='after each camera frame wait for the planner\'s action before the next '
                        '(as the simulator does; a recorded episode then replays decision for '
                        'decision)')
    p.add_argument('--params', action='append', default=[], metavar='FILE',
                   help='extra ROS params file for the nodes, after the shipped one (e.g. '
                        'config/robots/realsense_d435_diffdrive.yaml); repeatable')
    _set_option(p)
    p.set_defaults(func=run_replay)
    p = subparsers.add_parser(
        'dds-profile', help="print the shipped Fast DDS profile's path (for a camera driver: "
        'export FASTRTPS_DEFAULT_PROFILES_FILE=$(goal dds-profile))')
    p.set_defaults(func=run_dds_profile)


def run_dds_profile(args) -> int:
    """Print the path of ``config/fastdds_goal.xml``: the nodes use it on their own; a
    camera driver started with it sends each frame whole through one shared-memory buffer
    (msgs_doc/transport.md: with Fast DDS's defaults its small messages waited up to 0.5 s)."""
    from goal_core.assets import find_asset
    from goal_ros.nodes.common import DDS_PROFILE
    try:
        print(find_asset(DDS_PROFILE))
    except FileNotFoundError as exc:
        print(f'goal dds-profile: {exc}', file=sys.stderr)
        return 1
    return 0


def _domain(args) -> int:
    import os
    from goal_ros.launcher import pid_domain_id
    if args.domain_id is not None:
        return args.domain_id
    env = os.environ.get('ROS_DOMAIN_ID')
    return int(env) if env else pid_domain_id()


def _user_overrides(args):
    out = {}
    for item in args.set:
        node, _, rest = item.partition(':')
        if not rest or ':=' not in rest:
            raise SystemExit(f'--set needs NODE:NAME:=VALUE, got {item!r}')
        out.setdefault(node, []).append(rest)
    return out


def _sim_overrides(args):
    from goal_ros.runs import sim_overrides
    return sim_overrides(args.episodes, args.house, args.max_steps, args.width, args.height,
                         args.house_side, args.target) + _user_overrides(args).get('sim_node', [])


def _pipeline_overrides(args=None):
    from goal_ros.runs import PIPELINE_OVERRIDES
    out = {k: list(v) for k, v in PIPELINE_OVERRIDES.items()}
    for node, items in (_user_overrides(args) if args is not None else {}).items():
        out.setdefault(node, []).extend(items)
    return out


def _interrupted(what: str) -> None:
    print(f'interrupted: {what}', flush=True)


def _run_episodes(pipe, args):
    """Start the nodes, then the simulator, and wait for the episodes; the nodes stop and the
    bag is closed whatever happens (errors too). Returns (ok, interrupted, run)."""
    ok, interrupted = False, False
    try:
        pipe.start_pipeline(_pipeline_overrides(args))
        if not pipe.wait_ready():
            print('warning: the nodes did not all come up; starting the simulator anyway')
        # a recording must hold the first frame: the simulator waits for the recorder
        sim = _sim_overrides(args) + ([f"wait_for_nodes:=['{pipe.observer.get_name()}']"]
                                      if pipe.records_camera else [])
        pipe.start('sim_node', sim)
        t0 = time.monotonic()

        def progress(k, r):
            print(f"  episode {k + 1}/{args.episodes} ({r.get('target', '?')}): "
                  f"{'success' if r.get('success') else 'failed'} after {r.get('steps', '?')} "
                  f'steps, {time.monotonic() - t0:.0f} s', flush=True)
        ok = pipe.wait_results(args.episodes, args.timeout, progress)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        run = pipe.finish(not ok)
    return ok, interrupted, run


def run_record(args) -> int:
    from goal_ros.bags import SENSOR_TOPICS, BagError
    from goal_ros.interrupts import interrupts_raise
    from goal_ros.runs import Pipeline
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f'{out} exists; choose a new bag folder')
    topics = dict(SENSOR_TOPICS, **{'goal/waypoint': 'geometry_msgs/msg/PoseStamped',
                                    'action': 'std_msgs/msg/String'})
    with interrupts_raise():
        try:
            pipe = Pipeline(out.parent / f'.{out.name}-logs', _domain(args), out, topics)
        except BagError as exc:
            raise SystemExit(str(exc))
        except KeyboardInterrupt:
            _interrupted(f'before recording started; {out} is closed')
            return INTERRUPTED
        ok, interrupted, run = _run_episodes(pipe, args)
    if interrupted:
        _interrupted(f'stopped the nodes and closed the bag {out}')
    print(f'recorded {sum(run.topic_counts.values())} messages to {out} '
          f'({len(run.results)} episode(s), {run.wall_s:.0f} s)')
    for topic, n in sorted(run.topic_counts.items()):
        print(f'  {topic}: {n}')
    return INTERRUPTED if interrupted else (0 if ok else 1)


def _parse_remaps(items):
    out = {}
    for item in items:
        if ':=' not in item:
            raise SystemExit(f'--remap needs OLD:=NEW, got {item!r}')
        old, new = item.split(':=', 1)
        out[old] = new
        out[old.lstrip('/')] = new
    return out


def run_replay(args) -> int:
    from goal_ros.bags import OUTPUT_TOPICS, BagError, BagPlayer, PlayOptions
    from goal_ros.interrupts import interrupts_raise
    from goal_ros.runs import Pipeline
    bag = Path(args.bag)
    if not bag.exists():
        raise SystemExit(f'{bag}: no such bag')
    record = Path(args.record) if args.record else None
    if record is not None and record.exists():
        raise SystemExit(f'{record} exists; choose a new bag folder')
    for f in args.params:
        if not Path(f).is_file():
            raise SystemExit(f'{f}: no such params file')
    remaps = _parse_remaps(args.remap)
    with interrupts_raise():
        try:
            pipe = Pipeline((record or bag).parent / f'.{(record or bag).name}-replay-logs',
                            _domain(args), record, OUTPUT_TOPICS if record else None,
                            extra_params=args.params)
        except BagError as exc:
            raise SystemExit(str(exc))
        except KeyboardInterrupt:
            _interrupted('before playing')
            return INTERRUPTED
        gate = LockStepGate(subscribe_actions(pipe.observer)) if args.lockstep else None
        player, error, interrupted = None, None, False
        try:
            player = BagPlayer(pipe.observer, bag, PlayOptions(
                rate=args.rate, loop=args.loop, clock=args.clock,
                start_offset_s=args.start_offset, topics=args.topics, remap=remaps,
                before_publish=gate))
            if not args.no_nodes:
                pipe.start_pipeline(_replay_overrides(args, player))
                if not pipe.wait_ready():
                    print('warning: the nodes did not all come up; playing anyway')
                if not player.wait_for_subscribers((), 30.0):
                    print('warning: some bag topics have no subscriber; playing anyway')
                if record is not None:
                    _wait_for_publishers(pipe.observer, ('goal/semantic_map', 'goal/map'), 30.0)
            player.play()
            time.sleep(args.linger if not args.no_nodes else 0.0)
        except BagError as exc:      # unreadable or corrupt bag: a clean stop, then the error
            error = exc
        except KeyboardInterrupt:
            interrupted = True
        finally:
            if player is not None:
                player.stop()
                player.close()
            run = pipe.finish()
    n = player.published if player is not None else 0
    if interrupted:
        _interrupted('stopped playing' + (f'; closed {record}' if record else ''))
    print(f'played {n} messages from {bag} at rate {args.rate}')
    if record is not None:
        print(f"recorded the nodes' outputs to {record}:")
        for topic, k in sorted(run.topic_counts.items()):
            print(f'  {topic}: {k}')
    if error is not None:
        print(f'goal replay: {error}', file=sys.stderr)
        return 1
    return 0


def _replay_overrides(args, player):
    """The pipeline overrides, without the simulator's label image when the bag (a robot's,
    a foreign tool's) has none: mapping would wait for it forever."""
    out = _pipeline_overrides(args)
    names = {c.topic.lstrip('/') for c in player.connections}
    remapped = {v.lstrip('/') for v in player.options.remap.values()}
    if 'labels/image' not in names | remapped:
        out['mapping_node'] = [o for o in out.get('mapping_node', [])
                               if not o.startswith('use_label_image')]
    return out


def _wait_for_publishers(node, topics, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if all(node.count_publishers(t) > 0 for t in topics):
            return
        interrupts.check()
        time.sleep(0.1)


def run_demo(args) -> int:
    from goal_ros.bags import OUTPUT_TOPICS, SENSOR_TOPICS
    from goal_ros.interrupts import interrupts_raise
    from goal_ros.runs import Pipeline
    out = Path(args.out or f'runs/demo-{time.strftime("%Y%m%d-%H%M%S")}')
    out.mkdir(parents=True, exist_ok=True)
    topics = dict(SENSOR_TOPICS)
    topics.update({k: v for k, v in OUTPUT_TOPICS.items()
                   if k not in ('goal/cloud', 'goal/labeled_cloud', 'goal/semantic_map',
                             'goal/imagined_map')})
    bag, rrd = out / 'bag', (None if args.no_rerun else out / 'demo.rrd')
    if bag.exists():
        raise SystemExit(f'{bag} exists; use a new --out folder')
    print(f'GOAL demo: {args.episodes} episode(s) of up to {args.max_steps} steps in house '
          f'{args.house}, 5 processes over DDS '
          f'(domain {_domain(args)}); output in {out}/', flush=True)
    args.set = [f'imagination_node:n_steps:={args.euler_steps}'] + list(args.set)
    with interrupts_raise():
        try:
            pipe = Pipeline(out, _domain(args), bag, topics, rrd)
        except KeyboardInterrupt:
            _interrupted('before the demo started')
            return INTERRUPTED
        ok, interrupted, run = _run_episodes(pipe, args)
    if interrupted:
        _interrupted('stopped the nodes; the bag and the recording are closed')
    _print_demo(run, out, bag, rrd)
    return INTERRUPTED if interrupted else (0 if ok else 1)


def _num(r: dict, key: str) -> float:
    v = r.get(key)
    return float(v) if isinstance(v, (int, float)) else float('nan')


def _print_demo(run, out, bag, rrd) -> None:
    print('\n| episode | target | success | SPL | DTS (m) | steps |')
    print('|---|---|---|---|---|---|')
    for r in run.results:
        print(f"| {r.get('episode_id', '?')} | {r.get('target', '?')} | "
              f"{r.get('success', '?')} | {_num(r, 'spl'):.2f} | {_num(r, 'dts_m'):.2f} | "
              f"{r.get('steps', '?')} |")
    n = max(len(run.results), 1)
    sr = sum(_num(r, 'success') for r in run.results) / n
    spl = sum(_num(r, 'spl') for r in run.results) / n
    dts = sum(_num(r, 'dts_m') for r in run.results) / n
    print(f'\nSR {sr:.2f}  SPL {spl:.2f}  DTS {dts:.2f} m  over {len(run.results)} episode(s), '
          f'{run.wall_s:.0f} s wall (CPU)')
    c = run.topic_counts
    print('\nWhat each node did:')
    for name in ('sim_node', 'mapping_node', 'segmentation_node', 'imagination_node',
                 'planner_node'):
        lines = [ln.split('summary: ', 1)[1] for ln in run.logs.get(name, '').splitlines()
                 if 'summary: ' in ln]
        print(f"  {name + ':':<19}{lines[-1] if lines else '(no summary: see its log)'}")
    print(f"  {'on the wire:':<19}{c.get('/rgb/image', 0)} camera frames, "
          f"{c.get('/goal/map', 0)} maps, {c.get('/goal/waypoint', 0)} waypoints, actions "
          f"({', '.join(f'{k} {v}' for k, v in sorted(run.actions.items()))})")
    if run.notes:
        print('\nModels:')
        for note in dict.fromkeys(run.notes):
            print(f'  {note}')
    if run.timed_out:
        print('\nwarning: stopped before every episode finished (timeout or a node exited)')
    print(f'\nLeft behind: bag {bag} (MCAP), '
          f'{"rerun " + str(rrd) if rrd else "no rerun recording"}, logs {out}/logs/')
