"""
robot.plan_move: the torque policies against brute force, hand calculations and the Jacobian.

References: a dense evaluation of robot.motor_torques along the returned plan (0.2 ms steps);
a one-joint case with constant inertia (the wrist: A44 = rotor inertia x ratio^2, no gravity)
whose shortest quintic under a torque bound is computed here by bisection on a dense grid;
the static torque of a heavier payload from the Jacobian (virtual work: dtau = -dm g dz/dq).
"""

import math
import re

import numpy as np
from parabot_model import load_robot, motion
from parabot_model import torque_check as tc
from parabot_model import trajectory as tj
from parabot_model.description import default_config_path, load_yaml
import pytest
import yaml

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
LO = np.array([DESC.limits[j].lower for j in ROBOT.motor_joints])
HI = np.array([DESC.limits[j].upper for j in ROBOT.motor_joints])
ALLOWED = tc.torque_limits(ROBOT)
PROFILES = ('quintic', 'jerk_limited')


def holdable_pose(rng):
    while True:
        q = rng.uniform(LO, HI)
        if ROBOT.within_limits(q) and np.all(tc.static_torques(ROBOT, q) < ALLOWED):
            return q


def dense_max(plan, dt=2e-4):
    """Return max |tau| per motor along the plan (brute force; Coulomb either way at rest)."""
    # plus the knots, where the torque has kinks (a jerk switch) a fixed grid would cut off
    t = np.unique(np.concatenate((np.arange(0.0, plan.duration_s, dt), [plan.duration_s],
                                  tc.plan_knots(plan))))
    q, qd, qdd = plan.sample_arrays(t)
    tau = ROBOT.motor_torques(q, qd, qdd)
    rest = np.all(qd == 0.0, axis=1)
    tau_rest = np.abs(ROBOT.motor_torques(q[rest], qd[rest], qdd[rest])) + 0.15
    return np.max(np.vstack((np.abs(tau), tau_rest)), axis=0)


def robot_with(tmp_path, edit):
    raw = load_yaml(default_config_path().read_text())
    edit(raw)
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(raw))
    return load_robot(path)


def infeasible_moves(rng, profile, count):
    found = []
    while len(found) < count:
        a, b = holdable_pose(rng), holdable_pose(rng)
        res = ROBOT.plan_move(a, b, profile, torque_policy='ignore')
        if res.success and not res.torque_check.ok:
            found.append((a, b, res))
    return found


@pytest.mark.parametrize('profile', PROFILES)
def test_slow_down_fits_and_is_near_the_shortest(profile):
    rng = np.random.default_rng(7 if profile == 'quintic' else 8)
    for a, b, fast in infeasible_moves(rng, profile, 4):
        res = ROBOT.plan_move(a, b, profile)
        assert res.success, res.message
        assert res.slowed_by > 1.0
        assert res.plan.duration_s == pytest.approx(fast.plan.duration_s * res.slowed_by)
        assert 'slowed down' in res.message
        dense = dense_max(res.plan)
        assert np.all(dense <= ALLOWED * (1 + 1e-9)), (dense, ALLOWED)
        # near the shortest: the binding motor comes within 1 % of its limit
        assert np.max(dense / ALLOWED) > 0.99
        # sound; conservative by at most 2 Fs where a velocity changes sign (worse side taken)
        assert np.all(res.peak_motor_torques_nm >= dense - res.torque_check.between_nm - 1e-9)
        assert np.all(res.peak_motor_torques_nm <= dense + 0.3)
        assert tj.check_path(DESC, res.plan) == ('', '')
        if profile == 'quintic':
            # shortest: 0.1 % faster is over the limit somewhere
            quicker = tj.QuinticPlan(a, b, res.plan.duration_s * 0.999)
            assert np.any(dense_max(quicker) > ALLOWED)
        else:
            # largest common scale: 2 % larger accelerations and jerks are over the limit
            k = res.limit_scale * 1.02
            lim = tj.KinematicLimits.from_description(DESC)
            lim = tj.KinematicLimits(lim.velocity, lim.acceleration * k, lim.jerk * k)
            quicker = tj.plan_jerk_limited(tj.MotionState.at_rest(a), b, lim).plan
            assert np.any(dense_max(quicker) > ALLOWED)


