"""
reference_echo_node: republishes each /parabot/reference as a JointState, computing nothing.

The latency baseline of the dynamics node (benchmarks/bench_nodes.py): same subscription, same
message types, no model call.
"""

from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .node_util import spin_node


class ReferenceEchoNode(Node):

    def __init__(self, **kwargs):
        super().__init__('reference_echo_node', **kwargs)
        qos = QoSProfile(depth=10)
        self._pub = self.create_publisher(JointState, '/parabot/reference_echo', qos)
        self._sub = self.create_subscription(JointTrajectory, '/parabot/reference',
                                             self._on_reference, qos)

    def _on_reference(self, msg):
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = list(msg.joint_names)
        if msg.points:
            out.position = msg.points[0].positions
        self._pub.publish(out)


def main(args=None):
    spin_node(ReferenceEchoNode, args)


if __name__ == '__main__':
    main()
