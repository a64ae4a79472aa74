"""
Trajectory profiles: checks from hand calculation, finite differences and time scaling.

Expected values are computed here by hand (the quintic's boundary values and peaks, the
shortest duration of a one-joint move), or come from properties any correct planner has
(derivatives consistent with positions, limits respected on dense sampling, a move at speed
scale s takes 1/s as long, continuity across a preemption), not from our own code's output.
"""

import math

from hypothesis import given, settings, strategies as st
import numpy as np
from parabot_model import load_robot
from parabot_model import trajectory as tj
import pytest

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
LIMITS = tj.KinematicLimits.from_description(DESC)
LO = np.array([DESC.limits[j].lower for j in ROBOT.motor_joints])
HI = np.array([DESC.limits[j].upper for j in ROBOT.motor_joints])
V = np.array([DESC.limits[j].velocity for j in ROBOT.motor_joints])
A = np.array([DESC.limits[j].acceleration for j in ROBOT.motor_joints])
J = np.array([DESC.limits[j].jerk for j in ROBOT.motor_joints])
TOL = 1e-9


def valid_targets():
    """Motor targets inside the joint limits and the parallelogram range."""
    pmin, pmax = DESC.parallelogram_range

    def build(u):
        q = LO + (HI - LO) * np.array(u[:4])
        # place joint5 so that psi = joint2 - joint5 lies in the range and joint5 in its limits
        lo5 = max(LO[2], q[1] - pmax)
        hi5 = min(HI[2], q[1] - pmin)
        q[2] = lo5 + (hi5 - lo5) * u[4] if hi5 >= lo5 else np.nan
        return q
    u = st.floats(0.0, 1.0)
    return st.tuples(u, u, u, u, u).map(build).filter(lambda q: np.all(np.isfinite(q)))


def finite_difference_check(smp, dt):
    """Check that qd and qdd agree with central differences of q and qd."""
    fd_v = (smp.q[2:] - smp.q[:-2]) / (2 * dt)
    fd_a = (smp.qd[2:] - smp.qd[:-2]) / (2 * dt)
    assert np.max(np.abs(fd_v - smp.qd[1:-1])) < 1e-3
    assert np.max(np.abs(fd_a - smp.qdd[1:-1])) < 0.1


# --- quintic: thesis eq. 4.45 -------------------------------------------------------------

def test_quintic_boundary_conditions_by_hand():
    r, rd, rdd, _ = tj.quintic_profile(np.array([0.0, 1.0]))
    assert r.tolist() == [0.0, 1.0]      # 10 - 15 + 6 = 1
    assert rd.tolist() == [0.0, 0.0]     # 30 - 60 + 30 = 0
    assert rdd.tolist() == [0.0, 0.0]    # 60 - 180 + 120 = 0
    r_half, rd_half, rdd_half, _ = tj.quintic_profile(0.5)
    assert r_half == pytest.approx(10 / 8 - 15 / 16 + 6 / 32)   # = 1/2 (symmetry)
    assert r_half == pytest.approx(0.5)
    assert rd_half == pytest.approx(15 / 8)                     # eq. 4.46 at s = 1/2
    assert rdd_half == pytest.approx(0.0, abs=1e-12)


def test_quintic_derivatives_match_finite_differences():
    h = 1e-6
    s = np.linspace(0.05, 0.95, 19)
    r0, rd, rdd, rddd = tj.quintic_profile(s)
    rp, rdp, rddp, _ = tj.quintic_profile(s + h)
    rm, rdm, rddm, _ = tj.quintic_profile(s - h)
    np.testing.assert_allclose((rp - rm) / (2 * h), rd, atol=1e-6)
    np.testing.assert_allclose((rdp - rdm) / (2 * h), rdd, atol=1e-5)
    np.testing.assert_allclose((rddp - rddm) / (2 * h), rddd, atol=1e-4)


