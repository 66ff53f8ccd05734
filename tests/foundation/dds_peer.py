"""Peer process for test_dds_two_process: a latched String publisher and a Trigger service."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger


class Peer(Node):

    def __init__(self, token: str):
        super().__init__('dds_peer')
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.create_publisher(String, 'greeting', qos)
        self.pub.publish(String(data=f'hello {token}'))
        self.calls = 0
        self.create_service(Trigger, 'ping', self.on_ping)

    def on_ping(self, request, response):
        self.calls += 1
        response.success = True
        response.message = f'pong {self.calls}'
        return response


def main():
    rclpy.init(args=sys.argv)
    node = Peer(sys.argv[1])
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
