"""GOAL core library: maps, world, perception, imagination, planning and evaluation.

Pure Python (numpy, torch, open3d, scikit-fmm). It never imports rclpy, any ``*_msgs``
package or ``goal_ros``; ``tests/test_layering.py`` enforces that.
"""

__version__ = '0.1.0'
