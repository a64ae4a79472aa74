"""
The torque check of a plan against brute force and hand calculations.

References: a brute-force dense evaluation of robot.motor_torques (0.2 ms steps, with
friction) of the same plan; the closed form of the torque under a time scaling checked
against motor_torques of the scaled plan; ruckig's own at_time for the vectorised sampling.
"""

import re

import numpy as np
from parabot_model import load_robot
from parabot_model import torque_check as tc
from parabot_model import trajectory as tj
import pytest

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
LIMITS = tj.KinematicLimits.from_description(DESC)
LO = np.array([DESC.limits[j].lower for j in ROBOT.motor_joints])
HI = np.array([DESC.limits[j].upper for j in ROBOT.motor_joints])
ALLOWED = tc.torque_limits(ROBOT)


def holdable_pose(rng):
    """Return a random pose inside the limits that the motors can hold."""
    while True:
        q = rng.uniform(LO, HI)
        if ROBOT.within_limits(q) and np.all(tc.static_torques(ROBOT, q) < ALLOWED):
            return q


def dense_peaks(plan, dt=2e-4):
    """Return max |tau| per motor from robot.motor_torques every dt (brute force)."""
    # plus the knots, where the torque has kinks (a jerk switch) a fixed grid would cut off
    t = np.unique(np.concatenate((np.arange(0.0, plan.duration_s, dt), [plan.duration_s],
                                  tc.plan_knots(plan))))
    tau = ROBOT.motor_torques(*plan.sample_arrays(t))
    # the Coulomb term's one-sided limits at rest: just after the start, just before the end
    eps = np.array([1e-9, plan.duration_s - 1e-9])
    tau = np.vstack((tau, ROBOT.motor_torques(*plan.sample_arrays(eps))))
    return np.max(np.abs(tau), axis=0)


def random_plans(seed, count):
    rng = np.random.default_rng(seed)
    for i in range(count):
        a, b = holdable_pose(rng), holdable_pose(rng)
        if i % 2:
            yield tj.plan_quintic(a, b, LIMITS, rng.uniform(1.0, 1.6) *
                                  tj.quintic_min_duration(b - a, LIMITS)).plan
        else:
            yield tj.plan_jerk_limited(tj.MotionState.at_rest(a), b,
                                       LIMITS.scaled(rng.uniform(0.6, 1.0))).plan


def test_verdict_agrees_with_a_brute_force_dense_check():
    # a pass is never wrong; a failure is wrong at most within the between-sample allowance
    agree = 0
    for plan in random_plans(5, 30):
        check = tc.check_torques(ROBOT, plan)
        dense = dense_peaks(plan)
        if check.ok:
            assert np.all(dense <= ALLOWED * (1 + 1e-9)), (dense, ALLOWED)
        if np.any(dense > ALLOWED):
            assert not check.ok
        if np.all(dense + check.between_nm < ALLOWED) or np.any(dense > ALLOWED):
            agree += 1
        # the sampled peaks are the dense peaks, less at most the between-sample bound (more
        # by at most 2 Fs where a velocity changes sign: the check takes the worse side)
        assert np.all(check.peaks_nm <= dense + 0.3)
        assert np.all(check.peaks_nm >= dense - check.between_nm - 1e-9)
        assert np.all(check.between_nm < 0.02)       # 5 ms samples: < 0.25 % of the limit
    assert agree >= 28          # the rest lie within the allowance of the limit


def test_message_names_motor_torque_time_and_limit():
    rng = np.random.default_rng(11)
    for _ in range(40):
        a, b = holdable_pose(rng), holdable_pose(rng)
        plan = tj.plan_quintic(a, b, LIMITS).plan
        check = tc.check_torques(ROBOT, plan)
        if not check.ok:
            break
    else:
        pytest.fail('no infeasible quintic among 40 random moves')
    m = re.fullmatch(r'(joint\d) needs (\d+\.\d+) N\.m at t = (\d+\.\d{3}) s, limit '
                     r'(\d+\.\d+) N\.m', check.message)
    assert m, check.message
    joint, torque, t, limit = m.group(1), float(m.group(2)), float(m.group(3)), \
        float(m.group(4))
    i = ROBOT.motor_joints.index(joint)
    assert len(m.group(2).replace('.', '').lstrip('0')) == 3       # 3 significant digits
    assert limit == pytest.approx(DESC.torque_margin * 9.0, rel=1e-3)
    # the torque at that time, from the model directly
    tau = ROBOT.motor_torques(*plan.sample_arrays(check.t_s))
    assert torque == pytest.approx(abs(tau[i]), rel=2e-3, abs=0.2)
    assert abs(check.t_s - t) <= 5e-4
    assert torque > limit


def test_check_times_hold_the_knots_and_are_dense():
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [1.0, 0.3, -0.2, 2.0],
                       'jerk_limited')
    plan = res.plan
    t, is_knot = tc.check_times(plan, 0.005)
    knots = plan.breakpoints()
    assert np.all(np.isin(np.round(knots, 9), np.round(t[is_knot], 9)))
    assert np.max(np.diff(t)) <= 0.005 + 1e-12
    assert t[0] == 0.0 and t[-1] == plan.duration_s
    # every knot interval holds a sample that is not a knot
    for k0, k1 in zip(knots[:-1], knots[1:]):
        if k1 - k0 > 2e-9:
            assert np.any((t > k0) & (t < k1) & ~is_knot)


