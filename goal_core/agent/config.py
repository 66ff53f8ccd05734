"""Agent defaults: the waypoint-update (adaptive re-imagination) rule and the policies."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

from goal_core.planning.config import PlannerConfig
from goal_core.embodiment import CameraConfig

_CAMERA = CameraConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class GoalUpdateConfig:
    """When to replace the long-term waypoint (GOAL's scripts: 5 / 320 cells, 10 steps, 15 / 0.5 m).

    Attributes:
        close_cells: replace when the geodesic distance to the waypoint is <= this (cells).
        far_cells: replace when it is >= this ...
        far_min_steps: ... and the waypoint is at least this many steps old.
        deadlock_steps: replace (and forbid the area) when the last this-many positions
            all lie within ``deadlock_radius_m`` of the oldest one.
        deadlock_radius_m: see above.
        invalid_radius_m: radius forbidden around a waypoint abandoned for a deadlock or
            for being unreachable (official: disk(15) cells).
        replace_when_observed: also replace a waypoint once its cell has been observed
            (an extension; off = the paper's rule).
    """

    close_cells: float = 5.0
    far_cells: float = 320.0
    far_min_steps: int = 10
    deadlock_steps: int = 15
    deadlock_radius_m: float = 0.5
    invalid_radius_m: float = 0.75
    replace_when_observed: bool = False


@dataclass(frozen=True)
class PolicyConfig:
    """Waypoint-policy settings.

    Attributes:
        n_steps: Euler steps per imagination (None = the imaginer's own: the count its model
            card names, chosen on val, else ``uncarded_n_steps``).
        uncarded_n_steps: Euler steps for a learned imaginer whose weights name no count
            (the ablations; the sampler's own default, the paper's 96, is a CPU budget of
            seconds per imagination).
        min_target_prob: the imagined target probability of the chosen cell must exceed this.
        confidence_threshold: None = trust the imaginer's ``confident`` flag; a number =
            ignore the flag and call the imagination confident when the chosen cell's
            probability is at least this (tuned on 'val' seeds only).
        waypoint_smoothing_m: None = the imaginer's ``ImaginationConfig.waypoint_smoothing_m``;
            a number = the waypoint is the argmax of the imagined target probability after a
            Gaussian of this sigma (metres; 0 = the plain argmax); confidence is still judged
            on the unsmoothed probability of the chosen cell.
        frontier_min_distance_m: ignore frontiers closer than this (the camera's blind zone).
        frontier_min_cluster_cells: drop frontier pieces smaller than this.
        target_threshold: a target channel value above this counts as the target seen.
        frontier_prob_weight: goal_frontier only (an extension, not the paper's rule):
            frontier utility per unit of imagined target probability within
            ``frontier_prob_reach_m`` beyond a segment (the frontier cost is 3 per metre, so
            30 makes a segment with p = 0.3 within reach worth 3 m of detour).
        frontier_prob_reach_m: goal_frontier only: how far beyond a frontier segment
            (metres, Chebyshev) the imagined target probability is read.
    """

    n_steps: Optional[int] = None
    uncarded_n_steps: int = 16
    min_target_prob: float = 0.0
    confidence_threshold: Optional[float] = None
    waypoint_smoothing_m: Optional[float] = None
    frontier_min_distance_m: float = 1.5
    frontier_min_cluster_cells: int = 10
    target_threshold: float = 0.5
    frontier_prob_weight: float = 30.0
    frontier_prob_reach_m: float = 2.0

    def __post_init__(self):
        if self.frontier_prob_weight < 0 or self.frontier_prob_reach_m < 0:
            raise ValueError('frontier_prob_weight and frontier_prob_reach_m must be >= 0, got '
                             f'{self.frontier_prob_weight}, {self.frontier_prob_reach_m}')


@dataclass(frozen=True)
class ExplorationConfig:
    """Frontier utility, blacklist and area-potential settings (tuned on 'val' seeds only;
    ``docs/benchmark.md`` gives the sources).

    Attributes:
        closing_cells: side of the square closing applied to the explored and free maps
            before frontiers are extracted (SemExp / PONI: 5).
        min_segment_m: frontier segments shorter than this are dropped (explore_lite 0.5 m).
        gain_per_m: utility per metre of frontier segment length (explore_lite gain_scale).
        cost_per_m: utility lost per metre of geodesic distance (explore_lite
            potential_scale, in metres here); utility = gain * length - cost * distance.
            3.0 (explore_lite's default potential_scale / gain_scale ratio) was the best
            of 0.5 / 1 / 3 / 6 on 30 val episodes (benchmarks/results/frontier_val_sweep.md).
        stick_bonus / stick_radius_m: a frontier segment within ``stick_radius_m`` of the
            previous waypoint gets this much extra utility (hysteresis against dithering).
        no_progress_steps / no_progress_min_m: a waypoint whose geodesic distance has not
            dropped by ``no_progress_min_m`` for this many steps is abandoned and
            blacklisted (explore_lite's progress timeout), for every policy.
        blacklist_radius_m: radius forbidden around an abandoned waypoint.
        area_norm_m2: PONI's area-potential normaliser (MP3D script: 40 m^2).
        area_segments: only the this-many longest frontier segments get an area potential
            (PONI: 5).
        pocket_max_m2: enclosed unknown pockets smaller than this (m^2) are not explored
            (``planning.frontier.fill_pockets``: floor a depth camera cannot see behind low
            furniture); 0 disables. 3.0 was chosen on 60 val episodes in gt mode (frontier
            SPL +6.2 [+2.8, +10.0]; 6.0 gave the same); the 2-D mode runs with 0
            (``goal_core.eval.config.exploration_for``).
    """

    closing_cells: int = 5
    min_segment_m: float = 0.5
    gain_per_m: float = 1.0
    cost_per_m: float = 3.0
    stick_bonus: float = 2.0
    stick_radius_m: float = 1.5
    no_progress_steps: int = 30
    no_progress_min_m: float = 0.25
    blacklist_radius_m: float = 1.0
    area_norm_m2: float = 40.0
    area_segments: int = 5
    pocket_max_m2: float = 3.0


#: Bumped whenever the agent's behaviour changes with no change to its settings, so that
#: benchmark records made by the older agent are rerun rather than tabulated beside new ones
#: (``goal_core.eval.runner.config_key``). 2: the blind-zone wedge stops at mapped obstacles;
#: 3: stuck next to the target, the agent turns to face it before it stops; 4: the deadlock
#: rule restarts when the target comes into view (turns made before do not count); 5: ... and
#: when a new waypoint is chosen (a waypoint was blacklisted for the steps spent on the last);
#: 6: the distances candidate waypoints are ranked by never cross a mapped wall
#: (``agent.ranking_distance``; the coarse FMM bridged one-cell walls); 7: a recorded
#: collision blocks its cells even on the agent's trail, and the trail is one cell wide
#: (``PlannerConfig.visited_radius_cells``).
AGENT_REVISION = 7


@dataclass(frozen=True)
class ObjectNavConfig:
    """Everything the ObjectNav agent needs besides its models.

    Attributes:
        turn_angle_deg: the agent's discrete turn (sizes the recovery manoeuvre).
        stuck_stop_distance_m: stuck next to the target this close: stop anyway.
        forget_target_radius_cells: target cells that prove unreachable are forgotten
            together with this neighbourhood (a false detection or a blocked object).
        field_refresh_steps: recompute a goal's distance field at least this often
            (``planning.field_cache``; 1 = every step).
        blind_zone_m / camera_hfov_deg: the floor this close in front of the camera is not
            in view; the agent treats that wedge as explored free space for frontier and
            waypoint choices (not for collision checking). 0 disables.
        stop_facing_deg: before stopping, turn until the nearest observed target cell is
            within this of the heading (success needs the target in view).
        inspect_steps: learned mode: a tentative target (``DetectionConfig.
            tentative_confidence``) that the agent has reached and faces is looked at for
            this many steps, turning left and right in turn; not detected by then, it is
            forgotten (with ``forget_target_radius_cells``) and exploring goes on.
        sensor_range_m / window_margin_m / window_block_cells: the active window (see
            ``ObjectNavAgent.reset``): cells within sensor range of any pose so far, plus
            the margin, rounded out to blocks of this many cells.
    """

    planner: PlannerConfig = field(default_factory=PlannerConfig)
    goal_update: GoalUpdateConfig = field(default_factory=GoalUpdateConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)
    turn_angle_deg: float = 30.0
    stuck_stop_distance_m: float = 0.3
    forget_target_radius_cells: int = 10
    field_refresh_steps: int = 10
    blind_zone_m: float = 1.45
    camera_hfov_deg: float = _CAMERA.hfov_deg
    stop_facing_deg: float = 30.0
    inspect_steps: int = 6
    sensor_range_m: float = _CAMERA.max_depth_m
    window_margin_m: float = 3.0
    window_block_cells: int = 40
