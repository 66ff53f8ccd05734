"""The executor a node spins on (``spin_node``): the EventsExecutor or a wait set, the
``GOAL_ROS_EXECUTOR`` override, and ``Wakeup`` (a deferred callback on either)."""

import time

import pytest

from goal_ros.nodes.common import EXECUTOR_ENV, StartupError, Wakeup, executor_kind


def test_executor_kind_follows_the_node_unless_the_environment_says():
    assert executor_kind(True, {}) == 'events'
    assert executor_kind(False, {}) == 'wait_set'
    assert executor_kind(True, {EXECUTOR_ENV: 'wait_set'}) == 'wait_set'
    assert executor_kind(False, {EXECUTOR_ENV: 'events'}) == 'events'
    assert executor_kind(True, {EXECUTOR_ENV: ''}) == 'events'
    with pytest.raises(StartupError, match='must be one of'):
        executor_kind(True, {EXECUTOR_ENV: 'multi'})


@pytest.mark.parametrize('events', [True, False])
def test_wakeup_runs_its_callback_once_per_burst_of_triggers(domain_id, events):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id, args=[])
    try:
        node = rclpy.create_node('wakeup_probe', context=ctx)
        ran, ticks = [], []
        wake = Wakeup(node, lambda: ran.append(len(ticks)), events=events)

        def tick():                 # a callback of the node triggers, three times at once
            ticks.append(time.monotonic())
            if len(ticks) <= 4:
                for _ in range(3):
                    wake.trigger()
        node.create_timer(0.05, tick)
        executor = EventsExecutor(context=ctx) if events else SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        deadline = time.monotonic() + 5.0
        while len(ticks) < 8 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    # one run after each of the first four ticks (after the tick that triggered it, before
    # the next), none after the ticks that did not trigger
    assert ran == [1, 2, 3, 4], ran
