"""
robot_sim_node with a plant that is not the model, and measurement noise (real rclpy, process).

The plant (config/plant_example.yaml: payload 1.5 kg, body 3 x 1.1) held at home: the drive's
torque settles at the plant's holding torque, computed here by hand (virtual work at home, as
in test_sim_dynamics_nodes.py, with the plant's masses), not at the model's; the published
effort and positions scatter with the standard deviations asked for.
"""

import math
import time

import numpy as np
from parabot_control.processes import config_dir
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState

ROBOT = load_robot()
PLANT = config_dir() / 'plant_example.yaml'
G_ACC = 9.81


def plant_holding_torque_joint5_nm():
    """Virtual work at home: forearm (x 1.1) and 1.5 kg payload ahead, crank and coupler behind."""
    design = ROBOT.description.sections['design']
    rho = design['material']['density_kg_m3']
    d2, d3, d4 = (ROBOT.description.lengths_m[k] for k in ('d2', 'd3', 'd4'))
    forearm_tube = rho * math.pi / 4 * (0.064 ** 2 - 0.060 ** 2) * (d3 + d4)
    crank = rho * (0.014 ** 2 - 0.010 ** 2) * d3
    coupler = rho * (0.026 ** 2 - 0.020 ** 2) * d2
    forearm = 1.1 * (forearm_tube * (d4 - d3) / 2 + 0.6 * d4)      # body 3 x 1.1
    moment = forearm + 1.5 * d4 - crank * d3 / 2 - coupler * d3
    return -G_ACC * moment


@pytest.fixture
def listener(ros_context):
    node = rclpy.create_node('plant_noise_test', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    got = []
    node.create_subscription(JointState, '/joint_states', got.append, 1000)
    yield ex, got
    node.destroy_node()


def test_plant_held_at_home_with_noise(listener, node_processes, tmp_path):
    ex, got = listener
    node_processes('robot_sim_node', None, [
        '--params-file', str(config_dir() / 'robot_sim_node.yaml'), '-p', 'mode:=dynamic',
        '-p', f'plant_config:={PLANT}', '-p', 'effort_noise_nm:=0.05',
        '-p', 'position_noise_rad:=0.001', '-p', 'noise_seed:=3'],
        log_path=tmp_path / 'robot_sim_node.log')
    end = time.monotonic() + 30.0
    while len(got) < 10 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    assert got, (tmp_path / 'robot_sim_node.log').read_text()
    end = time.monotonic() + 2.0           # settle on the plant's load
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    got.clear()
    while len(got) < 300 and time.monotonic() < end + 30.0:
        ex.spin_once(timeout_sec=0.05)
    names = list(got[0].name)
    i5 = names.index('joint5')
    effort = np.array([m.effort[i5] for m in got])
    pos = np.array([m.position[i5] for m in got])
    expected = plant_holding_torque_joint5_nm()
    assert -8.7 < expected < -8.3                  # the plant's, not the model's 6.26 N.m
    assert np.mean(effort) == pytest.approx(expected, abs=0.05)
    assert 0.03 < np.std(effort) < 0.08            # the 0.05 N.m asked for
    assert 0.0006 < np.std(pos) < 0.0015           # the 1 mrad asked for (the state is at rest)
    log = (tmp_path / 'robot_sim_node.log').read_text()
    assert 'plant' in log and 'plant_example.yaml' in log
