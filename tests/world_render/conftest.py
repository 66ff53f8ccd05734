"""Fixtures for the renderer, motion and episode tests."""

import pytest

from goal_core.world.scene import Scene
from world_render_scenes import two_rooms


@pytest.fixture(scope='session')
def scene_two_rooms() -> Scene:
    return two_rooms()