def test_ruckig_vectorised_sampling_equals_ruckig_at_time():
    rng = np.random.default_rng(2)
    first = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [1.5, 0.5, -0.5, 3.0],
                         'jerk_limited').plan
    moving = first.evaluate(0.4)         # a preemption: moving, accelerating
    for start in (tj.MotionState.at_rest(HOME), moving):
        plan = tj.plan_move(DESC, start, HOME + [-1.0, 0.2, 0.3, -2.0], 'jerk_limited').plan
        t = np.concatenate((rng.uniform(0.0, plan.duration_s, 300), plan.breakpoints(),
                            [plan.duration_s, plan.duration_s + 1.0]))
        q, qd, qdd = plan.sample_arrays(t)
        for k, tk in enumerate(t):
            if tk >= plan.duration_s:
                ref = (plan.q_goal, np.zeros(4), np.zeros(4))
            else:
                ref = [np.array(x) for x in plan._trajectory.at_time(tk)]
            np.testing.assert_allclose(q[k], ref[0], atol=1e-11)
            np.testing.assert_allclose(qd[k], ref[1], atol=1e-10)
            np.testing.assert_allclose(qdd[k], ref[2], atol=1e-9)


def test_time_scaling_closed_form_equals_the_scaled_plans_torque():
    rng = np.random.default_rng(3)
    for _ in range(5):
        a, b = holdable_pose(rng), holdable_pose(rng)
        plan = tj.plan_quintic(a, b, LIMITS).plan
        t = np.linspace(0.0, plan.duration_s, 101)[1:-1]      # moving samples: sign(qd) fixed
        ca, cb, cc, _ = tc.scaled_torque_coefficients(ROBOT, *plan.sample_arrays(t))
        for lam in (0.7, 1.0, 1.9, 4.0):
            slow = tj.QuinticPlan(a, b, plan.duration_s * lam)
            direct = ROBOT.motor_torques(*slow.sample_arrays(t * lam))
            np.testing.assert_allclose(ca / lam ** 2 + cb / lam + cc, direct, atol=1e-10)


def test_shortest_time_scale_is_the_boundary():
    # slower than lambda every sample fits; a little faster one does not
    rng = np.random.default_rng(4)
    found = 0
    while found < 5:
        a, b = holdable_pose(rng), holdable_pose(rng)
        plan = tj.plan_quintic(a, b, LIMITS).plan
        t, _ = tc.check_times(plan)
        q, qd, qdd = plan.sample_arrays(t)
        lam = tc.shortest_time_scale(ROBOT, q, qd, qdd, ALLOWED)
        if not 1.0 < lam < 20.0:
            continue
        found += 1
        for factor, fits in ((1.0 + 1e-9, True), (1.5, True), (4.0, True),
                             (1.0 - 1e-4, False)):
            slow = tj.QuinticPlan(a, b, plan.duration_s * lam * factor)
            tau = ROBOT.motor_torques(*slow.sample_arrays(t * lam * factor))
            ends = (t == 0.0) | (t == t[-1])         # at rest: Coulomb either way
            tau = np.where(ends[:, None], np.abs(tau) + 0.15, np.abs(tau))
            assert np.all(tau <= ALLOWED * (1 + 1e-9)) == fits, (factor, lam)


def test_static_check_names_motor_and_torque():
    # a pose the motors cannot hold: the upper arm tilted far forward (joint2 carries it)
    q = np.array([0.0, -0.35, -2.2, 0.0])
    assert ROBOT.within_limits(q)
    msg = tc.check_static(ROBOT, np.array([HOME, q]), ALLOWED)
    m = re.fullmatch(r'joint2 cannot hold the arm at the target: static torque (\d+\.\d+) N\.m '
                     r'\(gravity and payload (\d+\.\d+) \+ Coulomb friction 0\.150\), limit '
                     r'8\.10 N\.m', msg)
    assert m, msg
    g = ROBOT.motor_torques(q, np.zeros(4), np.zeros(4), include_friction=False)
    assert float(m.group(2)) == pytest.approx(abs(g[1]), rel=2e-3)
    assert tc.check_static(ROBOT, np.array([HOME]), ALLOWED) == ''


def test_torque_limits_and_bad_margin():
    np.testing.assert_allclose(tc.torque_limits(ROBOT), 9.0 * DESC.torque_margin)
    np.testing.assert_allclose(tc.torque_limits(ROBOT, 0.5), 4.5)
    for bad in (0.0, 1.5, float('nan')):
        with pytest.raises(ValueError, match='torque_margin'):
            tc.torque_limits(ROBOT, bad)


def test_fmt3_keeps_three_significant_digits():
    assert [tc.fmt3(x) for x in (13.0, 8.1, 0.42, 9.4567, 123.4)] == \
        ['13.0', '8.10', '0.420', '9.46', '123']


def test_torque_margin_is_read_from_the_config_and_range_checked():
    from parabot_model.description import ConfigError, default_config_path, load_yaml, \
        parse_description
    raw = load_yaml(default_config_path().read_text())
    assert raw['torque_margin'] == DESC.torque_margin == 0.9
    for bad, needle in ((1.5, 'torque_margin: 1.5 outside the range (0, 1]'),
                        (0.0, 'torque_margin: must be > 0, got 0.0'),
                        ('a lot', "torque_margin: expected a number, got 'a lot'")):
        raw['torque_margin'] = bad
        with pytest.raises(ConfigError, match=re.escape(needle)):
            parse_description(raw)
    raw['torque_margin'] = 0.5
    assert parse_description(raw).torque_margin == 0.5
