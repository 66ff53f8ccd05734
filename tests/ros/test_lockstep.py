"""The lock-step gate waits for the planner's action only before a newer camera image,
whatever order a recorder wrote one frame's messages in."""

import threading

import pytest

from goal_ros.lockstep import LockStepGate

IMG, ODOM, GOAL = 'sensor_msgs/msg/Image', 'nav_msgs/msg/Odometry', 'std_msgs/msg/String'


def _reader(msgtype):
    # the test's "raw" messages are their stamps (None: no header)
    return lambda raw: raw


class Planner:
    """An Event the test sets by hand; records where the gate waited."""

    def __init__(self, answers=True):
        self.acted = threading.Event()
        self.waits = []
        self.answers = answers
        real_wait = self.acted.wait

        def wait(timeout):
            self.waits.append(len(self.played))
            if self.answers:
                self.acted.set()
            return real_wait(0)
        self.acted.wait = wait
        self.played = []


def _play(gate, planner, messages):
    for topic, msgtype, stamp in messages:
        gate(topic, msgtype, stamp)
        planner.played.append((topic, stamp))


@pytest.mark.parametrize('image_first', [True, False])
def test_waits_only_before_a_newer_image(image_first):
    planner = Planner()
    gate = LockStepGate(planner.acted, timeout_s=1, stamp_reader=_reader)
    frame = lambda t: ([('/rgb/image', IMG, t), ('/depth/image', IMG, t), ('/odom', ODOM, t)]
                       if image_first else
                       [('/depth/image', IMG, t), ('/odom', ODOM, t), ('/rgb/image', IMG, t)])
    msgs = frame(10) + [('/goal_category', GOAL, None)] + frame(20) + frame(30)
    _play(gate, planner, msgs)
    starts = [i for i, (topic, _t, stamp) in enumerate(msgs)
              if topic == '/rgb/image' and stamp > 10]
    assert planner.waits == starts          # before images 20 and 30, nowhere else
    assert gate.frames == 2 and gate.timeouts == 0


def test_a_resent_image_and_late_copies_do_not_wait():
    planner = Planner()
    gate = LockStepGate(planner.acted, timeout_s=1, stamp_reader=_reader)
    _play(gate, planner, [('/rgb/image', IMG, 10), ('/rgb/image', IMG, 10),
                          ('/rgb/image', IMG, 5), ('/rgb/image', IMG, 20)])
    assert planner.waits == [3]


def test_an_action_already_heard_lets_the_next_frame_pass_and_a_missing_one_times_out():
    acted = threading.Event()
    gate = LockStepGate(acted, timeout_s=0.05, stamp_reader=_reader)
    gate('/rgb/image', IMG, 10)
    acted.set()                              # the planner acted on frame 10
    gate('/rgb/image', IMG, 20)
    assert gate.timeouts == 0 and not acted.is_set()
    gate('/rgb/image', IMG, 30)              # no action for frame 20
    assert gate.frames == 2 and gate.timeouts == 1


def test_the_stamp_comes_from_the_header_of_the_cdr_message():
    pytest.importorskip('rclpy')
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import Image
    from std_msgs.msg import String
    from goal_ros.lockstep import header_stamp_reader
    img = Image()
    img.header.stamp.sec, img.header.stamp.nanosec = 3, 250
    assert header_stamp_reader(IMG)(serialize_message(img)) == 3_000_000_250
    assert header_stamp_reader(GOAL)(serialize_message(String(data='bed'))) is None
