"""
A given trajectory as a plan (parabot_model.follow): points -> SampledPlan, limits, tolerances.

Expected values are the points themselves (a plan through them reproduces what was given),
the limits of the config, and hand-computed tolerance verdicts.
"""

import numpy as np
from parabot_model import load_robot
from parabot_model import trajectory as tj
from parabot_model.follow import check_plan_limits, plan_from_points, START_TOLERANCE_RAD, \
    tolerance_violation
from parabot_model.trajectory import MotionState

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
LIM = tj.KinematicLimits.from_description(DESC)


def sine_points(duration_s=1.6, n=33, amplitude=0.15):
    """Return points of q = home + A sin^2(pi t / T): at rest at both ends, exact qd, qdd."""
    t = np.linspace(0.0, duration_s, n)
    w = np.pi / duration_s
    shape = np.array([1.0, 0.6, -0.4, 0.8]) * amplitude
    q = HOME + shape * (np.sin(w * t) ** 2)[:, None]
    qd = shape * (w * np.sin(2 * w * t))[:, None]
    qdd = shape * (2 * w * w * np.cos(2 * w * t))[:, None]
    qd[-1] = 0.0
    qdd[-1] = 0.0
    return t, q, qd, qdd


def test_plan_through_points_reproduces_them():
    t, q, qd, qdd = sine_points()
    plan, reason = plan_from_points(t, q, qd, qdd, start=MotionState.at_rest(HOME))
    assert reason == ''
    qs, qds, qdds = plan.sample_arrays(t)
    assert np.abs(qs - q).max() < 1e-12
    assert np.abs(qds - qd).max() < 1e-12
    # the first point is the start state (at rest: the plan's qdd there is the start's, 0)
    assert np.abs(qdds[1:-1] - qdd[1:-1]).max() < 1e-9 and np.abs(qdds[0]).max() == 0.0


def test_positions_only_become_a_c2_spline_at_rest_from_the_start():
    t, q, _, _ = sine_points()
    plan, reason = plan_from_points(t[1:], q[1:], start=MotionState.at_rest(HOME))
    assert reason == ''
    qs, qds, _ = plan.sample_arrays(np.concatenate([[0.0], t[1:]]))
    assert np.abs(qs[1:] - q[1:]).max() < 1e-12       # through every point
    assert np.abs(qs[0] - HOME).max() < 1e-12         # from the start, at t = 0
    assert np.abs(qds[0]).max() < 1e-12 and np.abs(qds[-1]).max() < 1e-12
    # C2: the acceleration is continuous across a knot (left and right limits agree)
    k, h = 10, 1e-7
    left, right = plan.sample_arrays([t[k] - h, t[k] + h])[2]
    assert np.abs(left - right).max() < 1e-4


def test_refusals_name_the_problem():
    t, q, qd, qdd = sine_points()
    far = MotionState.at_rest(HOME + [2 * START_TOLERANCE_RAD, 0.0, 0.0, 0.0])
    message = plan_from_points(t, q, qd, qdd, start=far)[1]
    assert message == (f'trajectory.points[0] is at t = 0 but joint1 = {float(HOME[0])!r} is '
                       f'{2 * START_TOLERANCE_RAD:.4g} rad from the current reference '
                       f'{float(HOME[0]) + 2 * START_TOLERANCE_RAD!r} (at most '
                       f'{START_TOLERANCE_RAD:g}; or start it later)'), message
    moving = qd.copy()
    moving[-1] = 0.1
    assert 'at rest' in plan_from_points(t, q, moving, qdd)[1]
    assert 'strictly increasing' in plan_from_points(t[::-1], q, qd, qdd)[1]
    assert 'at least 2 points' in plan_from_points(t[:1], q[:1])[1]


def test_limits_name_the_joint_the_quantity_and_the_time():
    t, q, qd, qdd = sine_points()
    plan, _ = plan_from_points(t, q, qd, qdd)
    assert check_plan_limits(DESC, plan) == ''
    # the same shape 8 times faster (w = 8 pi / 1.6 s): every peak speed A_j w stays under
    # its limit (joint1 0.15 x 15.7 = 2.36 < 3 rad/s), but the acceleration 2 A_j w^2 at t = 0
    # is over every limit (joint1 74 > 6 rad/s^2): the first sample, the first motor
    fast, _ = plan_from_points(t / 8.0, q, qd * 8.0, qdd * 64.0)
    message = check_plan_limits(DESC, fast)
    assert message == (f'trajectory: joint1 acceleration 74.022 rad/s^2 at t = 0.000 s beyond '
                       f'its limit {LIM.acceleration[0]:g} rad/s^2'), message
    # outside a position limit: named by check_path
    out = q.copy()
    out[:, 1] = np.linspace(HOME[1], DESC.limits['joint2'].upper + 0.1, len(t))
    plan, _ = plan_from_points(t, out)
    assert 'joint2' in check_plan_limits(DESC, plan) and 'outside its limits' in \
        check_plan_limits(DESC, plan)


def test_tolerance_violation_by_hand():
    expected = np.array([0.1, -1.0, -3.0, 0.5])
    measured = expected + np.array([0.0, 0.02, -0.05, 0.001])
    tol = np.array([0.01, 0.03, 0.04, 0.0])       # joint4 unchecked
    j, err = tolerance_violation(expected, measured, tol)
    assert j == 2 and np.allclose(err, [0.0, -0.02, 0.05, -0.001])   # joint5: 0.05 > 0.04
    assert tolerance_violation(expected, measured, [0.01, 0.03, 0.06, 0.0])[0] == -1
    assert tolerance_violation(expected, measured, np.zeros(4))[0] == -1    # nothing checked
