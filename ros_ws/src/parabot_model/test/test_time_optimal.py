"""
Time-optimal parameterisation: checks against independent references.

Expected values come from a closed-form bang-bang profile (one joint, constant inertia, the
mass matrix from ``robot.mass_matrix``), from brute-force dense torque checks of the final
plan through ``robot.motor_torques`` (not the planner's own path form), from the optimality
condition of TOPP-RA (some constraint active at every gridpoint), and from the ``toppra``
package solving the same discretised problem.
"""

import math
from pathlib import Path

import numpy as np
from parabot_model import load_robot
from parabot_model import time_optimal as to
from parabot_model import trajectory as tj
from parabot_model.description import ConfigError
import pytest
import toppra
import toppra.algorithm
import toppra.constraint as tc

ROBOT = load_robot()
DESC = ROBOT.description
LO = np.array([DESC.limits[j].lower for j in ROBOT.motor_joints])
HI = np.array([DESC.limits[j].upper for j in ROBOT.motor_joints])
V = np.array([DESC.limits[j].velocity for j in ROBOT.motor_joints])
A = np.array([DESC.limits[j].acceleration for j in ROBOT.motor_joints])
J = np.array([DESC.limits[j].jerk for j in ROBOT.motor_joints])
LIMIT = 9.0 * 0.9                     # peak_torque_nm x the default torque_margin
RATE = 500.0                          # design.drives torque_rate_limit_nm_s
FS = 0.15                             # design.drives coulomb_friction_nm
HOME = np.array(ROBOT.home)


def robot_with(tmp_path, old, new):
    text = Path(DESC.source).read_text()
    assert old in text
    path = tmp_path / 'robot.yaml'
    path.write_text(text.replace(old, new))
    return load_robot(path)


@pytest.fixture(scope='module')
def no_viscous(tmp_path_factory):
    return robot_with(tmp_path_factory.mktemp('cfg'), 'viscous_friction_nm_s_rad: 0.05',
                      'viscous_friction_nm_s_rad: 0.0')


def brute_force(robot, plan, rate_hz):
    """Motor torques and their rate (Coulomb step removed) of the plan sampled at rate_hz."""
    smp = tj.sample(plan, rate_hz)
    tau = robot.motor_torques(smp.q, smp.qd, smp.qdd)
    smooth = tau - FS * np.sign(smp.qd)
    rate = np.abs(np.diff(smooth, axis=0)) / np.diff(smp.t)[:, None]
    return smp, tau, rate


def random_moves(n, seed):
    """Return n (start, goal, plan result) inside the limits whose time-optimal plan exists."""
    rng = np.random.default_rng(seed)
    moves = []
    for _ in range(50 * n):
        a, b = rng.uniform(LO, HI), rng.uniform(LO, HI)
        if not (ROBOT.within_limits(a) and ROBOT.within_limits(b)):
            continue
        res = to.parameterize_path(ROBOT, to.straight_path(a, b))
        if res.success:
            moves.append((a, b, res))
        if len(moves) == n:
            return moves
    raise AssertionError('too few feasible random moves')


MOVES = random_moves(8, 11)


def test_path_form_equals_motor_torques_at_any_speed():
    path = to.path_through([HOME, HOME + [0.6, -0.3, 0.2, 1.0], HOME + [1.0, 0.2, -0.3, -0.5]])
    a, b, c, f = to.path_dynamics(ROBOT, path)
    rng = np.random.default_rng(3)
    sd = rng.uniform(0.1, 3.0, path.s.size)
    sdd = rng.uniform(-20.0, 20.0, path.s.size)
    want = ROBOT.motor_torques(path.q, path.dq * sd[:, None],
                               path.dq * sdd[:, None] + path.ddq * (sd * sd)[:, None])
    got = a * sdd[:, None] + b * (sd * sd)[:, None] + c + f * sd[:, None]
    assert np.max(np.abs(got - want)) < 1e-10


