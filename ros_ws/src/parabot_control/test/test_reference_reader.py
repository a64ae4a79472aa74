"""
Tests of MotorReferenceReader and the SolveIK request validator, without a ROS graph.

MotorReferenceReader (conversions.py): the /parabot/reference message -> motor vectors, and
the SolveIK request validator, without a ROS graph (messages only).
"""

import math

from builtin_interfaces.msg import Duration
import numpy as np
from parabot_control.conversions import MotorReferenceReader
from parabot_control.ik_node import validate_solve_ik_request
from parabot_interfaces.srv import SolveIK
import pytest
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def reference(names, pos, vel=(), acc=(), points=1):
    msg = JointTrajectory(joint_names=list(names))
    msg.points = [JointTrajectoryPoint(positions=list(pos), velocities=list(vel),
                                       accelerations=list(acc)) for _ in range(points)]
    return msg


def test_reads_by_name_in_motor_order():
    reader = MotorReferenceReader()
    # names in another order, plus a passive joint that is ignored
    msg = reference(['joint4', 'joint6', 'joint5', 'joint2', 'joint1'],
                    [4.0, 6.0, 5.0, 2.0, 1.0], [40, 60, 50, 20, 10], [-4, -6, -5, -2, -1])
    q, qd, qdd, reason = reader.read(msg)
    assert reason == ''
    assert q.tolist() == [1.0, 2.0, 5.0, 4.0]
    assert qd.tolist() == [10.0, 20.0, 50.0, 40.0]
    assert qdd.tolist() == [-1.0, -2.0, -5.0, -4.0]
    # the cached index map follows a change of joint_names
    q, _, _, reason = reader.read(reference(['joint1', 'joint2', 'joint5', 'joint4'],
                                            [1.0, 2.0, 3.0, 4.0]))
    assert reason == '' and q.tolist() == [1.0, 2.0, 3.0, 4.0]


def test_empty_velocities_and_accelerations_read_as_zero():
    q, qd, qdd, reason = MotorReferenceReader().read(
        reference(['joint1', 'joint2', 'joint5', 'joint4'], [0.0, -1.5, -3.1, 0.0]))
    assert reason == '' and qd.tolist() == [0.0] * 4 and qdd.tolist() == [0.0] * 4


@pytest.mark.parametrize('msg, expected', [
    (reference(['joint1', 'joint2', 'joint5', 'jointX'], [0] * 4),
     "reference.joint_names[3]: unknown joint 'jointX'"),
    (reference(['joint1', 'joint2', 'joint5', 'joint1'], [0] * 4),
     "reference.joint_names[3]: duplicate joint 'joint1'"),
    (reference(['joint1', 'joint2', 'joint5'], [0] * 3),
     'reference.joint_names: missing motor joint(s) joint4'),
    (reference(['joint1', 'joint2', 'joint5', 'joint4'], [0] * 4, points=2),
     'reference.points: 2 points (expected exactly one)'),
    (reference(['joint1', 'joint2', 'joint5', 'joint4'], [0] * 4, points=0),
     'reference.points: 0 points (expected exactly one)'),
    (reference(['joint1', 'joint2', 'joint5', 'joint4'], [0] * 3),
     'reference.points[0].positions: 3 values for 4 joint_names'),
    (reference(['joint1', 'joint2', 'joint5', 'joint4'], [0] * 4, [0] * 5),
     'reference.points[0].velocities: 5 values for 4 joint_names'),
    (reference(['joint4', 'joint2', 'joint5', 'joint1'], [0, 0, 0, 0], [],
               [0, 0, math.inf, 0]),
     'reference.points[0].accelerations[2] (joint5): not finite (inf)'),
    (reference(['joint1', 'joint2', 'joint5', 'joint4'], [math.nan, 0, 0, 0]),
     'reference.points[0].positions[0] (joint1): not finite (nan)'),
])
def test_malformed_reference_named(msg, expected):
    q, qd, qdd, reason = MotorReferenceReader().read(msg)
    assert q is None and qd is None and qdd is None
    assert reason.startswith(expected), reason


def good_request():
    req = SolveIK.Request()
    req.pose_stamped.header.frame_id = 'base_link'
    req.pose_stamped.pose.position.x = 0.4
    req.pose_stamped.pose.orientation.w = 1.0
    return req


def test_validator_accepts_a_good_request_and_partial_seed():
    req = good_request()
    assert validate_solve_ik_request(req) == ''
    req.seed = JointState(name=['joint4', 'joint6'], position=[1.0, 0.3])
    req.timeout = Duration(sec=0, nanosec=999_999_999)
    assert validate_solve_ik_request(req) == ''


def test_validator_checks_orientation_only_when_used():
    req = good_request()
    req.pose_stamped.pose.orientation.w = 0.0
    assert 'quaternion norm 0' in validate_solve_ik_request(req)
    req.position_only = True
    assert validate_solve_ik_request(req) == ''
    req.pose_stamped.pose.orientation.x = math.nan     # ignored too
    assert validate_solve_ik_request(req) == ''
    req.pose_stamped.pose.position.z = math.inf        # the position is not
    assert validate_solve_ik_request(req) == 'pose_stamped.pose.position.z: not finite (inf)'


def test_near_unit_quaternion_gives_an_exact_rotation():
    """Within the validator's 1e-6 norm tolerance pose_to_matrix normalises the quaternion."""
    from parabot_control.conversions import pose_to_matrix
    req = good_request()
    o = req.pose_stamped.pose.orientation
    o.x, o.y, o.z, o.w = np.array([0.1, 0.2, 0.3, 0.927362]) * (1 + 9e-7) / np.linalg.norm(
        [0.1, 0.2, 0.3, 0.927362])
    assert validate_solve_ik_request(req) == ''
    R = pose_to_matrix(req.pose_stamped.pose)[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
