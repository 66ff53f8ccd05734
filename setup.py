"""goal_ros: GOAL flow imagination for ObjectNav as a ROS 2 Jazzy ament_python package.

Installs two import packages: ``goal_ros`` (rclpy nodes and conversions) and ``goal_core``
(the pure-Python library). Dependencies are installed by ``scripts/setup.sh`` from
``requirements*.txt`` with the pins in ``constraints.txt`` (on a ROS machine, rosdep reads
``package.xml``); ``install_requires`` stays minimal as ament_python packages do.
"""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'goal_ros'

NODES = ('mapping_node', 'segmentation_node', 'imagination_node', 'planner_node', 'sim_node')


def share(subdir, pattern):
    files = [f for f in glob(pattern) if os.path.isfile(f)]
    return (os.path.join('share', package_name, subdir), files)


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(include=['goal_ros', 'goal_ros.*', 'goal_core', 'goal_core.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        share('launch', 'launch/*.launch.py'),
        share('config', 'config/*.yaml'),
        share('config', 'config/*.xml'),
        share('config/robots', 'config/robots/*.yaml'),
        share('config/priors', 'config/priors/*'),
        share('config/models', 'config/models/*'),
        share('models', 'models/*'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='GOAL ROS maintainers',
    maintainer_email='goal-ros@example.com',
    description='GOAL: LLM-prior flow-model imagination for object-goal navigation on ROS 2',
    license='MIT',
    entry_points={
        'console_scripts': [
            'goal = goal_ros.cli:main',
            'bringup = goal_ros.bringup:main',
        ] + [f'{n} = goal_ros.nodes.{n}:main' for n in NODES],
    },
)
