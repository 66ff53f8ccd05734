"""Channel layout of a semantic map, shared by ``goal_core.maps`` and ``goal_core.categories``.

Channel 0 is free space, channel 1 obstacles, channels 2.. the categories of a
``CategorySet`` in its order. ``goal_core.maps`` (the map convention) re-exports these
names; this module exists so that ``categories`` need not import ``maps``.
"""

FREE_CHANNEL = 0
OBSTACLE_CHANNEL = 1
FIRST_CATEGORY_CHANNEL = 2
NON_CATEGORY_CHANNELS = ('free', 'obstacle')
