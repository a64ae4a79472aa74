"""
The torque-checked move planner behind ``robot.plan_move``, pure.

Profiles: ``quintic`` and ``jerk_limited`` (:mod:`trajectory`), ``time_optimal``
(:func:`time_optimal.parameterize_path` of the straight joint-space path from the start to the
target, under the motor torque, torque-rate and velocity limits). A time-optimal goal that
arrives while the arm moves (a preemption) is planned jerk-limited from the current state, as
a quintic one is: position, velocity and acceleration stay continuous (a time-optimal path
started at sd_start would need the current velocity to point along the new straight path,
which a preemption does not give), and the torque check below slows it if needed.

:func:`plan_move` plans a move of the motor joints with the kinematic profiles of
:mod:`trajectory` (and the time-optimal one), then checks the motor torques along the plan
(:func:`torque_check.check_torques`) and applies a ``torque_policy``:

* ``slow_down`` (default): an infeasible plan is re-timed until it fits. A quintic (and a
  sampled plan) by a time scaling: played lambda times slower, its torque at every sample is
  exactly (A qdd + c(qd)) / lambda^2 + Fv qd / lambda + g + Fs sign(qd), so the shortest
  duration that fits is a closed form (the smallest positive root of these quadratics at the
  limits, torque_check.shortest_time_scale), no search; the between-sample bound is then
  subtracted from the limit and the root taken again, and the verdict of the re-timed plan
  confirms it. A jerk-limited plan: the largest common scale k of the acceleration and jerk
  limits (from a moving start: of the acceleration only, the full jerk keeps the velocity
  within its limit, see trajectory.plan_move) whose plan fits, by the Illinois variant of
  regula falsi on the torque utilisation u(k) (the largest peak / limit over the motors), with
  the bracket [0, 1] (u(0): the static torque), a bisection whenever the bracket did not halve
  in two steps; it stops when the kept plan is within SCALE_TOL of its limit or the bracket
  is narrower than SCALE_TOL x k, and after at most MAX_SCALE_ITERATIONS plans in any case
  (typically 3 to 5).
* ``reject``: an infeasible plan fails (REASON_TORQUE) with the check's message, e.g.
  ``joint2 needs 13.0 N.m at t = 0.420 s, limit 8.10 N.m``.
* ``ignore``: the kinematic plan as it is (no static check either); the peaks are still
  reported.

With slow_down and reject, a quintic goal with a fixed duration too short for the motors fails
(REASON_DURATION), and a pose the motors cannot hold (at the target or on the way: the static
torque of gravity and payload + Coulomb friction beyond the limit) fails (REASON_STATIC) naming
the motor and the static torque. The result (:class:`MoveResult`, a trajectory.PlanResult)
carries the plan, the peak motor torques and ``slowed_by`` (slowed duration / kinematic
duration, 1.0 = not slowed).
"""

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from . import time_optimal
from . import torque_check as tc
from . import trajectory as tj

PROFILE_TIME_OPTIMAL = time_optimal.PROFILE_TIME_OPTIMAL
PROFILES = tj.PROFILES + (PROFILE_TIME_OPTIMAL,)
POLICY_SLOW_DOWN = 'slow_down'
POLICY_REJECT = 'reject'
POLICY_IGNORE = 'ignore'
TORQUE_POLICIES = (POLICY_SLOW_DOWN, POLICY_REJECT, POLICY_IGNORE)
REASON_TORQUE = 'torque_limit'        # the plan asks a motor for more than its limit
REASON_STATIC = 'static_torque'       # a motor cannot even hold the arm (payload) at a pose
SCALE_TOL = 5e-3                      # jerk-limited slow-down: utilisation within this of 1
MIN_LIMIT_SCALE = 1e-4                # below this common scale: no plan fits
MAX_SCALE_ITERATIONS = 40
TIME_SCALE_ROUNDS = 5


@dataclass(frozen=True)
class MoveResult(tj.PlanResult):
    """
    A planned (or refused) move with its torques.

    success, reason, message, plan: as trajectory.PlanResult (message: on success a note, e.g.
    how much the move was slowed). peak_motor_torques_nm (4,): max |tau| per motor along the
    plan (None when no plan); limits_nm (4,): peak x margin; slowed_by: slowed duration /
    kinematic duration (1.0 = not slowed); limit_scale: jerk-limited slow-down, the common
    scale of the acceleration and jerk limits (1.0 = as configured); torque_check: the final
    plan's TorqueCheck (or the failing one).
    """

    peak_motor_torques_nm: Optional[np.ndarray] = None
    limits_nm: Optional[np.ndarray] = None
    slowed_by: float = 1.0
    limit_scale: float = 1.0
    torque_check: Optional[tc.TorqueCheck] = None