def test_path_through_passes_the_points_with_continuous_derivatives():
    pts = np.array([HOME, HOME + [0.6, -0.3, 0.2, 1.0], HOME + [1.0, 0.2, -0.3, -0.5]])
    path = to.path_through(pts)
    for p in pts:
        assert np.min(np.linalg.norm(path.q - p, axis=1)) < 1e-12
    # dq and ddq are the derivatives of q: three-point differences (second order on the
    # uneven grid), errors O(h^2) with h ~ 0.01
    # (the third derivative of a cubic spline jumps at the given points: not across them)
    inner = np.ones(path.s.size - 2, dtype=bool)
    for p in pts:
        k = int(np.argmin(np.linalg.norm(path.q - p, axis=1)))
        inner[max(0, min(k - 1, inner.size - 1))] = False
    for f, df in ((path.q, path.dq), (path.dq, path.ddq)):
        h1, h2 = np.diff(path.s)[:-1, None], np.diff(path.s)[1:, None]
        fd = (-h2 / (h1 * (h1 + h2)) * f[:-2] + (h2 - h1) / (h1 * h2) * f[1:-1]
              + h1 / (h2 * (h1 + h2)) * f[2:])
        assert np.max(np.abs(fd - df[1:-1])[inner]) < 1e-3


def bang_bang(distance, inertia, limit, coulomb, v_max):
    """Duration and phase times of the rest-to-rest time-optimal move of one joint."""
    acc = (limit - coulomb) / inertia      # motor at +limit, friction against
    dec = (limit + coulomb) / inertia      # motor at -limit, friction helps braking
    v_peak = math.sqrt(2.0 * distance * acc * dec / (acc + dec))
    v = min(v_peak, v_max)
    t_acc, t_dec = v / acc, v / dec
    cruise = (distance - v * v / (2.0 * acc) - v * v / (2.0 * dec)) / v
    return t_acc + cruise + t_dec, t_acc, cruise, t_dec


@pytest.mark.parametrize('distance', [0.15, 2.5])
def test_one_joint_constant_inertia_matches_the_closed_form_bang_bang(no_viscous, distance):
    # joint1 (base yaw) alone: its inertia does not depend on joint1, gravity has no moment
    # about its axis; the arm folded (psi small) so the others hold it easily
    q0 = np.array([-1.2, -1.4, -1.4 - 1.6, 0.0])
    q1 = q0 + [distance, 0.0, 0.0, 0.0]
    inertia = float(no_viscous.mass_matrix(q0)[0, 0])
    want, t_acc, cruise, t_dec = bang_bang(distance, inertia, LIMIT, FS, V[0])
    path = to.straight_path(q0, q1, 2001)
    prof = to.topp_ra_profile(no_viscous, path)
    assert prof.success, prof.message
    assert prof.duration_s == pytest.approx(want, rel=1e-3)
    # the smoothed plan: joint1 at +limit, then (cruise) at Coulomb, then at -limit; the
    # centres of the saturated stretches are as far apart as the closed form's
    res = to.parameterize_path(no_viscous, path)
    assert res.success, res.message
    smp, tau, _ = brute_force(no_viscous, res.plan, 5000.0)
    assert np.max(np.abs(tau[:, 1:])) < 0.95 * LIMIT      # the other motors never bind
    up = smp.t[tau[:, 0] >= 0.998 * LIMIT]        # the planner keeps 1e-3 in reserve
    down = smp.t[tau[:, 0] <= -0.998 * LIMIT]
    assert up.size and down.size
    assert np.all(np.diff(up) < 2.1e-4) and np.all(np.diff(down) < 2.1e-4)   # one stretch each
    gap = (down[0] + down[-1]) / 2.0 - (up[0] + up[-1]) / 2.0
    assert gap == pytest.approx(t_acc / 2.0 + cruise + t_dec / 2.0, abs=2e-3)
    # and the smoothing costs exactly what it removes from the saturated stretches
    width = res.plan.duration_s - prof.duration_s
    assert up[-1] - up[0] == pytest.approx(t_acc - width, abs=2e-3)


