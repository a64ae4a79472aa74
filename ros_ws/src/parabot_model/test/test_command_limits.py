"""
The range check of a motor reference and the torque clamp (command_limits.py).

Expected values by hand from config/parabot.yaml's limits (joint2 velocity 2 rad/s, joint1
acceleration 6 rad/s^2, joint1 position +-170 deg, parallelogram 20..160 deg) and the factor
50 of the module, and the issue's reproductions (velocity 1e200, acceleration 1e308).
"""

import math

import numpy as np
from parabot_model import load_robot
from parabot_model.command_limits import REFERENCE_LIMIT_FACTOR, saturate, \
    saturation_message, validate_reference
import pytest

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
Z = np.zeros(4)


def test_the_issue_reproductions_are_refused_naming_field_joint_and_value():
    reason = validate_reference(DESC, HOME, [0.0, 1e200, 0.0, 0.0], Z)
    assert reason == 'qd (joint2) = 1e+200 rad/s: beyond 50 x its velocity limit 2 rad/s'
    reason = validate_reference(DESC, HOME, Z, [0.0, 0.0, 0.0, 1e308])
    assert reason == ('qdd (joint4) = 1e+308 rad/s^2: beyond 50 x its acceleration limit '
                      '10 rad/s^2')


def test_the_boundary_is_50_times_the_limit():
    assert validate_reference(DESC, HOME, [0.0, 100.0, 0.0, 0.0], Z) == ''      # 50 x 2
    assert 'joint2' in validate_reference(DESC, HOME, [0.0, -100.000001, 0.0, 0.0], Z)
    assert validate_reference(DESC, HOME, Z, [-300.0, 0.0, 0.0, 0.0]) == ''     # 50 x 6
    assert 'qdd (joint1)' in validate_reference(DESC, HOME, Z, [300.001, 0.0, 0.0, 0.0])


def test_positions_outside_the_limits_or_the_parallelogram_range_are_refused():
    lim1 = math.radians(170.0)
    assert validate_reference(DESC, HOME + [lim1 - 1e-9, 0, 0, 0], Z, Z) == ''
    assert validate_reference(DESC, HOME + [lim1 + 1e-6, 0, 0, 0], Z, Z).startswith(
        'q: joint1 = ')
    # joint2 = -25 deg and joint5 = -190 deg are inside their windows; psi = 165 deg is not
    q = np.array([0.0, math.radians(-25.0), math.radians(-190.0), 0.0])
    assert 'parallelogram angle' in validate_reference(DESC, q, Z, Z)


@pytest.mark.parametrize('field,index', [(0, 1), (1, 2), (2, 3)])
def test_non_finite_values_are_named_with_the_caller_field_names(field, index):
    vectors = [HOME.copy(), Z.copy(), Z.copy()]
    vectors[field][index] = float('-inf')
    names = ('a.positions', 'a.velocities', 'a.accelerations')
    reason = validate_reference(DESC, *vectors, fields=names)
    joint = ROBOT.motor_joints[index]
    assert reason == f'{names[field]} ({joint}) = -inf: not finite'


def test_a_wrong_shape_is_a_programmer_error():
    with pytest.raises(ValueError, match=r'qd: expected shape \(4,\)'):
        validate_reference(DESC, HOME, [0.0, 0.0, 0.0], Z)


def test_the_factor_covers_every_acceleration_the_drives_can_give():
    """
    Check that 50 x the acceleration limit covers every acceleration the drives can give.

    The reason for 50: at peak torque the drives accelerate each joint by at most
    sum_j |inv(A)_ij| peak_j + |inv(A) g|_i; over the limit box that stays below 50 x the
    configured acceleration limit, so no reference a motor could follow is refused.
    """
    rng = np.random.default_rng(5)
    lo = np.array([DESC.limits[j].lower for j in ROBOT.motor_joints])
    hi = np.array([DESC.limits[j].upper for j in ROBOT.motor_joints])
    q = rng.uniform(lo, hi, size=(20000, 4))
    pmin, pmax = DESC.parallelogram_range
    q = q[(q[:, 1] - q[:, 2] >= pmin) & (q[:, 1] - q[:, 2] <= pmax)]
    A_inv = np.linalg.inv(ROBOT.mass_matrix(q))
    g = ROBOT.bias_torques(q, np.zeros_like(q))
    peak = ROBOT.inertial_model.drive_vector('peak_torque_nm')
    reach = np.abs(A_inv) @ peak + np.abs(np.einsum('nij,nj->ni', A_inv, g))
    ratio = reach.max(axis=0) / np.array([DESC.limits[j].acceleration
                                          for j in ROBOT.motor_joints])
    print(f'\nlargest drive acceleration / configured limit: {np.round(ratio, 1)}')
    assert ratio.max() > 10.0                     # the configured limits are a derating
    assert ratio.max() < REFERENCE_LIMIT_FACTOR


def test_saturate_clips_to_each_peak_and_refuses_non_finite():
    peak = np.array([9.0, 9.0, 5.0, 1.0])
    np.testing.assert_array_equal(saturate(np.array([20.0, -20.0, 4.0, -0.5]), peak),
                                  [9.0, -9.0, 4.0, -0.5])
    assert saturate([20.0, -20.0, 4.0, -3.0], peak.tolist()) == [9.0, -9.0, 4.0, -1.0]
    with pytest.raises(ValueError, match=r'tau\[1\]: non-finite torque nan'):
        saturate(np.array([0.0, float('nan'), 0.0, 0.0]), peak)
    with pytest.raises(ValueError, match=r'tau\[3\]: non-finite torque'):
        saturate([0.0, 0.0, 0.0, float('nan')], peak.tolist())
    batch = saturate(np.array([[1e300, 0.0, 0.0, 0.0], [0.0, 0.0, -7.0, 2.0]]), peak)
    np.testing.assert_array_equal(batch, [[9.0, 0.0, 0.0, 0.0], [0.0, 0.0, -5.0, 1.0]])


def test_saturation_message_names_the_drive_most_over_its_peak():
    peak = [9.0, 9.0, 9.0, 1.0]
    assert saturation_message([9.0, -9.0, 0.0, 1.0], peak) == ''
    assert saturation_message([14.25, 0.0, 0.0, 0.0], peak) == \
        "joint1 torque 14.250 N.m beyond the drive's peak 9.000 N.m"
    assert saturation_message([10.0, 0.0, 0.0, -1.5], peak).startswith('joint4 torque -1.500')
