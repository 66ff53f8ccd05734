"""Per-node settings: one dataclass per node, nesting the ``goal_core`` configs it wraps.

``config/goal_ros.yaml`` mirrors these (keyed by node name) and ``goal_ros.params``
declares them as ROS parameters. Frames follow REP 103/105.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from goal_core.agent.config import GoalUpdateConfig, ObjectNavConfig, PolicyConfig
from goal_core.agent.detection import LEARNED_DETECTION, DetectionConfig
from goal_core.perception.incremental import IncrementalConfig
from goal_core.perception.config import MappingConfig, ProjectionConfig
from goal_core.planning.config import PlannerConfig
from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.imagination.config import ImaginationConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once
_AGENT = AgentConfig()


@dataclass(frozen=True)
class MappingNodeConfig:
    """mapping_node: RGB-D frames + camera pose -> accumulated colour cloud.

    Attributes:
        fixed_frame: frame of the published cloud; '' = the frame the poses come in (odom
            for nav_msgs/Odometry, REP 105), otherwise poses must carry this frame.
        camera_frame: optical frame the rgb, depth and camera_info must carry ('' = any, but
            all three the same).
        pose_source: 'odom' (nav_msgs/Odometry of base_link plus the camera mount below) or
            'pose' (geometry_msgs/PoseStamped of the optical frame in the fixed frame).
        camera_xyz_m: base_link -> camera_link translation (x forward, y left, z up).
        camera_rpy_deg: base_link -> camera_link roll, pitch, yaw (pitch > 0 looks down);
            camera_link -> optical frame is the fixed REP 103 rotation.
        sync_slop_s: rgb, depth and camera_info whose stamps differ by at most this are one
            frame (message_filters ApproximateTime).
        pose_max_age_s: the pose at an image stamp is interpolated from the odometry around
            it; without a sample on both sides, the nearest within this age is used, else
            the frame waits for newer odometry (or is dropped as too old).
        publish_period_s: minimum time between published clouds (0 = every frame).
        max_published_points: the published cloud is subsampled to this many points (0 = all).
        incremental_cloud: publish only the voxels added or changed by each frame on
            ``cloud/updates`` (and the whole cloud on ``cloud`` every full_cloud_every frames).
        full_cloud_every: with incremental_cloud, every n-th frame also publishes the whole
            cloud (1 = every frame).
        sync_queue: frames kept per topic while waiting for partners (and matched frames
            waiting for a pose).
        input_qos: 'auto' (reliable when every publisher is reliable, else best effort),
            'sensor' (best effort) or 'reliable'.
        max_image_pixels: larger images are refused (width * height).
        use_label_image: also match a per-pixel label image (labels/image, 16SC1, -1 none)
            and publish each voxel's majority label in the cloud's label field (simulator
            ground truth; the fallback when no segmentation model is shipped).
        mapping: core PointCloudMapper settings.
    """

    fixed_frame: str = ''
    camera_frame: str = ''
    pose_source: str = 'odom'
    camera_xyz_m: Tuple[float, ...] = (0.0, 0.0, _CAMERA.height_m)
    camera_rpy_deg: Tuple[float, ...] = (0.0, 0.0, 0.0)
    sync_slop_s: float = 0.02
    pose_max_age_s: float = 0.1
    publish_period_s: float = 0.0
    max_published_points: int = 0
    incremental_cloud: bool = True
    full_cloud_every: int = 50
    sync_queue: int = 10
    input_qos: str = 'auto'
    max_image_pixels: int = 4096 * 4096
    use_label_image: bool = False
    mapping: MappingConfig = field(default_factory=MappingConfig)


@dataclass(frozen=True)
class SegmentationNodeConfig:
    """segmentation_node: cloud -> labelled cloud, semantic map, occupancy map.

    Attributes:
        fixed_frame: frame of every output; '' = the incoming cloud's frame, otherwise
            clouds must carry this frame.
        category_set: category set of the semantic map channels (mp3d21, hm3d6, gibson15).
        model_path: segmentation checkpoint ('' = the shipped default).
        input_qos: QoS of the cloud subscription: 'auto' (reliable when every publisher is
            reliable, else best effort), 'sensor' (best effort) or 'reliable'.
        label_source: 'model' (segment with the network), 'cloud' (use the incoming cloud's
            label field) or 'auto' (the network if it loads, else the cloud's labels).
        segment_every: run a segmentation pass on every n-th cloud (GOAL: 5). A pass is
            incremental: only windows around voxels never labelled before go through the
            network (``incremental``), so its cost does not grow with the cloud; voxels
            still waiting for a pass are unlabelled.
        segment_async: run the passes in a worker thread, so maps keep flowing while the
            network works; false runs them inside the cloud callback.
        max_passes: segmentation passes per run at most (each within the budget).
        publish_gap_ratio: after a map that took T seconds to build and publish, the next
            waits at least this x T; clouds arriving meanwhile are only merged (cheap), so a
            backlog drains and the newest state is published, instead of one whole map per
            queued cloud. 0 = one map per cloud (the default: at 1.0 the 10 Hz pipeline's
            p50 frame -> action fell from 1.20 to 0.74 s but p90 rose from 1.72 to 3.21 s,
            benchmarks/results/ros_pipeline.md).
        torch_threads: CPU threads for the network and numpy's BLAS (``limit_threads``;
            0 = torch's default, BLAS at the node's 1).
        semantic_encoding: '8UC' (the default: one byte per channel, value = byte / 255, a
            quarter of the float map's size; readers pay per byte received) or '32FC'
            (float32); the encoding is ``<kind><channels>``, e.g. ``8UC23``.
        map_margin_m: published maps cover the cloud's extent plus this margin.
        min_map_size_m: published maps are at least this wide and tall.
        max_map_size_m: published maps are at most this wide and tall: points outside a
            window of this size around the cloud's median are left out (one far outlier
            must not allocate a giant grid).
        projection: core project_to_map settings.
        detection: the detection rule every object cell of the published semantic map must
            pass, whatever the label source (``goal_core.agent.detection``; the defaults
            are ``LEARNED_DETECTION``, the rule of ``goal eval --mode learned``;
            ``tentative_confidence`` must stay 0: the nodes have no tentative targets).
        incremental: window sizes and budget of one segmentation pass.
    """

    fixed_frame: str = ''
    category_set: str = 'mp3d21'
    model_path: str = ''
    label_source: str = 'auto'
    input_qos: str = 'auto'
    segment_every: int = 5
    segment_async: bool = True
    max_passes: int = 1
    publish_gap_ratio: float = 0.0
    torch_threads: int = 1
    semantic_encoding: str = '8UC'
    map_margin_m: float = 3.0
    min_map_size_m: float = 8.0
    max_map_size_m: float = 200.0
    projection: ProjectionConfig = field(default_factory=ProjectionConfig)
    detection: DetectionConfig = field(default_factory=lambda: LEARNED_DETECTION)
    incremental: IncrementalConfig = field(default_factory=IncrementalConfig)


@dataclass(frozen=True)
class ImaginationNodeConfig:
    """imagination_node: the imagine service (nav_msgs/srv/GetMap).

    Attributes:
        fixed_frame: frame the semantic maps must carry ('' = any; outputs take the map's).
        category_set: category set of the incoming semantic map.
        semantic_input: where the object channels come from: 'objects' (the object cells
            ``goal/semantic_map/objects`` of segmentation_node, with ``goal/map``) or 'image'
            (a dense ``goal/semantic_map`` Image, e.g. from another mapper).
        model_path: flow-model checkpoint ('' = the shipped default).
        prior_only: use the non-learned prior baseline instead of the flow model.
        goal_category: target category (also set by the goal_category topic).
        n_steps: Euler steps per imagination (0 = the model's default).
        n_samples: imagined draws averaged per call (0 = the model's: the file's
            ``samples_per_call``, else 1).
        crop_expand: epsilon, the growth of the observed bounding box that sets the imagined
            window (GOAL: 1.4); 0 keeps the model's setting.
        waypoint_smoothing_m: the waypoint is the argmax of the imagined target after a
            Gaussian of this sigma in metres (``ImaginationConfig.waypoint_smoothing_m``;
            0 = the plain argmax of the paper).
        max_map_age_s: refuse a semantic map older than this (0 = any age).
        wait_for_map_s: a call that comes before the first semantic map (and its
            OccupancyGrid) or before the goal category waits up to this long for them (the
            caller may have discovered segmentation_node, or heard the goal, sooner than
            this node did).
        torch_threads: CPU threads for the flow model and numpy's BLAS (``limit_threads``;
            0 = torch's default: every core, which busy-waits beside the other nodes).
    """

    fixed_frame: str = ''
    category_set: str = 'mp3d21'
    semantic_input: str = 'objects'
    model_path: str = ''
    prior_only: bool = False
    goal_category: str = ''
    n_steps: int = 0
    n_samples: int = 0
    crop_expand: float = 0.0
    waypoint_smoothing_m: float = ImaginationConfig.waypoint_smoothing_m
    max_map_age_s: float = 0.0
    wait_for_map_s: float = 5.0
    torch_threads: int = 1


@dataclass(frozen=True)
class PlannerNodeConfig:
    """planner_node: map + odom + goal -> plan, cmd_vel and discrete action.

    Attributes:
        fixed_frame: frame maps, odometry and waypoints must carry ('' = the maps' frame;
            odometry must be in it too); plans are published in it.
        category_set: category set of the semantic map.
        semantic_input: where the object channels come from: 'objects' (the object cells
            ``goal/semantic_map/objects`` of segmentation_node, with ``goal/map``) or 'image'
            (a dense ``goal/semantic_map`` Image, e.g. from another mapper).
        goal_category: target category (also set by the goal_category topic).
        policy_name: 'goal' (imagination waypoints) or 'frontier' (nearest frontier only).
        imagine_timeout_s: give up on an imagine call after this long and explore.
        wait_for_imagine_s: in lock-step, hold the first action up to this long after the first
            map until the imagine service is discovered (0 = never wait).
        retry_imagine_steps: after an imagine call that gave no waypoint, or a waypoint that
            proved unreachable without ever having been reachable, explore frontiers for
            this many steps before asking again.
        lockstep: act once per new map stamp (simulation, bags: the in-process agent's
            decisions); false acts on a timer, as a robot does (msgs_doc/README.md).
        control_period_s: timer period when not in lockstep: every new map is decided on
            at once, and the timer acts again on the latest map when no decision came
            within this long.
        cmd_vel_stamped: publish cmd_vel as geometry_msgs/TwistStamped (Jazzy
            diff_drive_controller) instead of Twist.
        base_frame: frame_id of a stamped cmd_vel.
        pose_max_age_s: the robot pose at a map's stamp is interpolated from odometry; the
            nearest sample within this age is used otherwise, else the newest.
        field_refresh_steps: a goal's distance field is reused while the path down it
            stays open, and recomputed at least every this many decisions (the in-process
            agent's rule, ``ObjectNavConfig.field_refresh_steps``; 1 = every decision).
        background_march: when not in lockstep, a new goal's field (or a refreshed one) is
            marched in a worker process while decisions follow the field they have, as
            long as its path is still open (a target's field, or a cut path, is marched in
            place); false marches every field in the decision.
        planner: core FMM planner settings.
        goal_update: core adaptive re-imagination rule.
        policy: core waypoint-policy settings.
    """

    fixed_frame: str = ''
    category_set: str = 'mp3d21'
    semantic_input: str = 'objects'
    goal_category: str = ''
    policy_name: str = 'goal'
    imagine_timeout_s: float = 120.0
    wait_for_imagine_s: float = 20.0
    retry_imagine_steps: int = 10
    lockstep: bool = True
    control_period_s: float = 0.5
    cmd_vel_stamped: bool = False
    base_frame: str = 'base_link'
    pose_max_age_s: float = 0.2
    field_refresh_steps: int = ObjectNavConfig.field_refresh_steps
    background_march: bool = True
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
        republish_period_s: re-publish the current frame, same stamp, when no action came
            for this long (a frame lost on the way is replaced; nodes ignore the copy of a
            frame they already have).
        action_timeout_s: re-publish the current frame with a new stamp when no action came
            for this long (a decision lost on the way is asked for again).
        step_period_s: simulated seconds per step (drives /clock).
        odom_frame: odometry frame (coincides with map in simulation).
        base_frame: robot body frame.
        camera_frame: optical frame of the camera images.
        publish_labels: also publish the ground-truth label image labels/image (16SC1).
        results_path: JSON file for the episode results ('' = none).
        command_source: 'action' (std_msgs/String), 'cmd_vel' (geometry_msgs/Twist) or
            'cmd_vel_stamped' (geometry_msgs/TwistStamped); velocities map to the nearest
            discrete action.
        episode_gap_s: wall seconds between announcing an episode (goal_category) and its
            first frame, so every node has the new goal.
        exit_when_done: shut down after the last episode.
        wait_for_nodes: node names (without namespace) that must subscribe to every camera
            and odometry topic, and be matched, before an episode's first frame (``goal
            record`` names its recorder, so a bag holds every frame from the first); empty:
            the first frame waits only for one rgb subscriber.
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
    republish_period_s: float = 1.0
    action_timeout_s: float = 60.0
    step_period_s: float = 0.5
    odom_frame: str = 'odom'
    base_frame: str = 'base_link'
    camera_frame: str = 'camera_color_optical_frame'
    publish_labels: bool = True
    results_path: str = ''
    command_source: str = 'action'
    episode_gap_s: float = 0.5
    exit_when_done: bool = False
    wait_for_nodes: Tuple[str, ...] = ()


NODE_CONFIGS = {
    'mapping_node': MappingNodeConfig,
    'segmentation_node': SegmentationNodeConfig,
    'imagination_node': ImaginationNodeConfig,
    'planner_node': PlannerNodeConfig,
    'sim_node': SimNodeConfig,
}
