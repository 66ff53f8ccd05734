"""ROS 2 launch file for machines with a full ROS 2 Jazzy install (``ros2 launch goal_ros
goal.launch.py``). Starts the four GOAL nodes, and sim_node unless ``sim:=false``, with the
shipped parameters. Without ros2launch, use the ``bringup`` executable or ``goal demo``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    params = os.path.join(get_package_share_directory('goal_ros'), 'config', 'goal_ros.yaml')
    use_sim_time = LaunchConfiguration('use_sim_time')
    common = {'package': 'goal_ros', 'output': 'screen',
              'parameters': [params, {'use_sim_time': use_sim_time}]}
    nodes = [Node(executable=name, name=name, **common) for name in
             ('mapping_node', 'segmentation_node', 'imagination_node', 'planner_node')]
    sim = Node(executable='sim_node', name='sim_node', condition=IfCondition(
        LaunchConfiguration('sim')), **common)
    return LaunchDescription([
        DeclareLaunchArgument('sim', default_value='true',
                              description='also start the procedural-world simulator'),
        DeclareLaunchArgument('use_sim_time', default_value='false',
                              description='follow /clock (bags played with --clock)'),
        *nodes, sim,
    ])
