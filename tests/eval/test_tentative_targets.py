"""The agent inspects a tentative target (learned mode) instead of stopping on it.

A two-room toy world; the mapper is the 2-D visibility mapper plus a made-up tentative
"chair" where there is none. The agent must walk to it, look at it for
``ObjectNavConfig.inspect_steps`` steps without stopping, forget it and still find the real
chair.
"""

import numpy as np

from goal_core.agent.agent import ObjectNavAgent
from goal_core.agent.config import ObjectNavConfig
from goal_core.agent.factory import build_policy
from goal_core.agent.observation import EvidenceMapper, MapUpdate
from goal_core.eval.config import EvalConfig
from goal_core.eval.runner import run_episode
from goal_core.maps import FIRST_CATEGORY_CHANNEL

from tests.eval.test_runner import episode, two_rooms

DECOY_XY = (2.6, 2.4)     # in the first room; the real chair is at (7.4, 2.5) in the second


class DecoyMapper(EvidenceMapper):
    """EvidenceMapper whose updates also hold tentative chair cells around ``DECOY_XY``
    (from update ``confirm_at_step`` on, the decoy is a real chair detection instead)."""

    def __init__(self, confirm_at_step=None):
        super().__init__()
        self.confirm_at_step, self.steps = confirm_at_step, 0

    def reset(self, geometry):
        super().reset(geometry)
        self.steps = 0
        cats = self.semantic.categories
        k = cats.channel('chair') - FIRST_CATEGORY_CHANNEL
        r, c = (int(v) for v in geometry.world_to_cell(*DECOY_XY))
        rr, cc = np.mgrid[r - 2:r + 3, c - 2:c + 3]
        self.cells = (rr.ravel(), cc.ravel())
        self.flat = np.sort((k * geometry.height + rr.ravel()) * geometry.width + cc.ravel())

    def update(self, obs):
        up = super().update(obs)
        self.steps += 1
        if self.confirm_at_step is not None and self.steps >= self.confirm_at_step:
            up.semantic.data[up.semantic.categories.channel('chair')][self.cells] = 1.0
            return MapUpdate(up.semantic, up.timings, changed=None)
        return MapUpdate(up.semantic, up.timings, changed=up.changed, tentative=self.flat)


def min_distance_m(trajectory, xy):
    t = np.asarray(trajectory)
    return float(np.hypot(t[:, 0] - xy[0], t[:, 1] - xy[1]).min())


def test_a_tentative_target_is_inspected_then_forgotten_and_the_real_one_found():
    world = two_rooms()
    ep = episode(world)
    cfg = ObjectNavConfig(inspect_steps=4)
    agent = ObjectNavAgent(build_policy('frontier'), DecoyMapper(), cfg)
    r = run_episode(world, ep, agent, EvalConfig(mode='gt2d', max_steps=200), 'frontier')
    assert r.inspections == 1
    assert min_distance_m(r.trajectory, DECOY_XY) < 1.3       # it went to look
    assert r.success and r.called_stop                      # and stopped at the real chair
    assert min_distance_m(r.trajectory[-2:], (7.4, 2.5)) < 1.5


def test_a_tentative_target_that_gets_confirmed_is_where_the_agent_stops():
    world = two_rooms()
    ep = episode(world)
    # The decoy is confirmed once the agent has begun to inspect it: from then on it counts
    # as a chair, so the episode ends with a stop next to it (a false stop: no chair there).
    steps = []

    class Confirming(DecoyMapper):
        def update(self, obs):
            if agent._inspected and self.confirm_at_step > self.steps:
                self.confirm_at_step = self.steps + 1
                steps.append(self.steps)
            return super().update(obs)

    agent = ObjectNavAgent(build_policy('frontier'), Confirming(confirm_at_step=10 ** 9),
                           ObjectNavConfig(inspect_steps=50))
    r = run_episode(world, ep, agent, EvalConfig(mode='gt2d', max_steps=200), 'frontier')
    assert steps and r.called_stop and not r.success and r.inspections == 0
    t = r.trajectory[-1]
    assert np.hypot(t[0] - DECOY_XY[0], t[1] - DECOY_XY[1]) < 1.3
