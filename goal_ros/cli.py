"""The ``goal`` console script: one entry point, many sub-commands.

Core commands (world, dataset, train, prior, eval) come from ``goal_core.cli``; the ROS
commands (record, replay, demo) from ``goal_ros.cli_ros``, which imports rclpy lazily.
"""

from __future__ import annotations

import argparse
import faulthandler
import signal
import sys
from typing import List, Optional

from goal_core import __version__
from goal_core.cli import register_core
from goal_core.cli.common import setup_logging


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='goal',
        description='GOAL: flow-model imagination for object-goal navigation (ROS 2 Jazzy).')
    parser.add_argument('--version', action='version', version=f'goal {__version__}')
    parser.add_argument('-v', '--verbose', action='count', default=0,
                        help='more log output (-vv for debug)')
    parser.add_argument('-q', '--quiet', action='store_true', help='warnings and errors only')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    register_core(sub)
    from goal_ros import cli_ros
    cli_ros.register(sub)
    return parser


def main(argv: Optional[List[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, 'func', None):
        parser.print_help()
        return 2
    setup_logging(-1 if args.quiet else args.verbose)
    if hasattr(signal, 'SIGUSR1'):   # `kill -USR1 PID` prints every thread's stack (hang reports)
        faulthandler.register(signal.SIGUSR1, all_threads=True)
    return int(args.func(args) or 0)


if __name__ == '__main__':
    sys.exit(main())