def test_quintic_peaks_are_eqs_4_46_and_4_47():
    s = np.linspace(0.0, 1.0, 2_000_001)
    _, rd, rdd, rddd = tj.quintic_profile(s)
    assert rd.max() == pytest.approx(1.875, rel=1e-9)                       # 15/8
    assert np.abs(rdd).max() == pytest.approx(10.0 / math.sqrt(3.0), rel=1e-9)
    assert s[np.argmax(rdd)] == pytest.approx((3 - math.sqrt(3)) / 6, abs=1e-6)
    assert np.abs(rddd).max() == pytest.approx(60.0)                        # at the ends
    assert rd.min() >= 0.0                                                  # monotone


def test_quintic_shortest_duration_one_joint_by_hand():
    # joint2 (v = 2 rad/s, a = 5 rad/s^2) moves 1 rad: velocity needs 15/8 / 2 = 0.9375 s,
    # acceleration needs sqrt(10 / (sqrt(3) * 5)) = 1.07457 s -> acceleration-bound.
    goal = HOME + [0.0, 1.0, 0.0, 0.0]
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), goal, 'quintic')
    assert res.success, res.message
    expected = math.sqrt(10.0 / (math.sqrt(3.0) * 5.0))
    assert res.plan.duration_s == pytest.approx(expected, rel=1e-12)
    smp = tj.sample(res.plan, 10_000)
    assert np.abs(smp.qdd[:, 1]).max() == pytest.approx(5.0, rel=1e-4)   # touches a_max
    assert np.abs(smp.qd[:, 1]).max() <= 2.0
    # and a velocity-bound case: joint1 (v = 3, a = 6) moves 2.5 rad: 15/8 * 2.5 / 3 = 1.5625 s
    # vs sqrt(10 * 2.5 / (sqrt(3) * 6)) = 1.551 s
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [2.5, 0, 0, 0], 'quintic')
    assert res.plan.duration_s == pytest.approx(1.5625, rel=1e-12)


def test_quintic_plan_boundary_states_and_synchronization():
    goal = HOME + [0.8, 0.4, -0.3, -2.0]
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), goal, 'quintic')
    plan = res.plan
    start, end = plan.evaluate(0.0), plan.evaluate(plan.duration_s)
    np.testing.assert_array_equal(start.q, HOME)
    np.testing.assert_array_equal(end.q, goal)
    for st_ in (start, end):
        assert np.all(st_.qd == 0.0) and np.all(st_.qdd == 0.0)
    # position continuity at the ends: approaching T the state tends to the goal
    near = plan.evaluate(plan.duration_s - 1e-6)
    assert np.max(np.abs(near.q - goal)) < 1e-12
    # time-synchronized: every joint is the same fraction of its way at any time
    mid = plan.evaluate(0.3 * plan.duration_s)
    frac = (mid.q - HOME) / (goal - HOME)
    np.testing.assert_allclose(frac, frac[0], rtol=1e-12)
    smp = tj.sample(plan, 1000)
    finite_difference_check(smp, 1e-3)


def test_quintic_given_duration_and_rejection_names_joint():
    s0 = tj.MotionState.at_rest(HOME)
    # joint2 (v = 2, a = 5) moves 1 rad in T = 1 s: peak velocity 15/8 = 1.875 rad/s is fine,
    # peak acceleration 10/sqrt(3) = 5.7735 rad/s^2 > 5: refused, shortest 1.07457 s
    goal = HOME + [0.0, 1.0, 0.0, 0.0]
    ok = tj.plan_move(DESC, s0, goal, 'quintic', duration_s=2.0)
    assert ok.success and ok.plan.duration_s == 2.0
    bad = tj.plan_move(DESC, s0, goal, 'quintic', duration_s=1.0)
    assert not bad.success and bad.reason == tj.REASON_DURATION
    assert 'joint2' in bad.message and 'acceleration' in bad.message
    assert '5.7735' in bad.message and '1.07457' in bad.message
    # joint4 (v = 4, a = 10) moves 3 rad in 1.35 s: acceleration 10/sqrt3 * 3 / 1.35^2 = 9.50
    # is fine, velocity 15/8 * 3 / 1.35 = 4.16667 rad/s is not; shortest 15/8 * 3 / 4 = 1.40625
    goal = HOME + [0.0, 0.0, 0.0, 3.0]
    bad = tj.plan_move(DESC, s0, goal, 'quintic', duration_s=1.35)
    assert not bad.success and 'joint4' in bad.message and 'rad/s >' in bad.message
    assert '4.16667' in bad.message and '1.40625' in bad.message


