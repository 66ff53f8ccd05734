"""Defaults of the procedural world (house generator, ground-truth maps, masks, datasets).

Plain dataclasses; YAML files and CLI flags mirror them through ``goal_core.config``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Tuple

from goal_core.embodiment import AgentConfig, CameraConfig
from goal_core.maps import CELL_SIZE_M
from goal_core.world.shapes import OBJECT_STYLES

_AGENT = AgentConfig()  # defaults come from the robot body, defined once


HOUSE_SHAPES = ('rect', 'L', 'T', 'U', 'H', 'E', 'Z', 'cross')


@dataclass(frozen=True)
class HouseConfig:
    """How ``generate_house`` lays out a house.

    Lengths are metres, areas square metres. ``version`` picks the generator:

    * 3 (default, MP3D scale): a footprint of one to five rectangular *wings* (shapes in
      ``HOUSE_SHAPES``: L, T, U, H, E, Z, cross and a rare plain rectangle) of total area
      drawn log-normally (median ``footprint_area_median_m2``, clipped to
      ``footprint_area_range_m2``); a corridor along every wing, joined at the wing
      junctions; the strips beside the corridors and the wing ends cut into rooms.
    * 2: one rectangle ``width_range_m x depth_range_m`` split by guillotine cuts, with an
      optional corridor (``hallway_prob``); ``HouseConfig.v2()`` gives its exact defaults.

    ``rooms_range`` and ``m2_per_room`` (corridors count as rooms) apply to both versions;
    the fields marked v2 or v3 only to one.
    """

    version: int = 3
    rooms_range: Tuple[int, int] = (6, 25)
    m2_per_room: float = 18.0           # target mean room area; sets the room count (v3:
                                        # of the rooms besides the corridors)
    min_room_side_m: float = 1.8
    grid_m: float = 0.1
    # v3: footprint
    footprint_area_range_m2: Tuple[float, float] = (80.0, 600.0)
    footprint_area_median_m2: float = 250.0
    footprint_area_sigma: float = 0.5   # of log(area)
    shape_weights: Tuple[Tuple[str, float], ...] = (
        ('L', 0.22), ('T', 0.14), ('U', 0.18), ('H', 0.1), ('E', 0.1), ('Z', 0.1),
        ('cross', 0.08), ('rect', 0.08))
    wing_width_range_m: Tuple[float, float] = (6.0, 10.5)   # across a wing
    min_arm_length_m: float = 4.0       # how far a wing sticks out of the main one
    corridor_width_range_m: Tuple[float, float] = (1.4, 1.8)
    end_room_prob: float = 0.7          # a corridor stops at a room spanning the wing's end
    # v2: footprint
    width_range_m: Tuple[float, float] = (6.0, 20.0)
    depth_range_m: Tuple[float, float] = (6.0, 15.0)
    hallway_prob: float = 0.6           # chance of carving a corridor in houses of >= 6 rooms
    hallway_width_range_m: Tuple[float, float] = (1.2, 1.6)
    # both
    wall_height_m: float = 2.5
    wall_thickness_m: float = 0.1
    door_width_m: float = 0.9
    wide_opening_prob: float = 0.4      # living/dining/kitchen pairs may get a 1.2-1.6 m opening
    door_corner_clearance_m: float = 0.15
    door_keepout_depth_m: float = 0.9   # kept free of objects on both sides of a door
    extra_door_prob: float = 0.3        # loops between rooms that need no door
    object_density: float = 1.0         # multiplies the chance of every optional object
    agent_radius_m: float = _AGENT.radius_m  # rooms stay navigable for this radius
    passage_margin_m: float = 0.1       # v3: doors connect, no pocket cut off, for radius + this
    max_layout_attempts: int = 60
    object_style: str = 'box'           # 'parts': six categories drawn in parts inside their
                                        # boxes (goal_core.world.shapes); footprints unchanged

    def __post_init__(self):
        if self.version not in (2, 3):
            raise ValueError(f'HouseConfig.version must be 2 or 3, got {self.version!r}')
        if self.object_style not in OBJECT_STYLES:
            raise ValueError(f'HouseConfig.object_style must be one of {OBJECT_STYLES}, got '
                             f'{self.object_style!r}')
        lo, hi = self.rooms_range
        if not 1 <= lo <= hi:
            raise ValueError(f'HouseConfig.rooms_range must be 1 <= lo <= hi, got {self.rooms_range}')
        alo, ahi = self.footprint_area_range_m2
        if not 0 < alo <= ahi:
            raise ValueError('HouseConfig.footprint_area_range_m2 must be 0 < lo <= hi, got '
                             f'{self.footprint_area_range_m2}')
        unknown = [s for s, _ in self.shape_weights if s not in HOUSE_SHAPES]
        if unknown or not any(w > 0 for _, w in self.shape_weights) or \
                any(w < 0 for _, w in self.shape_weights):
            raise ValueError(f'HouseConfig.shape_weights: need shapes from {HOUSE_SHAPES} with '
                             f'non-negative weights, some positive; got {self.shape_weights}')

    @classmethod
    def v2(cls, **overrides) -> 'HouseConfig':
        """The version-2 generator with its own defaults (single-rectangle houses, 3-12 rooms)."""
        return cls(**{'version': 2, 'rooms_range': (3, 12), 'm2_per_room': 17.0, **overrides})

    @classmethod
    def small(cls, **overrides) -> 'HouseConfig':
        """Version-3 houses at the small end (80-140 m^2, 6-9 rooms), for fast tests."""
        return cls(**{'footprint_area_range_m2': (80.0, 140.0), 'footprint_area_median_m2': 105.0,
                      'rooms_range': (6, 9), **overrides})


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
