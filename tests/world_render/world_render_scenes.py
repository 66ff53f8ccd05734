"""Hand-made scenes with known geometry for the renderer, motion and episode tests."""

from goal_core.world.scene import Door, ObjectInstance, Room, Scene


def box_room(width=4.0, depth=3.0, objects=(), name='box_room') -> Scene:
    """One closed room ``[0, width] x [0, depth]``; walls 0.1 m thick centred on the edges,
    so the inner wall faces lie at 0.05 and ``width - 0.05`` (x), 0.05 and ``depth - 0.05`` (y)."""
    return Scene(width, depth, [Room(0, 'living_room', 0.0, 0.0, width, depth)], [],
                 list(objects), seed=None, name=name)


def two_rooms() -> Scene:
    """Living room [0,5]x[0,4] and kitchen [5,9]x[0,4] joined by a 0.9 m door at (5, 2)."""
    rooms = [Room(0, 'living_room', 0.0, 0.0, 5.0, 4.0), Room(1, 'kitchen', 5.0, 0.0, 9.0, 4.0)]
    doors = [Door((0, 1), (5.0, 2.0), 0.9, 'y')]
    objects = [
        ObjectInstance(10, 'sofa', (2.0, 3.4, 0.4), (2.0, 0.9, 0.8), 0.0, 0),
        ObjectInstance(11, 'table', (2.0, 1.6, 0.375), (1.2, 0.8, 0.75), 0.3, 0),
        ObjectInstance(12, 'chair', (1.0, 1.0, 0.45), (0.45, 0.45, 0.9), 0.0, 0),
        ObjectInstance(13, 'plant', (4.6, 0.4, 0.5), (0.4, 0.4, 1.0), 0.0, 0),
        ObjectInstance(14, 'counter', (7.0, 3.6, 0.45), (3.0, 0.6, 0.9), 0.0, 1),
        ObjectInstance(15, 'picture', (0.07, 2.0, 1.6), (0.04, 0.8, 0.6), 0.0, 0),
        ObjectInstance(16, 'chair', (7.0, 1.0, 0.45), (0.45, 0.45, 0.9), 0.7, 1),
    ]
    return Scene(9.0, 4.0, rooms, doors, objects, seed=None, name='two_rooms')