def test_speed_scale_is_a_time_scale():
    goal = HOME + [1.0, 0.5, -0.4, 2.0]
    s0 = tj.MotionState.at_rest(HOME)
    for profile in tj.PROFILES:
        full = tj.plan_move(DESC, s0, goal, profile, speed_scale=1.0).plan.duration_s
        half = tj.plan_move(DESC, s0, goal, profile, speed_scale=0.5).plan.duration_s
        assert half == pytest.approx(2.0 * full, rel=1e-6), profile


# --- jerk-limited (ruckig) ----------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(start=valid_targets(), goal=valid_targets(), scale=st.floats(0.2, 1.0))
def test_ruckig_output_within_limits_and_synchronized(start, goal, scale):
    res = tj.plan_move(DESC, tj.MotionState.at_rest(start), goal, 'jerk_limited', scale)
    if not res.success:
        # only the path check may refuse a move between two valid rest states
        assert res.reason == tj.REASON_PARALLELOGRAM, res.message
        return
    plan = res.plan
    dt = 5e-4
    smp = tj.sample(plan, 1.0 / dt)
    v, a, j = V * scale, A * scale ** 2, J * scale ** 3
    assert np.all(np.abs(smp.qd) <= v * (1 + TOL) + TOL)
    assert np.all(np.abs(smp.qdd) <= a * (1 + TOL) + TOL)
    jerk = np.diff(smp.qdd, axis=0) / np.diff(smp.t)[:, None]
    assert np.all(np.abs(jerk) <= j * (1 + 1e-6) + 1e-6)
    assert np.all(smp.q >= LO - 1e-9) and np.all(smp.q <= HI + 1e-9)
    np.testing.assert_allclose(smp.q[0], start, atol=1e-12)
    np.testing.assert_array_equal(smp.q[-1], goal)
    # synchronized: every joint that moves is still moving in the last 10 % of the move
    tail = smp.t >= 0.9 * plan.duration_s
    for i in range(4):
        if abs(goal[i] - start[i]) > 1e-6:
            assert np.abs(smp.qd[tail, i]).max() > 0.0, f'joint {i} finished early'
    if plan.duration_s > 0.05:
        finite_difference_check(smp, dt)


def test_ruckig_rest_to_rest_duration_one_joint_by_hand():
    # joint2 moves 1 rad with v = 2, a = 5, j = 30: reaching a_max takes a/j = 1/6 s, the
    # velocity peak then is a^2/j + a*t_c; the velocity limit 2 is reached for
    # t_c = (v - a^2/j)/a = (2 - 5/6)/5 = 0.2333 s; distance to reach v and brake back:
    # v * (a/j + t_c + a/j) = 2 * (1/6 + 0.2333 + 1/6) = 1.1333 > 1 rad, so no cruise:
    # acceleration phase to v_p with jerk phases 1/6 s: D = v_p (v_p / a + a / j) ->
    # v_p^2 / 5 + v_p / 6 - 1 = 0 -> v_p = 1.8591; T = 2 (v_p / a + a / j) = 1.0770 s.
    vp = (-1 / 6 + math.sqrt(1 / 36 + 4 / 5)) / (2 / 5)
    expected = 2.0 * (vp / 5.0 + 5.0 / 30.0)
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [0, 1.0, 0, 0],
                       'jerk_limited')
    assert res.plan.duration_s == pytest.approx(expected, rel=1e-9)
    smp = tj.sample(res.plan, 10_000)
    assert np.abs(smp.qd[:, 1]).max() == pytest.approx(vp, rel=1e-6)