@pytest.mark.parametrize('k', range(len(MOVES)))
def test_a_limit_is_active_on_every_interval_but_the_switches(no_viscous, k):
    """
    Check TOPP-RA's optimality condition through motor_torques (not the path form).

    On each interval the path acceleration is extremal: a motor at its torque limit at one end
    of the interval, or a joint at its velocity limit, except where the profile switches from
    the largest acceleration to following the boundary of the controllable sets (one isolated
    interval per switch). Without viscous friction the bare problem is solved exactly (with
    it, its linear bound is conservative away from the velocity bound).
    """
    a, b, _ = MOVES[k]
    path = to.straight_path(a, b)
    prof = to.topp_ra_profile(no_viscous, path)
    assert prof.success, prof.message
    sd, u = prof.sd, prof.sdd
    ratio = np.zeros(u.size)
    for end in (slice(0, -1), slice(1, None)):       # torques at both ends with the same u
        q, dq, ddq, v = path.q[end], path.dq[end], path.ddq[end], sd[end]
        # at the ends sd = 0 but the joints are on their way: Coulomb friction acts
        tau = no_viscous.motor_torques(q, dq * np.maximum(v, 1e-12)[:, None],
                                       dq * u[:, None] + ddq * (v * v)[:, None])
        ratio = np.maximum(ratio, np.max(np.abs(tau), axis=1) / LIMIT)
    speed = np.max(np.abs(path.dq) * sd[:, None] / V, axis=1)
    at_speed = np.maximum(speed[:-1], speed[1:]) > 1.0 - 1e-6
    active = (ratio > 1.0 - 1e-6) | at_speed
    assert ratio.max() < 1.0 + 1e-6 and speed.max() < 1.0 + 1e-9
    idle = np.flatnonzero(~active)
    assert idle.size <= 4, idle
    assert np.all(np.diff(idle) > 1), idle                # isolated
    assert np.all(active[idle[idle > 0] - 1]) and np.all(active[idle[idle < u.size - 1] + 1])


@pytest.mark.parametrize('k', range(len(MOVES)))
def test_final_plan_passes_a_brute_force_dense_check(k):
    a, b, res = MOVES[k]
    plan = res.plan
    assert np.allclose(plan.q[0], a, atol=1e-12) and np.allclose(plan.q_goal, b, atol=1e-12)
    assert np.all(np.diff(plan.t) > 0.0)
    for rate_hz in (1000.0, 5000.0):
        smp, tau, rate = brute_force(ROBOT, plan, rate_hz)
        assert np.max(np.abs(tau)) <= LIMIT, rate_hz
        assert np.max(rate) <= RATE, rate_hz
        assert np.all(np.abs(smp.qd) <= V * (1.0 + 1e-9))
    # the verdict of the planner's own check agrees
    check = to.dense_check(ROBOT, plan)
    assert np.all(check.peak_torque_nm <= LIMIT) and np.all(check.peak_rate_nm_s <= RATE)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_toppra_finds_the_same_profile_on_the_same_problem(no_viscous, seed):
    rng = np.random.default_rng(seed)
    while True:
        pts = [HOME + rng.uniform(-0.4, 0.4, 4) * [2.0, 0.5, 0.5, 3.0] for _ in range(3)]
        if all(no_viscous.within_limits(p) for p in pts):
            break
    path = to.path_through(pts, 151)
    ours = to.topp_ra_profile(no_viscous, path)
    assert ours.success, ours.message
    lim = np.full(4, LIMIT)

    def inv_dyn(q, qd, qdd):
        return no_viscous.motor_torques(np.asarray(q, float), np.asarray(qd, float),
                                        np.asarray(qdd, float), include_friction=False)

    spline = toppra.SplineInterpolator(path.s, path.q)
    # the same path derivatives for both (toppra's own spline differs between knots)
    spline.evald = lambda s: path.dq[np.searchsorted(path.s, s)]
    spline.evaldd = lambda s: path.ddq[np.searchsorted(path.s, s)]
    spline.eval = lambda s: path.q[np.searchsorted(path.s, s)]
    cons = [tc.JointVelocityConstraint(np.stack([-V, V], axis=1)),
            tc.JointTorqueConstraint(inv_dyn, np.stack([-lim, lim], axis=1), np.full(4, FS),
                                     discretization_scheme=tc.DiscretizationType.Interpolation)]
    inst = toppra.algorithm.TOPPRA(cons, spline, gridpoints=path.s, solver_wrapper='seidel')
    _, sd, _, _ = inst.compute_parameterization(0.0, 0.0, return_data=True)
    sd = np.asarray(sd)
    theirs = float(np.sum(2.0 * np.diff(path.s) / (sd[:-1] + sd[1:])))
    assert ours.duration_s == pytest.approx(theirs, rel=1e-6)
    assert np.max(np.abs(ours.sd - sd)) < 1e-5 * np.max(sd)


