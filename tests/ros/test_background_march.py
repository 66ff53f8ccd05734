"""Marches in a worker process while the timer-mode planner follows the field it has.

The worker's field is bit-identical to one marched in process; a decision whose goal has
no field yet follows the held field while its path is open and asks the worker for the new
one, which the next decision after it finished uses; a target, a cut path and an empty
cache march in process; a broken worker turns into marching in process.
"""

import time

import numpy as np
import pytest

from goal_core.geometry import Pose2D
from goal_core.maps import MapGeometry
from goal_core.planning import PlannerConfig
from goal_ros.background_march import BackgroundMarcher, MarchedField, MarchRequest, march

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]

GEO = MapGeometry(80, 100, (0.0, 0.0), 0.05)


def room():
    """A 4 x 5 m free room with a wall across most of it (row 40, columns 0..79)."""
    trav = np.ones(GEO.shape, bool)
    trav[40, :80] = False
    return trav


def cells(*rc):
    mask = np.zeros(GEO.shape, bool)
    for r, c in rc:
        mask[r, c] = True
    return mask


def request(trav, goal, pose=Pose2D(0.5, 0.5, 0.0)):
    return MarchRequest(trav, goal, pose, GEO, PlannerConfig(), False, np.ones(GEO.shape, bool),
                        None, 0.0)


def wait_taken(marcher, timeout_s=60.0):
    """The finished march (None if the worker failed or the time ran out)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and marcher.available:
        done = marcher.take()
        if done is not None:
            return done
        time.sleep(0.02)
    return None


def test_the_worker_marches_the_field_the_process_would_one_at_a_time():
    req = request(room(), cells((70, 10)))
    marcher = BackgroundMarcher()
    try:
        assert marcher.submit('far side', req)
        assert not marcher.submit('another', req)          # one march at a time
        done = wait_taken(marcher)
        assert done is not None and done.key == 'far side' and done.geometry == GEO
        np.testing.assert_array_equal(done.field, march(req))
        # around the wall's end (column 80): longer than the 3.0 m straight line
        assert done.field[10, 10] > 3.0 + 1.0
        assert marcher.take() is None and not marcher.busy()     # taken once
        assert marcher.submit('old episode', req)
        marcher.discard()                                   # a new episode: never returned
        assert marcher.submit('again', req) and marcher.submitted == 3
        done = wait_taken(marcher)
        assert done is not None and done.key == 'again'
    finally:
        marcher.close()


def test_a_march_that_fails_in_the_worker_turns_into_marching_in_process():
    marcher = BackgroundMarcher()
    try:
        assert marcher.submit('bad', request(room(), cells((70, 10)), pose=None))
        assert wait_taken(marcher) is None
        assert not marcher.available and marcher.failed == 1
        assert not marcher.submit('next', request(room(), cells((70, 10))))
    finally:
        marcher.close()


class InstantMarcher:
    """The marcher's interface, marching in this process when ``finish()`` is called."""

    available = True

    def __init__(self):
        self.job, self.done, self.keys = None, None, []

    def busy(self):
        return self.job is not None

    def submit(self, key, req):
        if self.job is not None:
            return False
        self.job = (key, req)
        self.keys.append(key)
        return True

    def finish(self):
        key, req = self.job
        self.job, self.done = None, MarchedField(key, req.geometry, march(req), 0.01)

    def take(self):
        done, self.done = self.done, None
        return done

    def discard(self):
        self.job = None

    def close(self):
        pass


