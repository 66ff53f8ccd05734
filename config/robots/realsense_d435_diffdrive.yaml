# GOAL on a diff-drive base with an Intel RealSense D435 (realsense-ros 4.x on Jazzy).
#
# Start the camera with depth aligned to colour:
#   ros2 launch realsense2_camera rs_launch.py align_depth.enable:=true
# and each GOAL node with this file after the shipped one, plus the remaps (README, "Real robot"):
#   mapping_node --ros-args --params-file config/goal_ros.yaml \
#     --params-file config/robots/realsense_d435_diffdrive.yaml \
#     -r rgb/image:=/camera/camera/color/image_raw \
#     -r depth/image:=/camera/camera/aligned_depth_to_color/image_raw \
#     -r camera_info:=/camera/camera/color/camera_info -r odom:=/odom
# Frames: odom -> base_link from the base's odometry (nav_msgs/Odometry on /odom);
# base_link -> camera_link is the mount below (measure yours); camera_link ->
# camera_color_optical_frame is the fixed optical rotation. Outputs are in odom (REP 105).
mapping_node:
  ros__parameters:
    camera_frame: camera_color_optical_frame
    # camera_link 12 cm ahead of base_link's origin, centred, 25 cm up, pitched 5 deg down
    camera_xyz_m: [0.12, 0.0, 0.25]
    camera_rpy_deg: [0.0, 5.0, 0.0]
    # colour and aligned depth share stamps; camera_info too; 30 Hz -> 33 ms apart
    sync_slop_s: 0.01
    # odometry at 20-100 Hz: interpolate; an image 60 ms past the newest odom waits
    pose_max_age_s: 0.06
    input_qos: auto
    mapping:
      # D435: 0.3-10 m; beyond ~4 m its depth noise grows past a 5 cm voxel
      min_depth_m: 0.3
      max_depth_m: 4.0
      # the camera is low: keep the floor band and everything up to 2 m
      min_height_m: -0.2
      max_height_m: 2.0
planner_node:
  ros__parameters:
    # ros2_control diff_drive_controller on Jazzy takes TwistStamped on ~/cmd_vel:
    # remap cmd_vel:=/diff_drive_controller/cmd_vel
    cmd_vel_stamped: true
    base_frame: base_link
    lockstep: false
    control_period_s: 0.2
