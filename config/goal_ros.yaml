# ROS 2 parameters of the GOAL nodes, keyed by node name (rcl params-file format).
# Generated from the dataclasses in goal_ros/config.py (python -m goal_ros.params_yaml);
# tests/ros/test_params.py checks that this file and the dataclasses agree key for key.
# A plain `-p name:=v` does NOT beat a node-specific key here: use `-p node:name:=v`.
/**:
  ros__parameters:
    use_sim_time: false
mapping_node:
  ros__parameters:
    fixed_frame: ''
    camera_frame: ''
    pose_source: odom
    camera_xyz_m:
    - 0.0
    - 0.0
    - 0.88
    camera_rpy_deg:
    - 0.0
    - 0.0
    - 0.0
    sync_slop_s: 0.02
    pose_max_age_s: 0.1
    publish_period_s: 0.0
    max_published_points: 0
    incremental_cloud: true
    full_cloud_every: 50
    sync_queue: 10
    input_qos: auto
    max_image_pixels: 16777216
    use_label_image: false
    mapping:
      voxel_size_m: 0.05
      min_depth_m: 0.5
      max_depth_m: 5.0
      pixel_stride: 2
      min_height_m: -0.5
      max_height_m: 3.5
      max_voxels: 1500000
      evict_fraction: 0.1
      mean_window: 64
      max_pose_jump_m: 1.0
      max_pose_jump_deg: 120.0
      pose_jump_accept_after: 3
      n_label_classes: 0
segmentation_node:
  ros__parameters:
    fixed_frame: ''
    category_set: mp3d21
    model_path: ''
    label_source: auto
    input_qos: auto
    segment_every: 5
    segment_async: true
    max_passes: 1
    publish_gap_ratio: 0.0
    torch_threads: 1
    semantic_encoding: 8UC
    map_margin_m: 3.0
    min_map_size_m: 8.0
    max_map_size_m: 200.0
    projection:
      floor_min_height_m: -0.15
      floor_max_height_m: 0.1
      obstacle_min_height_m: 0.25
      obstacle_max_height_m: 0.85
      category_min_height_m: 0.0
      category_max_height_m: 2.2
      confidence_threshold: 0.3
      min_points_per_cell: 1
      count_saturation: 1.0
      floor_requires_label: false
      floor_label_counts_as_free: true
      floor_label_slack_m: 0.15
    detection:
      max_object_height_m: 0.85
      min_object_height_m: 0.0
      voxel_m: 0.05
      min_points_per_cell: 5
      min_confidence: 0.8
      min_sightings: 3
      window_frames: 3
      tentative_confidence: 0.0
    incremental:
      cell_m: 0.5
      context_m: 0.5
      max_context_voxels: 24000
      max_fusion_weight: 4
      min_new_voxels: 32
      max_wait_frames: 25
      fuse_context: true
imagination_node:
  ros__parameters:
    fixed_frame: ''
    category_set: mp3d21
    semantic_input: objects
    model_path: ''
    prior_only: false
    goal_category: ''
    n_steps: 0
    n_samples: 0
    crop_expand: 0.0
    waypoint_smoothing_m: 1.25
    max_map_age_s: 0.0
    wait_for_map_s: 5.0
    torch_threads: 1
planner_node:
  ros__parameters:
    fixed_frame: ''
    category_set: mp3d21
    semantic_input: objects
    goal_category: ''
    policy_name: goal
    imagine_timeout_s: 120.0
    wait_for_imagine_s: 20.0
    retry_imagine_steps: 10
    lockstep: true
    control_period_s: 0.5
    cmd_vel_stamped: false
    base_frame: base_link
    pose_max_age_s: 0.2
    field_refresh_steps: 10
    background_march: true
    planner:
      agent_radius_m: 0.18
      inflation_margin_m: 0.05
      obstacle_threshold: 0.5
      objects_are_obstacles: true
      unknown_is_free: true
      goal_radius_m: 0.3
      step_cells: 5
      clear_radius_cells: 4
      visited_radius_cells: 1
      crop_margin_cells: 40
      turn_threshold_deg: 15.0
      stop_distance_m: 0.8
      stop_tolerance_m: 0.0
      collision_threshold_m: 0.1
      collision_stamp_near_m: 0.2
      collision_stamp_far_m: 0.3
      collision_width_max_cells: 5
      recovery_after_collisions: 4
      max_linear_mps: 0.3
      max_angular_rps: 1.0
      angular_gain: 1.5
      heading_slowdown_deg: 60.0
    goal_update:
      close_cells: 5.0
      far_cells: 320.0
      far_min_steps: 10
      deadlock_steps: 15
      deadlock_radius_m: 0.5
      invalid_radius_m: 0.75
      replace_when_observed: false
    policy:
      uncarded_n_steps: 16
      min_target_prob: 0.0
      frontier_min_distance_m: 1.5
      frontier_min_cluster_cells: 10
      target_threshold: 0.5
      frontier_prob_weight: 30.0
      frontier_prob_reach_m: 2.0
sim_node:
  ros__parameters:
    house: '2000000'
    house_side_m: 0.0
    n_episodes: 1
    episode_seed: 0
    target: ''
    max_steps: 500
    success_distance_m: 1.0
    width: 640
    height: 480
    hfov_deg: 79.0
    depth_encoding: 32FC1
    republish_period_s: 1.0
    action_timeout_s: 60.0
    step_period_s: 0.5
    odom_frame: odom
    base_frame: base_link
    camera_frame: camera_color_optical_frame
    publish_labels: true
    results_path: ''
    command_source: action
    episode_gap_s: 0.5
    exit_when_done: false
    wait_for_nodes: []