def test_preemption_is_continuous_in_position_velocity_acceleration():
    first = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [1.5, 0.5, -0.5, 3.0],
                         'jerk_limited').plan
    t_p = 0.45 * first.duration_s
    state = first.evaluate(t_p)
    assert not state.is_at_rest()
    new_goal = HOME + [-1.0, -0.3, 0.2, -1.0]      # the other way: the move must turn back
    for profile in tj.PROFILES:
        res = tj.plan_move(DESC, state, new_goal, profile)
        assert res.success, res.message
        second = res.plan
        assert second.profile == 'jerk_limited'
        if profile == 'quintic':
            assert 'jerk-limited' in res.message
        s0 = second.evaluate(0.0)
        np.testing.assert_allclose(s0.q, state.q, atol=1e-12)
        np.testing.assert_allclose(s0.qd, state.qd, atol=1e-12)
        np.testing.assert_allclose(s0.qdd, state.qdd, atol=1e-12)
        # the stitched stream at 1 kHz: steps bounded by v_max dt and a_max dt
        dt = 1e-3
        t1 = np.arange(0.0, t_p, dt)
        q1, qd1, _ = first.sample_arrays(t1)
        smp2 = tj.sample(second, 1.0 / dt)
        q = np.vstack([q1, smp2.q])
        qd = np.vstack([qd1, smp2.qd])
        # the first sample of the second plan is at t_p, the last of the first at <= t_p
        assert np.all(np.abs(np.diff(q, axis=0)) <= V * dt * (1 + 1e-9))
        assert np.all(np.abs(np.diff(qd, axis=0)) <= A * dt * (1 + 1e-9))
        np.testing.assert_array_equal(smp2.q[-1], new_goal)
        assert np.all(smp2.qd[-1] == 0.0)


def test_stop_plan_comes_to_rest_continuously():
    first = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [1.5, 0.5, -0.5, 3.0],
                         'jerk_limited').plan
    state = first.evaluate(0.4 * first.duration_s)
    res = tj.stop_plan(state, LIMITS)
    assert res.success
    s0 = res.plan.evaluate(0.0)
    np.testing.assert_allclose(s0.qd, state.qd, atol=1e-12)
    smp = tj.sample(res.plan, 1000)
    assert np.all(smp.qd[-1] == 0.0)
    assert np.all(np.abs(smp.qdd) <= A * (1 + TOL) + TOL)
    # braking never reverses: the velocity keeps its sign
    assert np.all(smp.qd * np.sign(state.qd) >= -1e-9)


# --- validation and bad input ---------------------------------------------------------------

def test_bad_targets_name_joint_and_value():
    s0 = tj.MotionState.at_rest(HOME)
    res = tj.plan_move(DESC, s0, HOME + [0.0, 0.0, 0.0, np.nan], 'quintic')
    assert not res.success and res.reason == tj.REASON_INVALID_INPUT
    assert 'joint4' in res.message and 'nan' in res.message
    res = tj.plan_move(DESC, s0, [3.5, HOME[1], HOME[2], 0.0], 'jerk_limited')
    assert res.reason == tj.REASON_JOINT_LIMITS and 'joint1 = 3.5' in res.message
    # joint2 and joint5 each inside their limits, psi = -0.4 - (-3.4) = 3.0 > 160 deg
    res = tj.plan_move(DESC, s0, [0.0, -0.4, -3.4, 0.0], 'quintic')
    assert res.reason == tj.REASON_PARALLELOGRAM
    assert 'joint2 - joint5' in res.message and '3.0' in res.message
    with pytest.raises(ValueError):
        tj.plan_move(DESC, s0, [0.0, 1.0], 'quintic')   # a wrong shape is a programmer error


def test_bad_profile_speed_scale_duration():
    s0 = tj.MotionState.at_rest(HOME)
    goal = HOME + [0.1, 0, 0, 0]
    res = tj.plan_move(DESC, s0, goal, 'trapezoid')
    assert res.reason == tj.REASON_UNKNOWN_PROFILE and "'trapezoid'" in res.message
    for bad in (0.0, -0.5, 1.5, float('nan'), float('inf')):
        res = tj.plan_move(DESC, s0, goal, 'quintic', speed_scale=bad)
        assert not res.success and 'speed_scale' in res.message and repr(bad) in res.message
    res = tj.plan_move(DESC, s0, goal, 'quintic', duration_s=-1.0)
    assert not res.success and 'duration' in res.message
    res = tj.plan_move(DESC, s0, goal, 'jerk_limited', duration_s=0.05)
    assert res.reason == tj.REASON_DURATION


