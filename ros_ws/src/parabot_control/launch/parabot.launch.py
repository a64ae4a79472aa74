"""Full-ROS-install bring-up: `ros2 launch parabot_control parabot.launch.py`.

Starts the same nodes with the same parameter files as the embedded `make bringup`
(parabot_control/bringup.py). The `launch` package is not served as a wheel, so this file is
only used on a system ROS 2 Jazzy install.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

NODES = ('robot_sim_node', 'ik_node', 'trajectory_node', 'dynamics_node')


def generate_launch_description():
    config = os.path.join(get_package_share_directory('parabot_control'), 'config')
    sim_mode = LaunchConfiguration('sim_mode')
    actions = [DeclareLaunchArgument('sim_mode', default_value='dynamic',
                                     description='robot_sim_node mode: dynamic or kinematic')]
    for name in NODES:
        params = [os.path.join(config, f'{name}.yaml')]
        if name == 'robot_sim_node':
            params.append({'mode': sim_mode})
        actions.append(Node(package='parabot_control', executable=name, name=name,
                            parameters=params, output='screen'))
    return LaunchDescription(actions)
