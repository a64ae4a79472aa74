"""ik_node: the kinematics services of the parabot arm.

Services (defaults, remappable):
  /parabot/compute_fk  parabot_interfaces/srv/ComputeFK   motor angles -> tool0 pose, all joints
"""

from dataclasses import dataclass

from parabot_interfaces.srv import ComputeFK
from parabot_model import ConfigError, load_robot
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from .conversions import BASE_FRAME, joint_state_all, motor_vector_from_joint_state, \
    pose_stamped
from .node_util import robot_config_parameter


@dataclass(frozen=True)
class IkNodeParams:
    robot_config: str


class IkNode(Node):

    def __init__(self, **kwargs):
        super().__init__('ik_node', **kwargs)
        self.params = IkNodeParams(
            robot_config=robot_config_parameter(self))
        try:
            self.robot = load_robot(self.params.robot_config)
        except (ConfigError, OSError) as exc:
            raise SystemExit(f'ik_node: robot_config: {exc}') from None
        self._fk_srv = self.create_service(ComputeFK, '/parabot/compute_fk',
                                           self._handle_compute_fk)
        self.get_logger().info(f'ik_node ready (robot {self.params.robot_config})')

    def _handle_compute_fk(self, request, response):
        try:
            q, reason = motor_vector_from_joint_state(request.robot_state, 'robot_state')
            if reason:
                response.success, response.message = False, reason
                return response
            lim_reason = self._limit_reason(q)
            T = self.robot.fk(q)
            stamp = self.get_clock().now().to_msg()
            response.pose_stamped = pose_stamped(T, stamp, BASE_FRAME)
            response.joint_state = joint_state_all(self.robot.joint_angles(q), stamp)
            response.success = True
            response.message = lim_reason
        except Exception as exc:  # a service always answers; the node keeps running
            self.get_logger().error(f'compute_fk failed: {exc!r}')
            response.success, response.message = False, f'internal error: {exc!r}'
        return response

    def _limit_reason(self, q) -> str:
        """A warning (not an error) when the configuration is outside the limits."""
        desc = self.robot.description
        for joint, angle in zip(self.robot.motor_joints, q):
            lim = desc.limits[joint]
            if not lim.lower <= angle <= lim.upper:
                return (f'warning: robot_state {joint} = {angle!r} outside its limits '
                        f'[{lim.lower!r}, {lim.upper!r}]')
        psi = float(q[1] - q[2])
        lo, hi = desc.parallelogram_range
        if not lo <= psi <= hi:
            return (f'warning: parallelogram angle joint2 - joint5 = {psi!r} outside '
                    f'[{lo!r}, {hi!r}]')
        return ''


def main(args=None):
    rclpy.init(args=args)
    node = None
    try:
        node = IkNode()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