def validate_torque_policy(policy) -> str:
    """Return '' for a known torque_policy, else the reason naming the value."""
    if policy in TORQUE_POLICIES:
        return ''
    return f'torque_policy: unknown {policy!r} (expected one of {", ".join(TORQUE_POLICIES)})'


def _fail(reason, message, check=None, limits=None) -> MoveResult:
    peaks = None if check is None else check.peaks_nm
    return MoveResult(False, reason, message, None, peaks, limits, 1.0, 1.0, check)


def _as_state(start) -> tj.MotionState:
    if isinstance(start, tj.MotionState):
        return start
    return tj.MotionState.at_rest(start)


def plan_move(robot, start_state, target_q: ArrayLike, profile: str = tj.PROFILE_JERK_LIMITED,
              speed_scale: float = 1.0, duration: Optional[float] = 0.0,
              torque_policy: str = POLICY_SLOW_DOWN, *,
              max_duration_s: float = tj.MAX_DURATION_S, lowest_speed_scale: float = 0.0,
              torque_margin: Optional[float] = None,
              dt_s: float = tc.CHECK_DT_S) -> MoveResult:
    """
    Plan a move from start_state to rest at target_q within the kinematic and torque limits.

    start_state: a trajectory.MotionState (or motor angles, at rest); profile, speed_scale,
    duration (0 or None = shortest), max_duration_s, lowest_speed_scale: as
    trajectory.plan_move; torque_policy: module docstring; torque_margin None = the config's.
    """
    message = validate_torque_policy(torque_policy)
    if message:
        return _fail(tj.REASON_INVALID_INPUT, message)
    start = _as_state(start_state)
    duration_s = None if duration is None or duration == 0.0 else duration
    limits = tc.torque_limits(robot, torque_margin)
    if profile == PROFILE_TIME_OPTIMAL and start.is_at_rest():
        res = _plan_time_optimal(robot, start, target_q, speed_scale, duration_s,
                                 max_duration_s, lowest_speed_scale, torque_margin)
    else:
        kinematic = tj.PROFILE_JERK_LIMITED if profile == PROFILE_TIME_OPTIMAL else profile
        res = tj.plan_move(robot.description, start, target_q, kinematic, speed_scale,
                           duration_s, max_duration_s=max_duration_s,
                           lowest_speed_scale=lowest_speed_scale)
        if res.success and profile == PROFILE_TIME_OPTIMAL:
            res = tj.PlanResult(True, tj.REASON_OK, (
                'time_optimal requested while moving: planned jerk-limited (ruckig) from the '
                'current state so that position, velocity and acceleration stay continuous'),
                res.plan)
    if not res.success:
        return _fail(res.reason, res.message)
    target = np.asarray(target_q, dtype=float)
    plan = res.plan
    t, is_knot = tc.check_times(plan, dt_s)
    q, qd, qdd = plan.sample_arrays(t)     # the last sample is the target
    tau = tc.smooth_torques(robot, q, qd, qdd)
    check = tc.verdict(t, tau, qd, is_knot, limits, robot)
    if check.ok or torque_policy == POLICY_IGNORE:
        return _done(res, plan, check, limits)
    # infeasible: first whether the motors can hold the arm at all on this path (a plan that
    # passed needs no such check: it holds the arm wherever it goes, at rest at the target)
    gravity = tc.gravity_torques(robot, q)
    message = tc.check_static(robot, q, limits, gravity)
    if message:
        return _fail(REASON_STATIC, message, limits=limits)
    if torque_policy == POLICY_REJECT:
        return _fail(REASON_TORQUE, check.message, check, limits)
    fixed_quintic = isinstance(plan, tj.QuinticPlan) and duration_s is not None
    if isinstance(plan, (tj.QuinticPlan, tj.SampledPlan)):
        slow, slow_check = _time_scaled(robot, plan, (t, is_knot, q, qd, qdd, tau, gravity),
                                        limits)
        if fixed_quintic:
            shortest = f' (the shortest quintic within the torque limits takes ' \
                       f'{slow.duration_s:.3f} s)' if slow is not None else ''
            return _fail(tj.REASON_DURATION, f'duration: {plan.duration_s:.6g} s too short for '
                                             f'the motors: {check.message}{shortest}',
                         check, limits)
        scale = 1.0
    else:
        slow, slow_check, scale = _scaled_limits(robot, start, target, speed_scale, duration_s,
                                                 check, limits, dt_s)
    if slow is None:
        return _fail(REASON_TORQUE, f'no slower plan fits the motors: {slow_check.message}',
                     slow_check, limits)
    if slow.duration_s > min(float(max_duration_s), tj.RUCKIG_MAX_DURATION_S):
        return _fail(tj.REASON_TOO_LONG, (
            f'torque limits: this move would last {slow.duration_s:.6g} s to fit the motors '
            f'({check.message} at full speed), longer than the longest allowed, '
            f'{float(max_duration_s):g} s'), slow_check, limits)
    if scale != 1.0:
        reason, path_message = tj.check_path(robot.description, slow)
        if reason:
            return _fail(reason, path_message, slow_check, limits)
    slowed_by = slow.duration_s / plan.duration_s if plan.duration_s > 0.0 else 1.0
    note = (f'slowed down {slowed_by:.3f}x ({plan.duration_s:.3f} s -> {slow.duration_s:.3f} s'
            f'{"" if scale == 1.0 else f", acceleration and jerk limits x {scale:.3f}"}) to fit '
            f'the motors: at full speed {check.message}')
    return MoveResult(True, tj.REASON_OK, '; '.join(x for x in (res.message, note) if x), slow,
                      slow_check.peaks_nm, limits, slowed_by, scale, slow_check)