def test_torque_rate_and_kinematic_limits_hold_at_every_sample():
    a, b, _ = MOVES[0]
    res = to.parameterize_path(ROBOT, to.straight_path(a, b), respect_kinematic_limits=True)
    assert res.success, res.message
    smp, tau, rate = brute_force(ROBOT, res.plan, 1000.0)
    assert np.max(np.abs(tau)) <= LIMIT and np.max(rate) <= RATE
    assert np.all(np.abs(smp.qd) <= V * (1 + 1e-9))
    assert np.all(np.abs(smp.qdd) <= A * (1 + 1e-9))
    jerk = np.abs(np.diff(smp.qdd, axis=0)) / np.diff(smp.t)[:, None]
    assert np.all(jerk <= J * (1 + 1e-6))
    # the kinematic limits are a derating: without them the move is faster
    assert MOVES[0][2].plan.duration_s < res.plan.duration_s


def test_speed_scale_stretches_time():
    a, b, res = MOVES[1]
    slow = to.parameterize_path(ROBOT, to.straight_path(a, b), speed_scale=0.5)
    assert slow.success
    assert slow.plan.duration_s == pytest.approx(2.0 * res.plan.duration_s, rel=1e-12)
    _, tau, _ = brute_force(ROBOT, slow.plan, 1000.0)
    assert np.max(np.abs(tau)) <= LIMIT


@pytest.mark.parametrize('sd_start', [0.5, 1.5])
def test_a_path_started_while_moving_starts_at_that_state_and_stays_feasible(sd_start):
    a, b = HOME + [-0.8, 0.1, -0.2, 0.5], HOME + [0.9, -0.2, 0.3, -0.6]
    path = to.straight_path(a, b)
    res = to.parameterize_path(ROBOT, path, sd_start=sd_start)
    assert res.success, res.message
    plan = res.plan
    assert np.allclose(plan.q[0], a, atol=1e-12)
    assert np.allclose(plan.qd[0], path.dq[0] * sd_start, atol=1e-12)
    assert np.allclose(plan.qdd[0], 0.0, atol=1e-9)
    _, tau, rate = brute_force(ROBOT, plan, 5000.0)
    assert np.max(np.abs(tau)) <= LIMIT and np.max(rate) <= RATE
    # a running start is faster than a standing one
    assert plan.duration_s < to.parameterize_path(ROBOT, path).plan.duration_s


