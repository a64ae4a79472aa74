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


def declare(node, name, default, description, *, read_only=False, low=None, high=None):
    """Declare a parameter with a descriptor (description with unit, range, read_only)."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(low if low is not None else -1e300),
            to_value=float(high if high is not None else 1e300), step=0.0)]
    return node.declare_parameter(name, default, desc).value