def test_ruckig_errors_come_back_as_data():
    bad_limits = tj.KinematicLimits(np.array([-1.0, 1, 1, 1]), np.ones(4), np.ones(4))
    res = tj.plan_jerk_limited(tj.MotionState.at_rest(HOME), HOME + 0.1, bad_limits)
    assert not res.success and res.reason == tj.REASON_PLANNER
    assert 'ruckig' in res.message and 'velocity' in res.message
    nan_state = tj.MotionState(HOME, np.array([0.0, np.nan, 0, 0]), np.zeros(4))
    res = tj.plan_jerk_limited(nan_state, HOME, LIMITS)
    assert res.reason == tj.REASON_INVALID_INPUT and 'start.qd' in res.message


def test_path_leaving_the_parallelogram_range_is_refused():
    # psi = -1.0 - (-3.7) = 2.7 rad (max 2.79) and opening at 4 rad/s: braking at 5 rad/s^2
    # per joint takes each joint ~0.45 rad further, so psi overshoots to about 3.6 rad.
    start = tj.MotionState(np.array([0.0, -1.0, -3.7, 0.0]), np.array([0.0, 2.0, -2.0, 0.0]),
                           np.zeros(4))
    res = tj.plan_move(DESC, start, start.q, 'jerk_limited')
    assert not res.success and res.reason == tj.REASON_PARALLELOGRAM
    assert 'path' in res.message and 'joint2 - joint5' in res.message


def test_sample_grid_and_end():
    res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), HOME + [0.3, 0, 0, 0], 'quintic')
    smp = tj.sample(res.plan, 250)
    assert smp.t[0] == 0.0 and smp.t[-1] == res.plan.duration_s
    np.testing.assert_allclose(np.diff(smp.t)[:-1], 1 / 250, rtol=1e-9)
    assert np.diff(smp.t)[-1] <= 1 / 250 + 1e-12
    assert smp.q.shape == (smp.t.size, 4)
    hold = tj.HoldPlan(HOME)
    st_ = tj.evaluate(hold, 12.0)
    np.testing.assert_array_equal(st_.q, HOME)
    assert st_.is_at_rest()
    with pytest.raises(ValueError):
        tj.sample(res.plan, 0.0)


# --- bounded work (issue 16.3) ----------------------------------------------------------------

def _random_moving_plans(n, seed):
    """
    Return Ruckig plans and stop plans from random moving states.

    Ruckig plans from random moving states (some above the scaled limits: a braking
    pre-phase) and stop plans (each joint on its own).
    """
    rng = np.random.default_rng(seed)
    plans = []
    for k in range(n):
        st_ = tj.MotionState(HOME + rng.uniform(-0.3, 0.3, 4), rng.uniform(-1.5, 1.5, 4),
                             rng.uniform(-4.0, 4.0, 4))
        if k % 2:
            res = tj.plan_jerk_limited(st_, HOME + rng.uniform(-0.5, 0.5, 4),
                                       LIMITS.scaled(rng.uniform(0.2, 1.0)))
        else:
            res = tj.stop_plan(st_, LIMITS)
        if res.success:
            plans.append(res.plan)
    return plans


def test_ruckig_linear_range_is_exact_against_dense_sampling():
    """
    Check that the exact range of a Ruckig plan matches a dense sampling of it.

    The exact range (piecewise cubic between the phase switches) brackets a dense sampling
    (20 001 samples) of ruckig's own at_time and is attained to the sampling error
    (|y'| <= |w| . v_max, so a sample lies within that x half a step of the extremum).
    """
    for plan in _random_moving_plans(60, 11):
        t = np.linspace(0.0, plan.duration_s, 20_001)
        q = plan.sample_arrays(t)[0]
        for w in (np.eye(4)[1], tj.PSI_WEIGHTS, np.array([1.0, 0.3, -2.0, 0.5])):
            lo, hi, t_lo, t_hi = plan.linear_range(w)
            y = q @ w
            tol = 1e-9 * max(1.0, np.abs(y).max())
            assert lo <= y.min() + tol and hi >= y.max() - tol
            slack = np.abs(w) @ (2 * V) * (t[1] - t[0])    # v may exceed v_max before braking
            assert y.min() - lo <= slack + tol and hi - y.max() <= slack + tol
            np.testing.assert_allclose(plan.evaluate(t_lo).q @ w, lo, atol=tol)
            np.testing.assert_allclose(plan.evaluate(t_hi).q @ w, hi, atol=tol)