def test_one_joint_constant_inertia_by_hand(tmp_path):
    # the wrist alone: tau4 = Ia qdd + Fv qd + Fs, Ia = 7.1e-6 * 65.5^2; a 0.4 N.m drive
    def weak_wrist(raw):
        raw['design']['drives']['joint4']['peak_torque_nm'] = 0.4
    robot = robot_with(tmp_path, weak_wrist)
    ia, fv, fs = 7.1e-6 * 65.5 ** 2, 0.05, 0.15
    limit = 0.4 * DESC.torque_margin
    d = 9.0                                 # joint4 from -4.5 to 4.5 rad
    s = np.linspace(0.0, 1.0, 200_001)
    _, rd, rdd, _ = tj.quintic_profile(s)

    def peak(T):
        return np.max(np.abs(ia * d * rdd / T ** 2 + fv * d * rd / T + fs))
    lo, hi = 0.1, 100.0                     # bisection on the duration, by hand
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) > limit else (lo, mid)
    start, goal = HOME + [0.0, 0.0, 0.0, -4.5], HOME + [0.0, 0.0, 0.0, 4.5]
    res = robot.plan_move(start, goal, 'quintic')
    assert res.success, res.message
    assert res.slowed_by > 1.05         # the torque binds, not the kinematic limits
    assert res.plan.duration_s == pytest.approx(hi, rel=1e-3)
    assert res.plan.duration_s >= hi * (1 - 1e-9)          # never shorter than feasible


def test_reject_policy_names_motor_torque_time_and_limit():
    rng = np.random.default_rng(9)
    (a, b, fast), = infeasible_moves(rng, 'jerk_limited', 1)
    res = ROBOT.plan_move(a, b, 'jerk_limited', torque_policy='reject')
    assert not res.success and res.plan is None
    assert res.reason == motion.REASON_TORQUE
    assert re.fullmatch(r'joint\d needs \d+\.\d+ N\.m at t = \d+\.\d{3} s, limit \d\.\d\d N\.m',
                        res.message), res.message
    assert res.message == fast.torque_check.message


def test_ignore_policy_is_todays_plan_with_its_peaks():
    rng = np.random.default_rng(10)
    (a, b, fast), = infeasible_moves(rng, 'quintic', 1)
    today = tj.plan_move(DESC, tj.MotionState.at_rest(a), b, 'quintic').plan
    assert fast.plan.duration_s == today.duration_s and fast.slowed_by == 1.0
    dense = dense_max(today)
    assert np.all(fast.peak_motor_torques_nm <= dense + 0.3)
    assert np.all(fast.peak_motor_torques_nm >= dense - fast.torque_check.between_nm - 1e-9)


def test_fixed_quintic_duration_too_short_for_the_motors():
    rng = np.random.default_rng(12)
    (a, b, fast), = infeasible_moves(rng, 'quintic', 1)
    T = fast.plan.duration_s * 1.01            # within the kinematic limits, not the motors'
    res = ROBOT.plan_move(a, b, 'quintic', duration=T)
    assert not res.success and res.reason == tj.REASON_DURATION
    m = re.search(r'shortest quintic within the torque limits takes (\d+\.\d+) s', res.message)
    assert m and 'too short for the motors: joint' in res.message, res.message
    ok = ROBOT.plan_move(a, b, 'quintic', duration=float(m.group(1)) + 0.01)
    assert ok.success and ok.plan.duration_s == pytest.approx(float(m.group(1)) + 0.01)
    assert np.all(dense_max(ok.plan) <= ALLOWED)


