"""
Full-ROS-install bring-up: `ros2 launch parabot_control parabot.launch.py`.

Starts the same nodes with the same parameter files as the embedded `make bringup`
(parabot_control/bringup.py), with the same options: `sim_mode:=dynamic|kinematic` overrides
robot_sim_node's mode (default: the one in config/robot_sim_node.yaml), `record:=true` adds
recorder_node, `bag_dir:=DIR` sets where its bag goes, `robot_config:=PATH` gives every node
the robot description YAML PATH (bringup's --robot-config; '' = the installed
config/parabot.yaml). The `launch` package is not served as a
wheel, so this file is only used on a system ROS 2 Jazzy install.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node')


def _nodes(context):
    config = os.path.join(get_package_share_directory('parabot_control'), 'config')
    sim_mode = context.launch_configurations.get('sim_mode', '')
    record = context.launch_configurations.get('record', 'false').lower() in ('true', '1')
    bag_dir = context.launch_configurations.get('bag_dir', '')
    robot_config = context.launch_configurations.get('robot_config', '')
    if sim_mode not in ('', 'dynamic', 'kinematic'):
        raise RuntimeError(f"sim_mode: {sim_mode!r} is not 'dynamic' or 'kinematic'")
    actions = []
    for name in NODES + (('recorder_node',) if record else ()):
        params = [os.path.join(config, f'{name}.yaml')]
        if name == 'robot_sim_node' and sim_mode:
            params.append({'mode': sim_mode})
        if name == 'recorder_node' and bag_dir:
            params.append({'output_dir': bag_dir})
        if name != 'recorder_node' and robot_config:
            params.append({'robot_config': os.path.abspath(robot_config)})
        actions.append(Node(package='parabot_control', executable=name, name=name,
                            parameters=params, output='screen'))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('sim_mode', default_value='',
                              description='robot_sim_node mode: dynamic or kinematic '
                                          "('' = config/robot_sim_node.yaml)"),
        DeclareLaunchArgument('record', default_value='false',
                              description='also start recorder_node'),
        DeclareLaunchArgument('bag_dir', default_value='',
                              description="recorder_node output_dir ('' = bags/)"),
        DeclareLaunchArgument('robot_config', default_value='',
                              description="robot description YAML of every node ('' = the "
                                          'installed config/parabot.yaml)'),
        OpaqueFunction(function=_nodes),
    ])
