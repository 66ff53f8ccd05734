<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>goal_ros</name>
  <version>0.1.0</version>
  <description>GOAL (NeurIPS 2025) for ROS 2 Jazzy: RGB-D point-cloud mapping, sparse-UNet 3D
    segmentation, a DiT flow-matching imagination service distilled from LLM spatial priors,
    and FMM waypoint planning for object-goal navigation.</description>
  <maintainer email="goal-ros@example.com">GOAL ROS maintainers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-open3d-pip</exec_depend>
  <!-- spconv, scikit-fmm and rerun-sdk have no rosdep key (ros/rosdistro rosdep/python.yaml):
       install them with pip from requirements.txt (pins in constraints.txt). -->
  <!-- threadpoolctl (goal_core/threads.py: the thread limit of numpy's OpenBLAS) comes from
       pip too, with requirements.txt; its rosdep key was not checked here. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-h5py</exec_depend>
  <exec_depend>python3-jsonschema</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
