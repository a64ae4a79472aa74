"""
Tests of the conversions viz_node adds (messages only, no ROS graph).

The motor positions of every point of a planned JointTrajectory, and the quaternion of a
rotation matrix.

Expected quaternions by hand: a rotation by angle a about a unit axis u is
(u sin(a/2), cos(a/2)); w >= 0 is the chosen sign.
"""

import math

import numpy as np
from parabot_control.conversions import motor_positions_from_trajectory, \
    quaternion_from_matrix
import pytest
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def plan(names, rows):
    return JointTrajectory(joint_names=list(names), points=[
        JointTrajectoryPoint(positions=list(r)) for r in rows])


def test_positions_in_motor_order_whatever_the_message_order():
    names = ['joint4', 'joint3', 'joint5', 'joint1', 'joint2']      # a passive joint too
    rows = [[4, 3, 5, 1, 2], [40, 30, 50, 10, 20]]
    Q, reason = motor_positions_from_trajectory(plan(names, rows))
    assert reason == ''
    np.testing.assert_array_equal(Q, [[1, 2, 5, 4], [10, 20, 50, 40]])   # joint1, 2, 5, 4


@pytest.mark.parametrize('names,rows,needle', [
    (['joint1', 'joint2', 'joint5'], [[0, 0, 0]], 'missing motor joint(s) joint4'),
    (['joint1', 'joint2', 'joint5', 'joint9'], [[0, 0, 0, 0]], "unknown joint 'joint9'"),
    (['joint1', 'joint2', 'joint5', 'joint4'], [[0, 0, 0, 0], [0, 0]],
     'plan.points[1].positions: 2 values for 4 joint_names'),
    (['joint1', 'joint2', 'joint5', 'joint4'], [[0, 0, 0, 0], [0, float('nan'), 0, 0]],
     'plan.points[1].positions[1] (joint2): not finite (nan)'),
])
def test_a_bad_plan_names_the_field_and_the_value(names, rows, needle):
    Q, reason = motor_positions_from_trajectory(plan(names, rows), 'plan')
    assert Q is None and needle in reason, reason


def _rot(axis, a):
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K     # Rodrigues


@pytest.mark.parametrize('axis,a', [((0, 0, 1), math.pi / 2), ((1, 0, 0), math.pi),
                                    ((0, 1, 0), -2.5), ((1, 2, -2), 3.0), ((0, 0, 1), 0.0)])
def test_quaternion_by_hand(axis, a):
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    expected = np.append(u * math.sin(a / 2), math.cos(a / 2))
    if expected[3] < 0:
        expected = -expected
    T = np.eye(4)
    T[:3, :3] = _rot(axis, a)
    np.testing.assert_allclose(quaternion_from_matrix(T), expected, atol=1e-12)
