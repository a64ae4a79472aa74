from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'parabot_control'
here = os.path.dirname(os.path.abspath(__file__))
# The node parameter files (config/<node>.yaml) live at the repository's top level beside the
# robot description, where users edit them; install them with the package so that installed
# code (launch file, `ros2 run ... --params-file`) finds share/parabot_control/config/. The
# Foxglove layout (config/foxglove/) is installed beside them, for the same reason.
repo_config = os.path.relpath(os.path.join(here, '..', '..', '..', 'config'), here)

# One console script per node: install/parabot_control/lib/parabot_control/<name>, which is
# what `ros2 run parabot_control <name>` execs on a full ROS 2 install.
NODES = [
    'dynamics_node',
    'ik_node',
    'robot_sim_node',
    'trajectory_node',
    'reference_echo_node',
    'recorder_node',
    'player_node',
    'viz_node',
]

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob(os.path.join(repo_config, '*.yaml'))
         + glob(os.path.join(repo_config, '*.xml'))),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/config/foxglove',
         glob(os.path.join(repo_config, 'foxglove', '*.json'))),
        ('share/' + package_name + '/rviz', glob('rviz/*.rviz')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='parabot maintainers',
    maintainer_email='maintainers@parabot.dev',
    description='rclpy nodes of the parabot arm.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': [
        f'{name} = {package_name}.{name}:main' for name in NODES
    ] + [
        'bringup = parabot_control.bringup:main',
    ]},
)
