"""GOAL ROS 2 nodes: thin rclpy shells around ``goal_core``.

Only ``goal_ros`` touches ROS types; ``goal_ros.convert`` holds every numpy <-> message
conversion. Importing this package does not import rclpy.
"""

__version__ = '0.1.0'
