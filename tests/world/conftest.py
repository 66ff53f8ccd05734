"""Fixtures for the world tests: a few generated houses, built once per session."""

import pytest

from goal_core.world.house import generate_house
from goal_core.world.maps import full_semantic_map

HOUSE_SEEDS = tuple(range(12))


@pytest.fixture(scope='session')
def houses():
    """{seed: (Scene, GroundTruthMap)} for ``HOUSE_SEEDS`` (train-range seeds)."""
    out = {}
    for seed in HOUSE_SEEDS:
        scene = generate_house(seed)
        out[seed] = (scene, full_semantic_map(scene))
    return out
