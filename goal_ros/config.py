"""Per-node settings: one dataclass per node, nesting the ``goal_core`` configs it wraps.

``config/goal_ros.yaml`` mirrors these (keyed by node name) and ``goal_ros.params``
declares them as ROS parameters. Frames follow REP 103/105.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from goal_core.agent.config import GoalUpdateConfig, PolicyConfig
from goal_core.perception.config import MappingConfig, ProjectionConfig
from goal_core.planning.config import PlannerConfig
from goal_core.embodiment import AgentConfig, CameraConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once
_AGENT = AgentConfig()


@dataclass(frozen=True)
class MappingNodeConfig:
    """mapping_node: RGB-D frames + camera pose -> accumulated colour cloud.

    Attributes:
        map_frame: frame of the published cloud (REP 105 map).
        pose_frames: frames accepted on odom / camera_pose; odom is taken to coincide with
            map (no drift correction without tf2).
        pose_source: 'odom' (nav_msgs/Odometry of base_link plus the extrinsics below) or
            'pose' (geometry_msgs/PoseStamped of the optical frame in map).
        camera_height_m: base_link -> optical frame: camera height above the floor.
        camera_tilt_deg: base_link -> optical frame: downward tilt.
        publish_period_s: minimum time between published clouds (0 = every frame).
        max_published_points: the published cloud is subsampled to this many points (0 = all).
        sync_queue: frames kept per topic while waiting for matching stamps.
        input_qos: 'sensor' (best effort, matches any camera driver) or 'reliable' (no frame
            is ever dropped; the simulator pipeline uses it, it needs reliable publishers).
        use_label_image: also match a per-pixel label image (labels/image, 16SC1, -1 none)
            and publish each voxel's majority label in the cloud's label field (simulator
            ground truth; the fallback when no segmentation model is shipped).
        mapping: core PointCloudMapper settings.
    """

    map_frame: str = 'map'
    pose_frames: Tuple[str, ...] = ('map', 'odom')
    pose_source: str = 'odom'
    camera_height_m: float = _CAMERA.height_m
    camera_tilt_deg: float = 0.0
    publish_period_s: float = 0.0
    max_published_points: int = 0
    sync_queue: int = 10
    input_qos: str = 'sensor'
    use_label_image: bool = False
    mapping: MappingConfig = field(default_factory=MappingConfig)


@dataclass(frozen=True)
class SegmentationNodeConfig:
    """segmentation_node: cloud -> labelled cloud, semantic map, occupancy map.

    Attributes:
        map_frame: frame of every output.
        category_set: category set of the semantic map channels (mp3d21, hm3d6, gibson15).
        model_path: segmentation checkpoint ('' = the shipped default).
        input_qos: QoS of the cloud subscription: 'sensor' (best effort) or 'reliable'.
        label_source: 'model' (segment with the network), 'cloud' (use the incoming cloud's
            label field) or 'auto' (the network if it loads, else the cloud's labels).
        segment_every: re-run the network on every n-th cloud (GOAL: 5); labels of new
            points in between come from their voxel's last label.
        segment_async: run the network in a worker thread on a snapshot of the cloud, so
            maps keep flowing while it works (a 40k-point cloud takes tens of seconds on a
            CPU); false segments inside the cloud callback.
        torch_threads: CPU threads for the network (0 = torch's default).
        map_margin_m: published maps cover the cloud's extent plus this margin.
        min_map_size_m: published maps are at least this wide and tall.
        projection: core project_to_map settings.
    """

    map_frame: str = 'map'
    category_set: str = 'mp3d21'
    model_path: str = ''
    label_source: str = 'auto'
    input_qos: str = 'sensor'
    segment_every: int = 5
    segment_async: bool = True
    torch_threads: int = 1
    map_margin_m: float = 3.0
    min_map_size_m: float = 8.0
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)


@dataclass(frozen=True)
class ImaginationNodeConfig:
    """imagination_node: the imagine service (nav_msgs/srv/GetMap).

    Attributes:
        map_frame: frame of every output.
        category_set: category set of the incoming semantic map.
        model_path: flow-model checkpoint ('' = the shipped default).
        prior_only: use the non-learned prior baseline instead of the flow model.
        goal_category: target category (also set by the goal_category topic).
        n_steps: Euler steps per imagination (0 = the model's default).
        n_samples: imagined samples averaged per call.
        crop_expand: epsilon, the growth of the observed bounding box that sets the imagined
            window (GOAL: 1.4); 0 keeps the model's setting.
        max_map_age_s: refuse a semantic map older than this (0 = any age).
    """

    map_frame: str = 'map'
    category_set: str = 'mp3d21'
    model_path: str = ''
    prior_only: bool = False
    goal_category: str = ''
    n_steps: int = 0
    n_samples: int = 1
    crop_expand: float = 0.0
    max_map_age_s: float = 0.0


@dataclass(frozen=True)
class PlannerNodeConfig:
    """planner_node: map + odom + goal -> plan, cmd_vel and discrete action.

    Attributes:
        map_frame: frame of plans and waypoints.
        pose_frames: frames accepted on odom.
        category_set: category set of the semantic map.
        goal_category: target category (also set by the goal_category topic).
        policy_name: 'goal' (imagination waypoints) or 'frontier' (nearest frontier only).
        imagine_timeout_s: give up on an imagine call after this long and explore.
        wait_for_imagine_s: in lock-step, hold the first action up to this long until the
            imagine service is discovered (0 = never wait).
        retry_imagine_steps: after an imagine call that gave no waypoint, explore frontiers
            for this many steps before asking again.
        lockstep: act once per new map stamp (simulation, bags); false acts on a timer.
        control_period_s: timer period when not in lockstep.
        planner: core FMM planner settings.
        goal_update: core adaptive re-imagination rule.
        policy: core waypoint-policy settings.
    """

    map_frame: str = 'map'
    pose_frames: Tuple[str, ...] = ('map', 'odom')
    category_set: str = 'mp3d21'
    goal_category: str = ''
    policy_name: str = 'goal'
    imagine_timeout_s: float = 120.0
    wait_for_imagine_s: float = 20.0
    retry_imagine_steps: int = 10
    lockstep: bool = True
    control_period_s: float = 0.5
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    goal_update: GoalUpdateConfig = field(default_factory=GoalUpdateConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)


@dataclass(frozen=True)
class SimNodeConfig:
    """sim_node: the procedural world as a robot.

    Attributes:
        house: house seed or scene file (test-split seeds by default).
        house_side_m: > 0 generates a small square house of this side (tests, quick demos);
            0 uses the generator's default size range.
        n_episodes: episodes to run (0 = forever).
        episode_seed: seed of the episode sampler.
        target: fixed target category ('' = sampled per episode).
        max_steps: steps per episode before it counts as failed.
        success_distance_m: success if the agent stops within this geodesic distance.
        width: camera image width (pixels).
        height: camera image height (pixels).
        hfov_deg: camera horizontal field of view.
        depth_encoding: '32FC1' (metres) or '16UC1' (millimetres).
        action_timeout_s: re-publish the current frame when no action came for this long.
        step_period_s: simulated seconds per step (drives /clock).
        map_frame: world frame.
        odom_frame: odometry frame (coincides with map in simulation).
        base_frame: robot body frame.
        camera_frame: optical frame of the camera images.
        publish_labels: also publish the ground-truth label image labels/image (16SC1).
        results_path: JSON file for the episode results ('' = none).
        command_source: 'action' (std_msgs/String) or 'cmd_vel' (geometry_msgs/Twist, mapped to
            the nearest discrete action).
        episode_gap_s: wall seconds between announcing an episode (goal_category) and its
            first frame, so every node has the new goal.
        exit_when_done: shut down after the last episode.
    """

    house: str = '2000000'
    house_side_m: float = 0.0
    n_episodes: int = 1
    episode_seed: int = 0
    target: str = ''
    max_steps: int = _AGENT.max_steps
    success_distance_m: float = _AGENT.success_distance_m
    width: int = _CAMERA.width
    height: int = _CAMERA.height
    hfov_deg: float = _CAMERA.hfov_deg
    depth_encoding: str = '32FC1'
    action_timeout_s: float = 60.0
    step_period_s: float = 0.5
    map_frame: str = 'map'
    odom_frame: str = 'odom'
    base_frame: str = 'base_link'
    camera_frame: str = 'camera_color_optical_frame'
    publish_labels: bool = True
    results_path: str = ''
    command_source: str = 'action'
    episode_gap_s: float = 0.5
    exit_when_done: bool = False


NODE_CONFIGS = {
    'mapping_node': MappingNodeConfig,
    'segmentation_node': SegmentationNodeConfig,
    'imagination_node': ImaginationNodeConfig,
    'planner_node': PlannerNodeConfig,
    'sim_node': SimNodeConfig,
}
