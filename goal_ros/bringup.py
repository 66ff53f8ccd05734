"""bringup: sim_node (optional) and the four GOAL nodes in one process.

One MultiThreadedExecutor spins every node; ``--ros-args`` (params files, remaps, ``-p
node:name:=value``) apply as for the separate executables. ``--no-sim`` leaves the
simulator out (for a real robot or a bag).
"""

from __future__ import annotations

import sys


def build_nodes(with_sim: bool = True):
    from goal_ros.nodes.imagination_node import ImaginationNode
    from goal_ros.nodes.mapping_node import MappingNode
    from goal_ros.nodes.planner_node import PlannerNode
    from goal_ros.nodes.segmentation_node import SegmentationNode
    classes = [MappingNode, SegmentationNode, ImaginationNode, PlannerNode]
    if with_sim:
        from goal_ros.nodes.sim_node import SimNode
        classes.append(SimNode)
    return [cls() for cls in classes]


def main(args=None):
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.utilities import remove_ros_args
    from goal_ros.nodes.common import startup_failure, use_shipped_dds_profile
    argv = list(sys.argv if args is None else args)
    with_sim = '--no-sim' not in remove_ros_args(argv)
    use_shipped_dds_profile()
    rclpy.init(args=[a for a in argv if a != '--no-sim'])
    nodes = []
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        try:
            nodes = build_nodes(with_sim)
        except (KeyboardInterrupt, ExternalShutdownException):
            return 0
        except SystemExit as exc:       # a node refused its parameters
            if exc.code in (None, 0):
                return 0
            return startup_failure('bringup', exc)
        except Exception as exc:  # noqa: BLE001 -- one clear line, exit code 2
            return startup_failure('bringup', exc)
        for node in nodes:
            executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except SystemExit as exc:           # sim_node's exit_when_done
        if exc.code not in (None, 0):
            raise
    except Exception:  # noqa: BLE001 -- SIGINT shut the context down under the executor
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