def test_path_check_of_an_hour_long_move_costs_no_memory():
    """
    Check that the memory of the path check of an hour-long move does not grow with its duration.

    On main the check sampled the plan at 1 kHz: 3.6 M samples for a 3600 s move (and a
    MemoryError for duration.sec = 2**31 - 1). Now its memory does not grow with the
    duration (tracemalloc peak below 1 MB for either profile).
    """
    import tracemalloc
    goal = HOME + [0.5, 0.3, -0.2, 1.0]
    for profile in tj.PROFILES:
        res = tj.plan_move(DESC, tj.MotionState.at_rest(HOME), goal, profile,
                           duration_s=3600.0)
        assert res.success and res.plan.duration_s == 3600.0, res.message
        tracemalloc.start()
        try:
            assert tj.check_path(DESC, res.plan) == ('', '')
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 1_000_000, (profile, peak)


def test_issue_reproductions_are_refused_with_the_field():
    """duration.sec = 2147483647 and speed_scale = 1e-6 exhausted memory on main."""
    s0 = tj.MotionState.at_rest(HOME)
    goal = HOME + [0.5, 0.3, -0.2, 1.0]
    lowest = tj.min_speed_scale(DESC)
    res = tj.plan_move(DESC, s0, goal, 'jerk_limited', duration_s=2147483647.0,
                       lowest_speed_scale=lowest)
    assert res.reason == tj.REASON_INVALID_INPUT
    assert 'duration: 2147483647.0 s' in res.message and '3600' in res.message
    res = tj.plan_move(DESC, s0, goal, 'quintic', speed_scale=1e-6, lowest_speed_scale=lowest)
    assert res.reason == tj.REASON_INVALID_INPUT and 'speed_scale: 1e-06' in res.message
    # without the lower bound the planned duration is refused (1/s times the shortest)
    res = tj.plan_move(DESC, s0, goal, 'quintic', speed_scale=1e-6)
    assert res.reason == tj.REASON_TOO_LONG and 'speed_scale' in res.message
    # ruckig's own numerical range (-101, ErrorTrajectoryDuration) comes back as data
    res = tj.plan_jerk_limited(s0, goal, LIMITS, minimum_duration_s=8000.0)
    assert res.reason == tj.REASON_PLANNER and 'ruckig' in res.message


def test_min_speed_scale_from_the_longest_move_by_hand():
    """
    The longest move inside the joint box: every joint over its whole range.

    Quintic by hand: T = max_j max(15/8 R_j / v_j, sqrt(10 R_j / (sqrt(3) a_j))); the lowest scale
    is that (or the jerk-limited duration, if longer) over max_duration_s.
    """
    R = HI - LO
    t_quintic = max(np.max(15.0 / 8.0 * R / V), np.max(np.sqrt(10.0 * R / (math.sqrt(3) * A))))
    longest = tj.longest_move_s(DESC)
    assert longest >= t_quintic * (1 - 1e-12)
    assert tj.min_speed_scale(DESC, 3600.0) == pytest.approx(longest / 3600.0, rel=1e-12)
    # at that scale the longest quintic (corner to corner of the box) takes the whole hour
    res = tj.plan_move(DESC, tj.MotionState.at_rest(LO + 1e-9), HI - 1e-9, 'quintic',
                       speed_scale=tj.min_speed_scale(DESC))
    assert res.success, res.message
    assert res.plan.duration_s == pytest.approx(3600.0, rel=1e-6)