@pytest.mark.parametrize('fraction', [0.15, 0.5, 0.8])
def test_preempting_a_move_keeps_the_state_and_the_torque_continuous(fraction):
    a, b = HOME + [-0.8, 0.1, -0.2, 0.5], HOME + [0.9, -0.2, 0.3, -0.6]
    first = to.parameterize_path(ROBOT, to.straight_path(a, b)).plan
    t_p = fraction * first.duration_s
    state = first.evaluate(t_p)
    # a new path from where the arm is, along the same line (the caller's choice here)
    path = to.straight_path(state.q, b)
    u = path.dq[0]
    res = to.parameterize_path(ROBOT, path, sd_start=float(state.qd @ u),
                               sdd_start=float(state.qdd @ u))
    assert res.success, res.message
    second = res.plan
    assert np.allclose(second.q[0], state.q, atol=1e-12)
    assert np.allclose(second.qd[0], state.qd, atol=1e-9)
    assert np.allclose(second.qdd[0], state.qdd, atol=1e-6)
    # the torques of the old plan up to t_p, then of the new one: within the limits, and the
    # rate across the switch within the drive's bound
    old = tj.sample(first, 1000.0)
    keep = old.t < t_p
    new = tj.sample(second, 1000.0)
    q = np.vstack([old.q[keep], new.q])
    qd = np.vstack([old.qd[keep], new.qd])
    qdd = np.vstack([old.qdd[keep], new.qdd])
    t = np.concatenate([old.t[keep], t_p + new.t])
    tau = ROBOT.motor_torques(q, qd, qdd)
    assert np.max(np.abs(tau)) <= LIMIT
    rate = np.abs(np.diff(tau - FS * np.sign(qd), axis=0)) / np.diff(t)[:, None]
    assert np.max(rate) <= RATE


def test_a_start_too_fast_to_stop_is_refused_naming_sd_start():
    a, b = HOME, HOME + [0.05, 0.0, 0.0, 0.0]
    res = to.parameterize_path(ROBOT, to.straight_path(a, b), sd_start=2.9)
    assert not res.success and res.reason == to.REASON_INFEASIBLE
    assert 'sd_start' in res.message


def test_a_moving_start_whose_smoothing_does_not_settle_is_refused_not_raised():
    """
    A start while moving whose torque-rate filter keeps widening gets a reason, not a crash.

    Found by running 450 random moving starts (1 % of them): each round of the planner widened
    the filter and started over, so no round checked a plan, and the refusal message read a
    check that did not exist (UnboundLocalError, an "internal error" in the node).
    """
    a = np.array([-1.244, -0.841, -3.421, 0.502])
    b = np.array([1.029, -1.526, -3.779, 4.518])
    res = to.parameterize_path(ROBOT, to.straight_path(a, b), sd_start=0.5,
                               respect_kinematic_limits=True)
    assert not res.success and res.plan is None and res.reason == to.REASON_INFEASIBLE
    assert 'did not settle' in res.message and 'ds/dt 0.5' in res.message, res.message


def bad(path, **kwargs):
    res = to.parameterize_path(ROBOT, path, **kwargs)
    assert not res.success and res.plan is None
    return res


def test_bad_input_is_refused_naming_the_field():
    good = to.straight_path(HOME, HOME + [0.5, 0.1, -0.1, 0.2], 11)
    q = good.q.copy()
    q[3, 2] = np.nan
    res = bad(to.GeometricPath(good.s, q, good.dq, good.ddq))
    assert res.reason == 'invalid_input' and 'path.q[3, 2] (joint5)' in res.message
    s = good.s.copy()
    s[5] = s[4]
    assert 'path.s: must increase strictly' in bad(to.GeometricPath(s, good.q, good.dq,
                                                                    good.ddq)).message
    assert 'path.s: must start at 0' in bad(to.GeometricPath(good.s + 1.0, good.q, good.dq,
                                                             good.ddq)).message
    assert 'path.dq: expected shape (11, 4)' in bad(to.GeometricPath(good.s, good.q,
                                                                     good.dq[:, :3],
                                                                     good.ddq)).message
    assert 'sd_max: expected shape (11,)' in bad(good, sd_max=np.ones(3)).message
    assert 'sd_max[2]' in bad(good, sd_max=np.array([1.0, 1, np.nan] + [1.0] * 8)).message
    assert 'accel_rows.B' in bad(good, accel_rows=(np.ones((11, 1)), np.ones((11, 2)),
                                                   -np.ones((11, 1)), np.ones((11, 1)))).message
    assert 'torque_margin' in bad(good, torque_margin=0.0).message
    assert 'speed_scale' in bad(good, speed_scale=1.5).message
    assert 'sd_start' in bad(good, sd_start=-1.0).message
    assert 'sdd_start' in bad(good, sdd_start=np.inf).message
    outside = to.straight_path(HOME, HOME + [0.0, 5.0, 0.0, 0.0], 11)
    assert bad(outside).reason == 'joint_limits'


