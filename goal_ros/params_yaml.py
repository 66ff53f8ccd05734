"""Write ``config/goal_ros.yaml`` from the node config dataclasses.

Run ``python -m goal_ros.params_yaml`` after changing a config dataclass.
"""

from __future__ import annotations

import sys

import yaml

from goal_ros.config import NODE_CONFIGS
from goal_ros.params import yaml_parameters

HEADER = """\
# ROS 2 parameters of the GOAL nodes, keyed by node name (rcl params-file format).
# Generated from the dataclasses in goal_ros/config.py (python -m goal_ros.params_yaml);
# tests/ros/test_params.py checks that this file and the dataclasses agree key for key.
# A plain `-p name:=v` does NOT beat a node-specific key here: use `-p node:name:=v`.
"""


def render() -> str:
    doc = {'/**': {'ros__parameters': {'use_sim_time': False}}}
    for name, cls in NODE_CONFIGS.items():
        doc[name] = {'ros__parameters': yaml_parameters(cls())}
    return HEADER + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False, width=96)


def main(argv=None) -> int:
    import argparse
    from goal_core.atomic import atomic_write_text
    from goal_core.assets import REPO_ROOT
    p = argparse.ArgumentParser(prog='python -m goal_ros.params_yaml',
                                description='Write the nodes\' parameter YAML from the config '
                                            'dataclasses.')
    p.add_argument('target', nargs='?', default=str(REPO_ROOT / 'config' / 'goal_ros.yaml'),
                   help='file to write (default: config/goal_ros.yaml)')
    target = p.parse_args(sys.argv[1:] if argv is None else argv).target
    atomic_write_text(target, render())
    print(target)
    return 0


if __name__ == '__main__':
    sys.exit(main())