def _plan_time_optimal(robot, start, target_q, speed_scale, duration_s, max_duration_s,
                       lowest_speed_scale, torque_margin) -> tj.PlanResult:
    """
    Return the time-optimal plan of the straight path from start (at rest) to target_q.

    Validated like the kinematic profiles (speed scale, duration, target); a duration longer
    than the time-optimal one stretches the plan by a time scaling (duration is a minimum, as
    for jerk_limited); the path is checked against the limits like any plan.
    """
    desc = robot.description
    max_duration_s = min(float(max_duration_s), tj.RUCKIG_MAX_DURATION_S)
    message = tj.validate_speed_scale(speed_scale, lowest_speed_scale) or \
        tj.validate_duration(duration_s, max_duration_s)
    if message:
        return tj.PlanResult(False, tj.REASON_INVALID_INPUT, message)
    reason, message = tj.validate_target(desc, target_q)
    if reason:
        return tj.PlanResult(False, reason, message)
    target = np.asarray(target_q, dtype=float)
    if np.array_equal(target, start.q):
        return tj.PlanResult(True, tj.REASON_OK, '', tj.HoldPlan(target))
    res = time_optimal.parameterize_path(robot, time_optimal.straight_path(start.q, target),
                                         speed_scale=speed_scale, torque_margin=torque_margin)
    if not res.success:
        return res
    plan = res.plan
    if duration_s is not None and plan.duration_s < float(duration_s):
        plan = _scaled_plan(plan, float(duration_s) / plan.duration_s)
    if plan.duration_s > max_duration_s:
        return tj.PlanResult(False, tj.REASON_TOO_LONG, (
            f'speed_scale: {float(speed_scale)!r} makes this move last {plan.duration_s:.6g} '
            f's, longer than the longest allowed, {max_duration_s:g} s'))
    reason, message = tj.check_path(desc, plan)
    if reason:
        return tj.PlanResult(False, reason, message)
    return tj.PlanResult(True, tj.REASON_OK, res.message, plan)


def _done(res, plan, check, limits) -> MoveResult:
    return MoveResult(True, tj.REASON_OK, res.message, plan, check.peaks_nm, limits, 1.0, 1.0,
                      check)


def _scaled_plan(plan, lam):
    """Return the plan played lam times slower (t -> lam t): quintic or sampled."""
    if isinstance(plan, tj.QuinticPlan):
        return tj.QuinticPlan(plan.q_start, plan.q_goal, plan.duration_s * lam)
    return tj.SampledPlan(plan.t * lam, plan.q, plan.qd / lam, plan.qdd / (lam * lam),
                          plan.profile)


