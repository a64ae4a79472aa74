"""Small helpers shared by the nodes: parameter declaration and the robot config path."""

import os

from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor


def installed_robot_config() -> str:
    """share/parabot_model/config/parabot.yaml of the installed workspace."""
    try:
        share = get_package_share_directory('parabot_model')
    except PackageNotFoundError:
        share = ''
    path = os.path.join(share, 'config', 'parabot.yaml')
    if share and os.path.isfile(path):
        return path
    from parabot_model.robot import default_config_path
    return str(default_config_path())


def robot_config_parameter(node) -> str:
    """Declare `robot_config` (a path; '' = the installed config/parabot.yaml) and resolve it."""
    path = declare(node, 'robot_config', '',
                   "Path of the robot description YAML ('' = installed config/parabot.yaml)",
                   read_only=True)
    return path or installed_robot_config()


def load_node_robot(node_name: str, path: str, prepare=None):
    """The robot of a node's `robot_config`, with `prepare(robot)` run on it (build the models
    the node needs now, not on its first message). A bad file ends the node at start-up with
    one line naming the node, the parameter and the problem (ConfigError names key and value).
    """
    from parabot_model import ConfigError, load_robot
    try:
        robot = load_robot(path)
        if prepare is not None:
            prepare(robot)
    except (ConfigError, OSError) as exc:
        raise SystemExit(f'{node_name}: robot_config: {exc}') from None
    return robot


def warn_if_slow_dynamics(node, robot):
    """Log once at start-up when the dynamics run without the generated code (identified
    parameters outside its pattern, say): every torque then costs the reference recursion."""
    reason = robot.dynamics.fast_path_reason
    if reason:
        node.get_logger().warning(
            f'dynamics: the generated fast path is off: {reason}')
    return reason


def declare(node, name, default, description, *, read_only=False, low=None, high=None):
    """Declare a parameter with a descriptor (description with unit, range, read_only)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(low if low is not None else -1e300),
            to_value=float(high if high is not None else 1e300), step=0.0)]
    return node.declare_parameter(name, default, desc).value


def joint_angle_map(robot):
    """(theta0 (7,), G (7, 4)) with robot.joint_angles(q) == theta0 + G @ q: the loop closure
    of the parallelogram is affine in the motor angles. Read off the model once (a node then
    maps motor angles and velocities to all seven joints with one small product instead of a
    model call per message); checked on random configurations, ValueError if not affine."""
    import numpy as np
    theta0 = np.asarray(robot.joint_angles(np.zeros(4)), dtype=float)
    G = np.stack([np.asarray(robot.joint_angles(e), dtype=float) - theta0
                  for e in np.eye(4)], axis=1)
    q = np.random.default_rng(0).uniform(-4.0, 4.0, size=(8, 4))
    if not np.allclose(robot.joint_angles(q), theta0 + q @ G.T, atol=1e-12, rtol=0.0):
        raise ValueError('joint_angle_map: the loop closure of this robot is not affine in q')
    return theta0, G


def set_realtime_priority(node, priority) -> str:
    """SCHED_FIFO at `priority` (1..99) for the calling thread, the one that will spin `node`
    (0: leave normal scheduling). Returns '' or why it was refused (no CAP_SYS_NICE, rtprio
    limit), which is also logged as a warning: the node then runs at normal priority."""
    import os
    if priority <= 0:
        return ''
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except (OSError, AttributeError, ValueError) as exc:
        msg = f'realtime_priority {priority}: SCHED_FIFO refused ({exc}); normal scheduling'
        node.get_logger().warning(msg)
        return msg
    return ''


def spin_node(node_class, args=None):
    """The `main()` of a node that spins on the default executor: init, spin until Ctrl-C or
    an external shutdown, then destroy the node and shut down (STYLE.md's main pattern)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