def test_a_timer_planner_follows_the_held_field_while_the_new_one_is_marched(ros):
    from rclpy.parameter import Parameter
    from goal_ros import planning as pl
    from goal_ros.nodes.planner_node import Followed, PlannerNode
    node = PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=False)])
    try:
        assert node.ahead is not None                       # on a timer: a worker
        node.ahead.close()
        node.ahead.marcher = fake = InstantMarcher()
        trav = room()
        pose = Pose2D(0.5, 0.5, 0.0)                        # cell (10, 10)
        g = pl.Grids(GEO, ~trav, np.ones(GEO.shape, bool), trav, trav, (10, 10))
        first, second = cells((70, 10)), cells((70, 90))    # both beyond the wall

        plan = node._plan(g, pose, first, False, 'frontier')     # nothing held: in process
        assert not isinstance(plan, Followed) and fake.keys == []
        held = plan.field
        plan = node._plan(g, pose, second, False, 'frontier')    # a new goal: follow, ask
        assert isinstance(plan, Followed) and plan.field is held and len(fake.keys) == 1
        plan = node._plan(g, pose, second, False, 'frontier')    # still marching: follow
        assert isinstance(plan, Followed) and len(fake.keys) == 1
        fake.finish()
        marched = fake.done.field
        plan = node._plan(g, pose, second, False, 'frontier')    # the worker's field
        assert not isinstance(plan, Followed) and plan.field is marched
        assert marched[70, 90] == 0.0 and np.isfinite(marched[10, 10])
        assert node.fields.miss_reasons['new goal (in the worker)'] == 1

        node.fields.refresh_steps = 1                       # its own field, only old:
        plan = node._plan(g, pose, second, False, 'frontier')    # followed as the goal's
        assert not isinstance(plan, Followed) and plan.field is marched
        assert len(fake.keys) == 2 and node.fields.miss_reasons['refresh (in the worker)'] == 1
        fake.finish()
        node.fields.refresh_steps = 10

        # a target's field is marched in process (its stop reads the distance to it)
        plan = node._plan(g, pose, first, True, 'target')
        assert not isinstance(plan, Followed) and len(fake.keys) == 2
        target_field = plan.field
        assert np.isfinite(target_field[10, 10])
        # the wall closed: the held path is cut, the next goal is marched in process
        cut = trav.copy()
        cut[40, :] = False
        g_cut = pl.Grids(GEO, ~cut, np.ones(GEO.shape, bool), cut, cut, (10, 10))
        plan = node._plan(g_cut, pose, second, False, 'frontier')
        assert not isinstance(plan, Followed) and len(fake.keys) == 2
        assert plan.field is not target_field and np.isinf(plan.field[10, 10])
        node._plan(g, pose, first, False, 'frontier')      # held again, its path open
        assert isinstance(node._plan(g, pose, cells((70, 50)), False, 'frontier'), Followed)
        assert fake.busy()
        node.reset_episode()                                # a new episode forgets it
        assert not fake.busy()
    finally:
        node.destroy_node()


def test_a_timer_planner_whose_worker_failed_marches_in_process(ros):
    from rclpy.parameter import Parameter
    from goal_ros import planning as pl
    from goal_ros.nodes.planner_node import Followed, PlannerNode
    node = PlannerNode(context=ros.context, parameter_overrides=[
        Parameter('lockstep', value=False)])
    try:
        node.ahead.close()
        node.ahead.marcher = fake = InstantMarcher()
        trav = room()
        g = pl.Grids(GEO, ~trav, np.ones(GEO.shape, bool), trav, trav, (10, 10))
        pose = Pose2D(0.5, 0.5, 0.0)
        node._plan(g, pose, cells((70, 10)), False, 'frontier')
        fake.available = False                              # the worker died
        plan = node._plan(g, pose, cells((70, 90)), False, 'frontier')
        assert not isinstance(plan, Followed) and fake.keys == [] and node.ahead is None
        assert plan.field[70, 90] == 0.0                    # marched here, for this goal
    finally:
        node.destroy_node()


def test_a_lockstep_planner_marches_in_process(ros):
    """Lock-step decides exactly as the in-process agent: no worker."""
    from goal_ros.nodes.planner_node import PlannerNode
    node = PlannerNode(context=ros.context)
    try:
        assert node.params.config.lockstep and node.ahead is None
    finally:
        node.destroy_node()
