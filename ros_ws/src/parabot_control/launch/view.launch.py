"""
Full-ROS-install view: `ros2 launch parabot_control view.launch.py`.

robot_state_publisher on the URDF of parabot_model (the tree cut at joint7), fed by the
/joint_states of our robot_sim_node (all seven joints, the passive ones from the loop
closure), and RViz with rviz/parabot.rviz (fixed frame base_link, RobotModel, TF). Options:
`sim:=false` leaves the sim out (the real arm's /joint_states, or `make replay`), `rviz:=false`
leaves RViz out. The `launch`, robot_state_publisher and RViz packages are not served as
wheels: this file is only used on a system ROS 2 Jazzy install (the pip set-up has viz_node
and Foxglove instead).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

URDF = ('parabot_model', 'urdf', 'parabot.urdf')
RVIZ_CONFIG = ('parabot_control', 'rviz', 'parabot.rviz')
SIM = 'robot_sim_node'


def _share(package, *parts):
    return os.path.join(get_package_share_directory(package), *parts)


def _flag(context, name):
    return context.launch_configurations.get(name, 'true').lower() in ('true', '1')


def _nodes(context):
    with open(_share(*URDF)) as f:
        description = f.read()
    actions = [Node(package='robot_state_publisher', executable='robot_state_publisher',
                    name='robot_state_publisher', output='screen',
                    parameters=[{'robot_description': description}])]
    if _flag(context, 'sim'):
        actions.append(Node(package='parabot_control', executable=SIM, name=SIM,
                            output='screen',
                            parameters=[_share('parabot_control', 'config', f'{SIM}.yaml')]))
    if _flag(context, 'rviz'):
        actions.append(Node(package='rviz2', executable='rviz2', name='rviz2', output='screen',
                            arguments=['-d', _share(*RVIZ_CONFIG)]))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('sim', default_value='true',
                              description='start robot_sim_node (false: /joint_states from '
                                          'the arm or a replay)'),
        DeclareLaunchArgument('rviz', default_value='true', description='start RViz'),
        OpaqueFunction(function=_nodes),
    ])
