"""The demo's observer survives bad messages: a malformed result, action or camera image is
logged and counted, and the next good message is still handled (the executor keeps
spinning). No reruns: a race here is a bug."""

import pytest

from conftest import wait_for

pytestmark = pytest.mark.ros


def test_bad_messages_do_not_stop_the_observer(ros, tmp_path):
    pytest.importorskip('rerun')
    from sensor_msgs.msg import Image
    from std_msgs.msg import String
    from goal_ros.nodes.common import RELIABLE_QOS, SENSOR_QOS
    from goal_ros.observer import RESULTS_QOS, Observer
    obs = Observer(rrd_path=tmp_path / 'demo.rrd', context=ros.context)
    ros.executor.add_node(obs)
    try:
        results = ros.node.create_publisher(String, 'episode/result', RESULTS_QOS)
        rgb = ros.node.create_publisher(Image, 'rgb/image', SENSOR_QOS)
        actions = ros.node.create_publisher(String, 'action', RELIABLE_QOS)
        assert wait_for(lambda: results.get_subscription_count() > 0
                        and rgb.get_subscription_count() > 0
                        and actions.get_subscription_count() > 0, 20)
        for bad in ('{"episode_id": 0, "succ', '[1, 2]', 'null'):
            results.publish(String(data=bad))
        bad_image = Image(height=2, width=2, encoding='no-such-encoding', step=2,
                          data=bytes(4))
        for _ in range(4):                  # every 2nd frame is logged: two bad ones reach rerun
            rgb.publish(bad_image)
        results.publish(String(data='{"episode_id": 1, "target": "bed", "success": true, '
                                    '"spl": 0.5, "dts_m": 0.0, "steps": 9}'))
        actions.publish(String(data='move_forward'))
        assert wait_for(lambda: len(obs.results) == 1 and obs.actions['move_forward'] == 1, 20)
        assert obs.results[0]['target'] == 'bed'
        assert ros.spinner.thread.is_alive()
        assert obs.errors['Observer._on_result'] == 3, obs.errors
        assert obs.errors['_RerunLog._on_rgb'] >= 1, obs.errors
    finally:
        ros.spinner.remove_node(obs, before_destroy=obs.close)
