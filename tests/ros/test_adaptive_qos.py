"""AdaptiveSubscription: its reliability follows the publishers, its depth stays its own."""

from rclpy.qos import ReliabilityPolicy
from std_msgs.msg import String

from conftest import wait_for


def test_a_subscription_that_follows_the_publishers_keeps_its_depth(ros):
    import rclpy
    from goal_ros.nodes.common import (CAMERA_PUB_QOS, SENSOR_QOS, WHOLE_CLOUD_QOS,
                                       AdaptiveSubscription)
    assert WHOLE_CLOUD_QOS.depth == 1
    assert WHOLE_CLOUD_QOS.reliability == ReliabilityPolicy.RELIABLE
    got = []
    sub = AdaptiveSubscription(ros.node, String, 'whole', got.append, 'auto', period_s=0.2,
                               depth=1)
    assert sub.qos.depth == 1 and sub.active == ReliabilityPolicy.BEST_EFFORT   # until seen
    other = rclpy.create_node('two_cameras', context=ros.context)
    try:
        reliable = other.create_publisher(String, 'whole', CAMERA_PUB_QOS)    # depth 5
        assert wait_for(lambda: sub.active == ReliabilityPolicy.RELIABLE, 30)
        assert sub.qos.reliability == ReliabilityPolicy.RELIABLE and sub.qos.depth == 1
        assert sub.switches == 1

        def delivered(pub, data):
            pub.publish(String(data=data))
            return any(m.data == data for m in got)
        assert wait_for(lambda: delivered(reliable, 'reliable'), 30, period_s=0.2)
        # a best-effort publisher joins: back to best effort, still one sample kept
        best_effort = other.create_publisher(String, 'whole', SENSOR_QOS)
        assert wait_for(lambda: sub.active == ReliabilityPolicy.BEST_EFFORT, 30)
        assert sub.qos.depth == 1 and sub.switches == 2
        assert wait_for(lambda: delivered(best_effort, 'best effort'), 30, period_s=0.2)
    finally:
        other.destroy_node()
