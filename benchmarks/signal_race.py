"""Does an idle node stop on one SIGTERM? rclpy's own signal handlers against spin_node's.

Each trial starts an idle node (nothing published to it, a MultiThreadedExecutor of two
threads), waits until it spins, sends one SIGTERM and counts it as hung when the process has
not exited 5 s later. ``--load N`` runs N busy loops beside it: the lost wake-up in rclpy's
handler (goal_ros/nodes/signals.py) needs its helper thread to be pre-empted between
triggering the guard conditions and shutting the context down.

    .venv/bin/python benchmarks/signal_race.py --trials 60 --load 4
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

NODES = {
    'rclpy': textwrap.dedent('''
        import rclpy
        from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
        rclpy.init()
        node = rclpy.create_node('signal_race')
        executor = MultiThreadedExecutor(num_threads=2)
        executor.add_node(node)
        print('ready', flush=True)
        try:
            executor.spin()
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        node.destroy_node()
        rclpy.try_shutdown()
    '''),
    'spin_node': textwrap.dedent('''
        import sys
        import rclpy
        from goal_ros.nodes.common import spin_node
        def SignalRace():
            node = rclpy.create_node('signal_race')
            print('ready', flush=True)
            return node
        sys.exit(spin_node(SignalRace, [], threads=2))
    '''),
}


def _busy() -> None:
    while True:
        pass


def trial(code: str, env: dict) -> str:
    p = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, env=env, text=True)
    p.stdout.readline()
    time.sleep(0.3)
    p.send_signal(signal.SIGTERM)
    try:
        rc = p.wait(timeout=5.0)
        return 'exit 0' if rc == 0 else f'exit {rc}'
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()
        return 'hung'


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--trials', type=int, default=60)
    ap.add_argument('--load', type=int, default=4, help='busy loops beside the node')
    ap.add_argument('--domain', type=int, default=91)
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(REPO), ROS_DOMAIN_ID=str(args.domain),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    busy = [multiprocessing.Process(target=_busy, daemon=True) for _ in range(args.load)]
    for b in busy:
        b.start()
    try:
        rows = []
        for name, code in NODES.items():
            outcomes = [trial(code, env) for _ in range(args.trials)]
            rows.append((name, outcomes.count('hung'),
                         sum(o == 'exit 0' for o in outcomes), len(outcomes)))
    finally:
        for b in busy:
            b.terminate()
    print(f'\nidle node, one SIGTERM, {args.load} busy loops beside it\n')
    print('| handlers | hung (no exit in 5 s) | exit 0 | trials |')
    print('|---|---|---|---|')
    for name, hung, ok, n in rows:
        print(f'| {name} | {hung} | {ok} | {n} |')


if __name__ == '__main__':
    main()
