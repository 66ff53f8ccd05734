"""House statistics on a hand-made plan with known answers."""

import pytest

from goal_core.world.maps import full_semantic_map
from goal_core.world.scene import Door, ObjectInstance, Room, Scene
from goal_core.world.stats import door_steps_from_corridors, house_stats


def _plan():
    rooms = [Room(0, 'hallway', 0.0, 0.0, 6.0, 1.5), Room(1, 'bedroom', 0.0, 1.5, 3.0, 5.0),
             Room(2, 'closet', 0.0, 5.0, 3.0, 7.0), Room(3, 'living_room', 3.0, 1.5, 6.0, 5.0)]
    doors = [Door((0, 1), (1.5, 1.5), 0.9, 'x'), Door((0, 3), (5.5, 1.5), 0.9, 'x'),
             Door((1, 2), (1.5, 5.0), 0.9, 'x')]
    objects = [ObjectInstance(0, 'bed', (1.5, 3.5, 0.25), (1.4, 2.0, 0.5), room=1),
               ObjectInstance(1, 'cushion', (1.5, 4.2, 0.55), (0.5, 0.3, 0.1), room=1),
               ObjectInstance(2, 'sofa', (4.5, 4.5, 0.4), (2.0, 0.8, 0.8), room=3)]
    return Scene(6.0, 7.0, rooms, doors, objects, metadata={'shape': 'L'})


def test_stats_of_a_hand_made_plan():
    scene = _plan()
    st = house_stats(scene)
    assert st.shape == 'L'
    assert st.footprint_m2 == pytest.approx(9.0 + 10.5 + 6.0 + 10.5)
    assert st.bbox_m2 == pytest.approx(42.0)
    assert st.navigable_m2 is None
    assert (st.rooms, st.corridors, st.doors, st.objects) == (4, 1, 3, 3)
    assert st.corridor_length_m == pytest.approx(6.0)
    assert st.dead_end_corridors == 1            # the west end: no door within 1 m
    assert st.rooms_behind_others == 1           # the closet, through the bedroom
    assert st.per_category == {'bed': 1, 'cushion': 1, 'sofa': 1}
    assert door_steps_from_corridors(scene) == {0: 0, 1: 1, 3: 1, 2: 2}


def test_navigable_area_comes_from_the_map():
    scene = _plan()
    st = house_stats(scene, full_semantic_map(scene))
    # Less than the floor (walls, the bed and sofa, the 0.18 m radius), but most of it.
    assert 0.4 * st.footprint_m2 < st.navigable_m2 < st.footprint_m2 - 2.8 - 1.6