def _time_scaled(robot, plan, samples, limits):
    """
    Return (plan, check): the plan slowed by the shortest time scaling that fits.

    Closed form (torque_check.shortest_time_scale) on the check's samples; the verdict of the
    scaled samples (exact: tau at lambda is the closed form of the same samples) confirms it.
    (None, check) when even the static torque does not fit.
    """
    t, is_knot, q, qd, qdd, tau, gravity = samples
    coefficients = tc.scaled_torque_coefficients(robot, q, qd, qdd, gravity, tau)
    a, b, c, _ = coefficients
    allowance = 0.0
    check = None
    for _ in range(TIME_SCALE_ROUNDS):
        lam = tc.shortest_time_scale(robot, q, qd, qdd, limits, allowance, coefficients)
        if not math.isfinite(lam):
            break
        lam = max(lam, 1.0)
        coulomb, _ = tc.coulomb_terms(robot, qd)
        tau_smooth = a / lam ** 2 + b / lam + (c - coulomb)
        check = tc.verdict(t * lam, tau_smooth, qd / lam, is_knot, limits, robot)
        if check.ok:
            return _scaled_plan(plan, lam), check
        allowance = np.maximum(allowance, check.between_nm) * 1.01 + 1e-9
    return None, check


def _scaled_limits(robot, start, target, speed_scale, duration_s, check1, limits, dt_s):
    """
    Return (plan, check, k): the jerk-limited plan with the largest common limit scale k that fits.

    Illinois regula falsi on u(k) - 1, u = TorqueCheck.utilisation (module docstring); u(0)
    is taken as the static utilisation (plus, from a moving start, that of the start state).
    """
    desc = robot.description
    base = tj.KinematicLimits.from_description(desc, speed_scale)
    full_jerk = tj.KinematicLimits.from_description(desc).jerk
    moving = not start.is_at_rest()

    def attempt(k):
        lim = tj.KinematicLimits(base.velocity, base.acceleration * k,
                                 full_jerk if moving else base.jerk * k)
        res = tj.plan_jerk_limited(start, target, lim, duration_s)
        if not res.success:
            return None, None, math.inf
        chk = tc.check_with_limits(robot, res.plan, limits, dt_s)
        return res.plan, chk, chk.utilisation

    t, _ = tc.check_times(tj.QuinticPlan(start.q, target, 1.0), 1.0 / 32)
    path = start.q + (target - start.q) * (t / t[-1])[:, None]
    u0 = float(np.max(tc.static_torques(robot, path) / limits))
    if moving:
        st = tc.smooth_torques(robot, start.q[None], start.qd[None], start.qdd[None])
        fs, _ = tc.friction_coefficients(robot)
        u0 = max(u0, float(np.max((np.abs(st[0]) + fs) / limits)))
    lo, u_lo, hi, u_hi = 0.0, u0, 1.0, check1.utilisation
    best, best_check, last_check = None, None, check1
    kept, width0, steps = 0, hi - lo, 0
    for _ in range(MAX_SCALE_ITERATIONS):
        if best is not None and (u_lo >= 1.0 - SCALE_TOL or hi - lo <= SCALE_TOL * hi):
            break
        if hi < MIN_LIMIT_SCALE:
            break
        steps += 1
        if steps >= 3 and hi - lo > 0.5 * width0:
            k = 0.5 * (lo + hi)                          # forced bisection
        elif u_hi > u_lo:
            k = lo + (1.0 - u_lo) * (hi - lo) / (u_hi - u_lo)
        else:
            k = 0.5 * (lo + hi)
        k = min(max(k, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
        plan, chk, u = attempt(k)
        if chk is not None:
            last_check = chk
        if u <= 1.0:
            lo, u_lo, best, best_check = k, u, plan, chk
            if kept == -1:
                u_hi = 1.0 + 0.5 * (u_hi - 1.0)          # Illinois: the other end kept twice
            kept = -1
        else:
            hi, u_hi = k, u
            if kept == 1:
                u_lo = 1.0 - 0.5 * (1.0 - u_lo)
            kept = 1
        if hi - lo <= 0.5 * width0:
            width0, steps = hi - lo, 0
    if best is None:
        return None, last_check, 0.0
    return best, best_check, lo