def test_accel_rows_bound_the_path_acceleration():
    a, b = HOME + [-0.8, 0.1, -0.2, 0.5], HOME + [0.9, -0.2, 0.3, -0.6]
    path = to.straight_path(a, b)
    k = path.s.size
    # |sdd| <= 2 rad/s^2 along the path: an independent closed form, 2 sqrt(L / 2) (+ smoothing)
    rows = (np.ones((k, 1)), np.zeros((k, 1)), np.full((k, 1), -2.0), np.full((k, 1), 2.0))
    res = to.parameterize_path(ROBOT, path, accel_rows=rows)
    assert res.success, res.message
    sdd = res.plan.qdd @ path.dq[0]         # unit direction: sdd = q'' . q'
    assert np.max(np.abs(sdd)) <= 2.0 * (1 + 1e-9)           # at the plan's knots
    smp = tj.sample(res.plan, 1000.0)       # between them: the interpolation's rounding
    assert np.max(np.abs(smp.qdd @ path.dq[0])) <= 2.0 * (1 + 1e-5)
    assert res.plan.duration_s >= 2.0 * math.sqrt(path.s[-1] / 2.0)
    assert res.plan.duration_s < 2.0 * math.sqrt(path.s[-1] / 2.0) + 0.02


def test_a_payload_the_motors_cannot_hold_is_refused_naming_motor_and_torque(tmp_path):
    heavy = robot_with(tmp_path, 'shape: point_mass, mass_kg: 1.0', 'shape: point_mass, '
                       'mass_kg: 6.0')
    a, b = HOME, HOME + [0.4, 0.3, 0.1, 0.0]
    res = to.parameterize_path(heavy, to.straight_path(a, b))
    assert not res.success and res.plan is None and res.reason == to.REASON_STATIC_TORQUE
    zero = np.zeros(4)
    static = heavy.motor_torques(a, zero, zero)
    j = int(np.argmax(np.abs(static)))
    assert abs(static[j]) > LIMIT
    assert heavy.motor_joints[j] in res.message
    assert f'{static[j]:.4g} N.m' in res.message and 'limit 8.1 N.m' in res.message


def test_the_torque_rate_limit_is_read_from_the_config_and_checked(tmp_path):
    assert np.all(to.torque_rate_limits(ROBOT) == RATE)
    bad_rate = 'torque_rate_limit_nm_s: -5.0}'
    with pytest.raises(ConfigError, match=r'design\.drives\.joint1\.torque_rate_limit_nm_s'):
        robot_with(tmp_path, 'torque_rate_limit_nm_s: 500.0}', bad_rate).inertial_model
    # without the key: no torque-rate bound, and the move is faster
    free = robot_with(tmp_path, ', torque_rate_limit_nm_s: 500.0}', '}')
    assert np.all(np.isinf(to.torque_rate_limits(free)))
    a, b, res = MOVES[2]
    fast = to.parameterize_path(free, to.straight_path(a, b))
    assert fast.success and fast.plan.duration_s < res.plan.duration_s


def test_a_path_that_does_not_move_is_a_hold():
    res = to.parameterize_path(ROBOT, to.straight_path(HOME, HOME))
    assert res.success
    assert np.all(res.plan.q == HOME) and np.all(res.plan.qd == 0.0)