def test_payload_the_motors_cannot_hold_is_refused_naming_the_static_torque(tmp_path):
    def heavy(raw):
        raw['design']['bodies']['body4']['parts'][0]['mass_kg'] = 3.0
    robot = robot_with(tmp_path, heavy)
    target = np.array([0.0, -1.0, -2.6, 0.0])             # upper arm tilted forward
    res = robot.plan_move(HOME, target, 'jerk_limited')
    assert not res.success and res.plan is None and res.reason == motion.REASON_STATIC
    m = re.fullmatch(r'(joint\d) cannot hold the arm at the target: static torque (\d+\.\d+) '
                     r'N\.m \(gravity and payload (\d+\.\d+) \+ Coulomb friction 0\.150\), '
                     r'limit 8\.10 N\.m', res.message)
    assert m, res.message
    i = ROBOT.motor_joints.index(m.group(1))
    # independent: 2 kg more at the tool point adds -dm g dz/dq (virtual work, Jacobian)
    g1 = ROBOT.motor_torques(target, np.zeros(4), np.zeros(4), include_friction=False)
    dz_dq = ROBOT.jacobian(target)[2]
    expected = abs(g1[i] + 2.0 * 9.81 * dz_dq[i])
    assert float(m.group(3)) == pytest.approx(expected, rel=2e-3)
    # the 1 kg arm holds it and moves
    assert ROBOT.plan_move(HOME, target, 'jerk_limited').success


def test_bad_policy_and_inputs_are_refused():
    res = ROBOT.plan_move(HOME, HOME, 'quintic', torque_policy='fast')
    assert not res.success and res.reason == tj.REASON_INVALID_INPUT
    assert "torque_policy: unknown 'fast'" in res.message
    res = ROBOT.plan_move(HOME, HOME + [0, 0, 0, math.nan], 'jerk_limited')
    assert not res.success and res.reason == tj.REASON_INVALID_INPUT
    res = ROBOT.plan_move(HOME, HOME + [0.1, 0, 0, 0], 'trapezoid')
    assert res.reason == tj.REASON_UNKNOWN_PROFILE


def test_preemption_slows_down_continuously():
    rng = np.random.default_rng(13)
    (a, b, _), = infeasible_moves(rng, 'jerk_limited', 1)
    first = ROBOT.plan_move(a, b, 'jerk_limited')
    state = first.plan.evaluate(0.3 * first.plan.duration_s)
    for profile in PROFILES:
        res = ROBOT.plan_move(state, a, profile)
        assert res.success, res.message
        s0 = res.plan.evaluate(0.0)
        np.testing.assert_allclose(s0.q, state.q, atol=1e-9)
        np.testing.assert_allclose(s0.qd, state.qd, atol=1e-9)
        np.testing.assert_allclose(s0.qdd, state.qdd, atol=1e-8)
        assert np.all(dense_max(res.plan) <= ALLOWED * (1 + 1e-9))


def test_time_optimal_fits_beats_jerk_limited_and_is_preempted_continuously():
    rng = np.random.default_rng(14)
    a, b = holdable_pose(rng), holdable_pose(rng)
    res = ROBOT.plan_move(a, b, 'time_optimal')
    assert res.success, res.message
    assert res.plan.profile == 'time_optimal' and res.slowed_by < 1.01
    np.testing.assert_allclose(res.plan.evaluate(res.plan.duration_s).q, b, atol=1e-12)
    assert np.all(dense_max(res.plan) <= ALLOWED * (1 + 1e-9))
    assert res.plan.duration_s < ROBOT.plan_move(a, b, 'jerk_limited').plan.duration_s
    state = res.plan.evaluate(0.5 * res.plan.duration_s)
    assert not state.is_at_rest()
    again = ROBOT.plan_move(state, a, 'time_optimal')
    assert again.success and 'planned jerk-limited' in again.message, again.message
    s0 = again.plan.evaluate(0.0)
    np.testing.assert_allclose(s0.q, state.q, atol=1e-9)
    np.testing.assert_allclose(s0.qd, state.qd, atol=1e-9)
    np.testing.assert_allclose(s0.qdd, state.qdd, atol=1e-8)
    assert np.all(dense_max(again.plan) <= ALLOWED * (1 + 1e-9))
