"""Sub-commands of the ``goal`` console script that need no ROS.

Each module here exposes ``register(subparsers)``, which adds its parser(s) and sets
``func`` to a callable ``func(args) -> int``. Modules import heavy libraries (torch,
open3d) only inside those callables, so ``goal --help`` stays fast. The console script
itself (``goal_ros.cli``) adds the ROS commands (record, replay, demo).
"""

from __future__ import annotations

import importlib

CORE_COMMAND_MODULES = (
    'goal_core.cli.world',      # goal world sample|show|render
    'goal_core.cli.dataset',    # goal dataset build|info
    'goal_core.cli.train',      # goal train imagination|segmentation
    'goal_core.cli.prior',      # goal prior show|query
    'goal_core.cli.evaluate',   # goal eval
)


def register_core(subparsers) -> None:
    for name in CORE_COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
