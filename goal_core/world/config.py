"""Defaults of the procedural world (house generator, ground-truth maps, masks, datasets).

Plain dataclasses; YAML files and CLI flags mirror them through ``goal_core.config``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.maps import CELL_SIZE_M

_AGENT = AgentConfig()  # defaults come from the robot body, defined once


@dataclass(frozen=True)
class HouseConfig:
    """How ``generate_house`` lays out a house.

    Lengths are metres. The footprint is drawn uniformly in the width/depth ranges and
    split into rooms by recursive guillotine cuts snapped to ``grid_m``.
    """

    width_range_m: Tuple[float, float] = (6.0, 20.0)
    depth_range_m: Tuple[float, float] = (6.0, 15.0)
    rooms_range: Tuple[int, int] = (3, 12)
    m2_per_room: float = 17.0           # target mean room area; sets the room count
    min_room_side_m: float = 1.8
    grid_m: float = 0.1
    hallway_prob: float = 0.6           # chance of carving a corridor in houses of >= 6 rooms
    hallway_width_range_m: Tuple[float, float] = (1.2, 1.6)
    wall_height_m: float = 2.5
    wall_thickness_m: float = 0.1
    door_width_m: float = 0.9
    wide_opening_prob: float = 0.4      # living/dining/kitchen pairs may get a 1.2-1.6 m opening
    door_corner_clearance_m: float = 0.15
    door_keepout_depth_m: float = 0.9   # kept free of objects on both sides of a door
    extra_door_prob: float = 0.3        # loops between rooms that need no door
    object_density: float = 1.0         # multiplies the chance of every optional object
    agent_radius_m: float = _AGENT.radius_m  # rooms stay navigable for this radius
    max_layout_attempts: int = 60


@dataclass(frozen=True)
class MapConfig:
    """How ``full_semantic_map`` rasterises a scene.

    An object is an obstacle when its bottom is below ``obstacle_max_bottom_m`` and its
    category is not in ``non_obstacle_categories`` (wall-mounted pictures); every object
    appears in its category channel on its footprint whatever its height.
    """

    resolution_m: float = CELL_SIZE_M
    margin_m: float = 0.5
    category_set: str = 'mp3d21'
    agent_radius_m: float = AgentConfig().radius_m
    obstacle_max_bottom_m: float = 1.5
    non_obstacle_categories: Tuple[str, ...] = ('picture',)


@dataclass(frozen=True)
class MaskConfig:
    """Partial-map simulation along a shortest path between two random navigable points."""

    square_side_m: float = 3.0          # PONI visibility square
    waypoint_spacing_cells: int = 5     # PONI short-term-goal step
    min_path_m: float = 2.0             # retried until the two points are this far apart
    max_tries: int = 50
    hfov_deg: float = CameraConfig().hfov_deg
    view_range_m: float = CameraConfig().max_depth_m
    ray_step_cells: float = 0.5
    ray_spacing_deg: float = 0.5
    occluder_min_top_m: float = CameraConfig().height_m   # lower obstacles do not block the view


MASK_KINDS = ('square', 'egocentric')


@dataclass(frozen=True)
class DatasetConfig:
    """What ``build_dataset`` writes."""

    samples_per_house: int = 4
    mask_kinds: Tuple[str, ...] = ('square',)
    houses_per_shard: int = 16
    house: HouseConfig = field(default_factory=HouseConfig)
    map: MapConfig = field(default_factory=MapConfig)
    mask: MaskConfig = field(default_factory=MaskConfig)