def test_sample_with_max_points_is_bounded_and_keeps_the_end():
    plan = tj.QuinticPlan(HOME, HOME + [0.5, 0, 0, 1.0], 3600.0)
    smp = tj.sample(plan, 50.0, max_points=500)
    assert smp.t.size <= 500 and smp.t[-1] == 3600.0
    np.testing.assert_array_equal(smp.q[-1], plan.q_goal)
    assert tj.sample(plan, 50.0).t.size == 180_001      # unbounded: 50 Hz x 3600 s + 1
    short = tj.QuinticPlan(HOME, HOME + [0.1, 0, 0, 0], 1.0)
    assert tj.sample(short, 50.0, max_points=500).t.size == 51   # short plans unchanged


def test_sampled_plan_reproduces_a_quintic_and_is_checked():
    """A quintic of t is its own quintic Hermite interpolant between any two samples."""
    quintic = tj.QuinticPlan(HOME, HOME + [0.6, 0.2, -0.2, 1.0], 1.2)
    smp = tj.sample(quintic, 10)
    plan = tj.SampledPlan(smp.t, smp.q, smp.qd, smp.qdd)
    t = np.linspace(0.0, 1.2, 1001)
    for a, b in zip(plan.sample_arrays(t), quintic.sample_arrays(t)):
        np.testing.assert_allclose(a, b, atol=1e-9)
    assert tj.check_path(DESC, plan) == ('', '')
    # samples leaving the parallelogram range are refused, naming psi
    bad = tj.QuinticPlan(np.array([0.0, -0.4, -2.9, 0.0]), np.array([0.0, -0.4, -3.4, 0.0]),
                         2.0)
    smp = tj.sample(bad, 10)
    reason, message = tj.check_path(DESC, tj.SampledPlan(smp.t, smp.q, smp.qd, smp.qdd))
    assert reason == tj.REASON_PARALLELOGRAM and 'joint2 - joint5' in message
    with pytest.raises(ValueError):
        tj.SampledPlan(smp.t, smp.q, smp.qd + 1.0, smp.qdd)     # not at rest at the end


def test_sampled_plan_ranges_are_those_of_its_samples():
    """
    A sampled plan's range of w . q (what check_path bounds) is the extreme of its samples.

    The plan is sampled here by hand at its knots and every 1 ms (the check's times) and the
    minimum and maximum of each of the five rows (the four joints and psi) are taken with
    numpy; linear_range and check_path's one pass over the samples give the same values and
    the times where they occur. A quintic through 2 s has its psi extreme inside a knot
    interval, where only the 1 ms grid sees it.
    """
    quintic = tj.QuinticPlan(HOME, HOME + [0.9, 0.5, -0.3, 1.4], 2.0)
    smp = tj.sample(quintic, 7)
    plan = tj.SampledPlan(smp.t, smp.q, smp.qd, smp.qdd)
    t = np.concatenate((plan.t, np.arange(int(2.0 / tj.PATH_CHECK_DT_S) + 1)
                        * tj.PATH_CHECK_DT_S, [2.0]))
    y = plan.sample_arrays(t)[0] @ tj.PATH_WEIGHTS.T
    for row, w in enumerate(tj.PATH_WEIGHTS):
        lo, hi, t_lo, t_hi = tj.linear_range(plan, w)
        assert lo == y[:, row].min() and hi == y[:, row].max()
        assert plan.sample_arrays(t_lo)[0] @ w == lo and plan.sample_arrays(t_hi)[0] @ w == hi
    # a plan through the psi limit: the message names the time of the samples' extreme
    bad = tj.QuinticPlan(np.array([0.0, -0.4, -2.9, 0.0]), np.array([0.0, -0.4, -3.4, 0.0]),
                         2.0)
    smp = tj.sample(bad, 10)
    plan = tj.SampledPlan(smp.t, smp.q, smp.qd, smp.qdd)
    t = np.concatenate((plan.t, np.arange(2001) * tj.PATH_CHECK_DT_S, [2.0]))
    psi = plan.sample_arrays(t)[0] @ tj.PSI_WEIGHTS
    reason, message = tj.check_path(DESC, plan)
    assert reason == tj.REASON_PARALLELOGRAM
    assert f'at t = {t[np.argmax(psi)]:.3f} s' in message or \
        f'at t = {t[np.argmin(psi)]:.3f} s' in message, message
