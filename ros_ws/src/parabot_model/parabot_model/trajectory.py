"""Joint-space motion profiles of the motor joints (thesis §4.7.2), pure Python.

Two profiles, both time-synchronized (all joints start and end together):

* ``quintic`` — thesis eq. 4.45, rest to rest: q(t) = q0 + D r(t / T) with
  r(s) = 10 s^3 - 15 s^4 + 6 s^5, so r(0) = 0, r(1) = 1 and r', r'' vanish at both ends (C^2).
  Peaks (eqs. 4.46, 4.47, printed as "tau_max" in the seed; they are the peak velocity and
  acceleration): |qd|max = 15/8 |D| / T at s = 1/2, |qdd|max = 10/sqrt(3) |D| / T^2 at
  s = (3 - sqrt(3)) / 6. The shortest duration within the limits is therefore
  T = max_j max(15 |D_j| / (8 v_j), sqrt(10 |D_j| / (sqrt(3) a_j))). The jerk jumps to
  60 |D| / T^3 at both ends (a quintic is not jerk-limited); it is reported, not limited.
* ``jerk_limited`` — ruckig (community version, state to state only: never intermediate
  waypoints, which that version sends to a cloud service), per-joint velocity, acceleration and
  jerk limits, time-synchronized, from any current state (q, qd, qdd): a preemption starts from
  the state the reference is in, so position, velocity and acceleration stay continuous.

A speed scale s in (0, 1] scales the limits as a change of time scale: velocity * s,
acceleration * s^2, jerk * s^3, so a move at scale s takes exactly 1/s times as long.

Expected failures (target outside the limits, too short a duration, bad speed scale, unknown
profile, a ruckig error) are data: :class:`PlanResult` with ``success=False``, a ``reason`` from
:data:`REASONS` and a ``message`` naming the joint or field and the value. Only wrong shapes
raise (programmer errors).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np
import ruckig

from .description import MOTOR_JOINTS, RobotDescription
from .limits import (check_limits, LIMIT_TOL_RAD, REASON_INVALID_INPUT, REASON_JOINT_LIMITS,
                     REASON_PARALLELOGRAM)

PROFILE_QUINTIC = 'quintic'
PROFILE_JERK_LIMITED = 'jerk_limited'
PROFILES = (PROFILE_QUINTIC, PROFILE_JERK_LIMITED)

REASON_OK = ''
REASON_UNKNOWN_PROFILE = 'unknown_profile'
REASON_DURATION = 'duration_too_short'        # a given duration violates the limits
REASON_PLANNER = 'planner_error'              # ruckig refused the input or failed
REASONS = (REASON_OK, REASON_INVALID_INPUT, REASON_JOINT_LIMITS, REASON_PARALLELOGRAM,
           REASON_UNKNOWN_PROFILE, REASON_DURATION, REASON_PLANNER)

QUINTIC_PEAK_VELOCITY = 15.0 / 8.0                 # |r'|max, eq. 4.46
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)  # |r''|max, eq. 4.47
QUINTIC_PEAK_JERK = 60.0                           # |r'''|max, at s = 0 and s = 1
REST_TOL = 1e-9               # |qd| (rad/s) and |qdd| (rad/s^2) below this count as at rest
PATH_CHECK_DT_S = 1e-3        # the planned path is checked against the limits at this step
N = len(MOTOR_JOINTS)


def _vec(x, name) -> np.ndarray:
    v = np.asarray(x, dtype=float)
    if v.shape != (N,):
        raise ValueError(f'{name}: expected shape ({N},) in motor order {MOTOR_JOINTS}, '
                         f'got {v.shape}')
    return v


@dataclass(frozen=True)
class MotionState:
    """Motor positions (rad), velocities (rad/s), accelerations (rad/s^2), motor order."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    @classmethod
    def at_rest(cls, q) -> 'MotionState':
        q = _vec(q, 'q').copy()
        return cls(q, np.zeros(N), np.zeros(N))

    def is_at_rest(self, tol=REST_TOL) -> bool:
        return bool(np.all(np.abs(self.qd) <= tol) and np.all(np.abs(self.qdd) <= tol))


@dataclass(frozen=True)
class KinematicLimits:
    """Per-joint limits in motor order: rad/s, rad/s^2, rad/s^3."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    @classmethod
    def from_description(cls, desc: RobotDescription, speed_scale=1.0) -> 'KinematicLimits':
        lim = [desc.limits[j] for j in MOTOR_JOINTS]
        base = cls(np.array([x.velocity for x in lim]), np.array([x.acceleration for x in lim]),
                   np.array([x.jerk for x in lim]))
        return base.scaled(speed_scale)

    def scaled(self, s) -> 'KinematicLimits':
        """Time scaling by s: velocity * s, acceleration * s^2, jerk * s^3."""
        s = float(s)
        return KinematicLimits(self.velocity * s, self.acceleration * s * s,
                               self.jerk * s ** 3)


def quintic_profile(s):
    """Thesis eq. 4.45 and its derivatives with respect to s = t / T: r, r', r'', r'''."""
    s = np.asarray(s, dtype=float)
    r = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rd = 30.0 * s * s * (1.0 - s) ** 2
    rdd = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    rddd = 60.0 - 360.0 * s + 360.0 * s * s
    return r, rd, rdd, rddd


def quintic_time_law(t, t_f):
    """Thesis eq. 4.45 in time, s = t / t_f clipped to [0, 1]: r(t), dr/dt, d2r/dt2."""
    s = np.clip(np.asarray(t, dtype=float) / t_f, 0.0, 1.0)
    r, rd, rdd, _ = quintic_profile(s)
    return r, rd / t_f, rdd / (t_f * t_f)


def quintic_min_duration(delta, limits: KinematicLimits) -> float:
    """Shortest T with 15/8 |D_j| / T <= v_j and 10/sqrt(3) |D_j| / T^2 <= a_j for all j."""
    return quintic_duration_for(_vec(delta, 'delta'), limits.velocity, limits.acceleration)


def quintic_duration_for(delta, velocity, acceleration) -> float:
    """quintic_min_duration for any number of joints (arrays of one shape, no checks)."""
    d = np.abs(np.asarray(delta, dtype=float))
    t_v = QUINTIC_PEAK_VELOCITY * d / np.asarray(velocity, dtype=float)
    t_a = np.sqrt(QUINTIC_PEAK_ACCELERATION * d / np.asarray(acceleration, dtype=float))
    return float(max(np.max(t_v), np.max(t_a)))


class HoldPlan:
    """Stand still at q (the reference when idle)."""

    profile = 'hold'
    duration_s = 0.0

    def __init__(self, q):
        self.q_start = self.q_goal = _vec(q, 'q').copy()

    def evaluate(self, t) -> MotionState:
        return MotionState.at_rest(self.q_goal)

    def sample_arrays(self, t):
        t = np.asarray(t, dtype=float)
        q = np.broadcast_to(self.q_goal, t.shape + (N,)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)


class QuinticPlan:
    """Rest-to-rest quintic (eq. 4.45) from q_start to q_goal in duration_s."""

    profile = PROFILE_QUINTIC

    def __init__(self, q_start, q_goal, duration_s):
        self.q_start = _vec(q_start, 'q_start').copy()
        self.q_goal = _vec(q_goal, 'q_goal').copy()
        self.duration_s = float(duration_s)
        self.delta = self.q_goal - self.q_start

    def sample_arrays(self, t):
        """q, qd, qdd of shape t.shape + (4,); t is clamped to [0, duration_s]."""
        t = np.asarray(t, dtype=float)
        T = self.duration_s
        if T <= 0.0:
            return HoldPlan(self.q_goal).sample_arrays(t)
        s = np.clip(t / T, 0.0, 1.0)[..., None]
        r, rd, rdd, _ = quintic_profile(s)
        return (self.q_start + self.delta * r, self.delta * rd / T, self.delta * rdd / T ** 2)

    def evaluate(self, t) -> MotionState:
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self.sample_arrays(float(t))
        return MotionState(q, qd, qdd)

    def peaks(self):
        """(|qd|max, |qdd|max, |qddd|max) per joint, closed form (eqs. 4.46, 4.47)."""
        T = self.duration_s
        d = np.abs(self.delta)
        return (QUINTIC_PEAK_VELOCITY * d / T, QUINTIC_PEAK_ACCELERATION * d / T ** 2,
                QUINTIC_PEAK_JERK * d / T ** 3)


class RuckigPlan:
    """A jerk-limited state-to-state trajectory computed by ruckig (offline)."""

    profile = PROFILE_JERK_LIMITED

    def __init__(self, start: MotionState, q_goal, trajectory: 'ruckig.Trajectory',
                 exact_extrema=True):
        self.start = start
        self.exact_extrema = exact_extrema   # ruckig's position_extrema are valid (position
        #                                      interface; not for the velocity interface)
        self.q_start = start.q.copy()
        self.q_goal = _vec(q_goal, 'q_goal').copy()
        self._trajectory = trajectory
        self.duration_s = float(trajectory.duration)

    def evaluate(self, t) -> MotionState:
        t = float(t)
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self._trajectory.at_time(max(t, 0.0))
        return MotionState(np.array(q), np.array(qd), np.array(qdd))

    def sample_arrays(self, t):
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        q = np.empty((flat.size, N))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        for i, ti in enumerate(flat):
            st = self.evaluate(ti)
            q[i], qd[i], qdd[i] = st.q, st.qd, st.qdd
        shape = t.shape + (N,)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def position_extrema(self):
        """(min, max) of each joint over the whole trajectory (ruckig, exact)."""
        ext = self._trajectory.position_extrema
        return np.array([b.min for b in ext]), np.array([b.max for b in ext])


@dataclass(frozen=True)
class PlanResult:
    success: bool
    reason: str             # REASONS
    message: str            # failure: what is wrong, naming joint/field and value; else a note
    plan: object = None     # QuinticPlan | RuckigPlan | None


@dataclass(frozen=True)
class Samples:
    """A plan sampled at a fixed rate: t (K,) s from the plan start; q, qd, qdd (K, 4)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def _fail(reason, message) -> PlanResult:
    return PlanResult(False, reason, message, None)


def evaluate(plan, t) -> MotionState:
    """The state of `plan` at time t (s from its start; clamped to [0, duration])."""
    return plan.evaluate(t)


def sample(plan, rate_hz) -> Samples:
    """Sample `plan` at `rate_hz` from 0 to its duration; the last sample is exactly at the end
    (the target, velocity and acceleration zero)."""
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0.0:
        raise ValueError(f'rate_hz: must be finite and > 0, got {rate_hz!r}')
    T = plan.duration_s
    dt = 1.0 / rate_hz
    k = int(math.floor(T / dt + 1e-9))
    t = np.arange(k + 1) * dt
    if T - t[-1] > 1e-9 * max(1.0, T):
        t = np.append(t, T)
    else:
        t[-1] = T
    q, qd, qdd = plan.sample_arrays(t)
    q[-1], qd[-1], qdd[-1] = plan.q_goal, 0.0, 0.0
    return Samples(t, q, qd, qdd)


def validate_speed_scale(speed_scale) -> str:
    """'' if speed_scale is in (0, 1], else the reason naming the value."""
    try:
        s = float(speed_scale)
    except (TypeError, ValueError):
        return f'speed_scale: expected a number in (0, 1], got {speed_scale!r}'
    if not math.isfinite(s) or not 0.0 < s <= 1.0:
        return f'speed_scale: {s!r} is not in (0, 1]'
    return ''


def validate_target(desc: RobotDescription, q_goal) -> Tuple[str, str]:
    """(reason, message) for a motor-joint target: ('', '') when it is finite, within the joint
    limits and the parallelogram range (joint2 - joint5), else the reason and a message naming
    the joint and the value."""
    reason, message = check_limits(desc, _vec(q_goal, 'q_goal'))
    if reason:
        return reason, f'target: {message}'
    return REASON_OK, ''


def check_path(desc: RobotDescription, plan, dt_s=PATH_CHECK_DT_S) -> Tuple[str, str]:
    """(reason, message) if the plan leaves the joint limits or the parallelogram range
    anywhere on its way (sampled every dt_s; ruckig's exact extrema for the joint limits)."""
    if plan.duration_s <= 0.0:
        return REASON_OK, ''
    smp = sample(plan, 1.0 / dt_s)
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    qmin, qmax = smp.q.min(axis=0), smp.q.max(axis=0)
    if isinstance(plan, RuckigPlan) and plan.exact_extrema:
        emin, emax = plan.position_extrema()
        qmin, qmax = np.minimum(qmin, emin), np.maximum(qmax, emax)
    for i, joint in enumerate(MOTOR_JOINTS):
        if qmin[i] < lo[i] - LIMIT_TOL_RAD or qmax[i] > hi[i] + LIMIT_TOL_RAD:
            value = float(qmin[i] if qmin[i] < lo[i] - LIMIT_TOL_RAD else qmax[i])
            return REASON_JOINT_LIMITS, (f'path: {joint} reaches {value!r} outside its limits '
                                         f'[{float(lo[i])!r}, {float(hi[i])!r}]')
    psi = smp.q[:, 1] - smp.q[:, 2]
    pmin, pmax = desc.parallelogram_range
    k_lo, k_hi = int(np.argmin(psi)), int(np.argmax(psi))
    if psi[k_lo] < pmin - LIMIT_TOL_RAD or psi[k_hi] > pmax + LIMIT_TOL_RAD:
        k = k_lo if psi[k_lo] < pmin - LIMIT_TOL_RAD else k_hi
        return REASON_PARALLELOGRAM, (f'path: parallelogram angle joint2 - joint5 reaches '
                                      f'{float(psi[k])!r} at t = {smp.t[k]:.3f} s, outside '
                                      f'[{pmin!r}, {pmax!r}]')
    return REASON_OK, ''


def plan_quintic(q_start, q_goal, limits: KinematicLimits, duration_s=None) -> PlanResult:
    """Rest-to-rest quintic. duration_s None (or 0): the shortest within the limits; else that
    duration, refused (REASON_DURATION) if it needs more than the velocity or acceleration
    limits allow."""
    q_start, q_goal = _vec(q_start, 'q_start'), _vec(q_goal, 'q_goal')
    for name, v in (('q_start', q_start), ('q_goal', q_goal)):
        bad = [i for i in range(N) if not math.isfinite(v[i])]
        if bad:
            return _fail(REASON_INVALID_INPUT, f'{name}: {MOTOR_JOINTS[bad[0]]} = '
                                               f'{v[bad[0]]!r} is not finite')
    t_min = quintic_min_duration(q_goal - q_start, limits)
    if duration_s is None or duration_s == 0.0:
        return PlanResult(True, REASON_OK, '', QuinticPlan(q_start, q_goal, t_min))
    T = float(duration_s)
    if not math.isfinite(T) or T < 0.0:
        return _fail(REASON_INVALID_INPUT, f'duration: {T!r} s must be finite and >= 0')
    plan = QuinticPlan(q_start, q_goal, T)
    if T < t_min * (1.0 - 1e-12):
        v, a, _ = plan.peaks()
        for i, joint in enumerate(MOTOR_JOINTS):
            if v[i] > limits.velocity[i] * (1.0 + 1e-12):
                return _fail(REASON_DURATION, (
                    f'duration: {T:.6g} s too short: {joint} would peak at {v[i]:.6g} rad/s '
                    f'> velocity limit {limits.velocity[i]:.6g} rad/s (shortest quintic '
                    f'{t_min:.6g} s)'))
        for i, joint in enumerate(MOTOR_JOINTS):
            if a[i] > limits.acceleration[i] * (1.0 + 1e-12):
                return _fail(REASON_DURATION, (
                    f'duration: {T:.6g} s too short: {joint} would peak at {a[i]:.6g} rad/s^2 '
                    f'> acceleration limit {limits.acceleration[i]:.6g} rad/s^2 (shortest '
                    f'quintic {t_min:.6g} s)'))
    return PlanResult(True, REASON_OK, '', plan)


def plan_jerk_limited(start: MotionState, q_goal, limits: KinematicLimits,
                      minimum_duration_s=None) -> PlanResult:
    """ruckig from `start` (any q, qd, qdd) to rest at q_goal, time-synchronized. With
    minimum_duration_s the move is stretched to at least that long. ruckig's errors (its
    RuntimeError / RuckigError on invalid input, or an error Result) come back as
    REASON_PLANNER with ruckig's message."""
    q_goal = _vec(q_goal, 'q_goal')
    for name, v in (('start.q', start.q), ('start.qd', start.qd), ('start.qdd', start.qdd),
                    ('q_goal', q_goal)):
        v = _vec(v, name)
        bad = [i for i in range(N) if not math.isfinite(v[i])]
        if bad:
            return _fail(REASON_INVALID_INPUT, f'{name}: {MOTOR_JOINTS[bad[0]]} = '
                                               f'{v[bad[0]]!r} is not finite')
    otg = ruckig.Ruckig(N)   # no waypoints: state to state only (never the cloud client)
    inp = ruckig.InputParameter(N)
    inp.current_position = start.q.tolist()
    inp.current_velocity = start.qd.tolist()
    inp.current_acceleration = start.qdd.tolist()
    inp.target_position = q_goal.tolist()
    inp.target_velocity = [0.0] * N
    inp.target_acceleration = [0.0] * N
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    inp.synchronization = ruckig.Synchronization.Time
    if minimum_duration_s:
        inp.minimum_duration = float(minimum_duration_s)
    traj, error = _ruckig_calculate(otg, inp)
    if error:
        return _fail(REASON_PLANNER, error)
    plan = RuckigPlan(start, q_goal, traj)
    if minimum_duration_s and plan.duration_s > float(minimum_duration_s) * (1.0 + 1e-9):
        return _fail(REASON_DURATION, (
            f'duration: {float(minimum_duration_s):.6g} s too short: the shortest jerk-limited '
            f'move within the limits takes {plan.duration_s:.6g} s'))
    return PlanResult(True, REASON_OK, '', plan)


def plan_move(desc: RobotDescription, start: MotionState, q_goal, profile=PROFILE_QUINTIC,
              speed_scale=1.0, duration_s=None) -> PlanResult:
    """Validate and plan a move of the motor joints from `start` to rest at q_goal.

    profile: 'quintic' or 'jerk_limited'; speed_scale in (0, 1] scales the limits (module
    docstring); duration_s None/0 = shortest within the limits. A quintic is rest to rest: if
    `start` is moving (a preemption), the move is planned jerk-limited from `start` instead
    (with duration_s as its minimum duration), and the message says so. The whole path is
    checked against the joint limits and the parallelogram range.
    """
    if profile not in PROFILES:
        return _fail(REASON_UNKNOWN_PROFILE,
                     f'profile: unknown {profile!r} (expected one of {", ".join(PROFILES)})')
    msg = validate_speed_scale(speed_scale)
    if msg:
        return _fail(REASON_INVALID_INPUT, msg)
    if duration_s is not None:
        d = float(duration_s)
        if not math.isfinite(d) or d < 0.0:
            return _fail(REASON_INVALID_INPUT, f'duration: {d!r} s must be finite and >= 0')
    reason, message = validate_target(desc, q_goal)
    if reason:
        return _fail(reason, message)
    limits = KinematicLimits.from_description(desc, speed_scale)
    note = ''
    if profile == PROFILE_QUINTIC and start.is_at_rest():
        res = plan_quintic(start.q, q_goal, limits, duration_s)
    else:
        if profile == PROFILE_QUINTIC:
            note = ('quintic requested while moving: planned jerk-limited (ruckig) from the '
                    'current state so that position, velocity and acceleration stay continuous')
        res = plan_jerk_limited(start, q_goal, limits, duration_s or None)
    if not res.success:
        return res
    reason, message = check_path(desc, res.plan)
    if reason:
        return _fail(reason, message)
    return PlanResult(True, REASON_OK, note, res.plan)


def _ruckig_calculate(otg, inp):
    """(trajectory, '') or (None, "ruckig: <why>") for an offline calculation."""
    traj = ruckig.Trajectory(N)
    try:
        result = otg.calculate(inp, traj)
    except (RuntimeError, ruckig.RuckigError) as exc:
        return None, f'ruckig: {str(exc).strip()}'
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        return None, f'ruckig: {result.name}'
    return traj, ''


def stop_plan(start: MotionState, limits: KinematicLimits) -> Optional[PlanResult]:
    """Bring a moving state to rest as fast as the limits allow (each joint on its own):
    ruckig's velocity interface with target velocity 0. The plan's q_goal is where it stops."""
    otg = ruckig.Ruckig(N)
    inp = ruckig.InputParameter(N)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.synchronization = ruckig.Synchronization.No
    inp.current_position = start.q.tolist()
    inp.current_velocity = start.qd.tolist()
    inp.current_acceleration = start.qdd.tolist()
    inp.target_velocity = [0.0] * N
    inp.target_acceleration = [0.0] * N
    inp.max_velocity = limits.velocity.tolist()
    inp.max_acceleration = limits.acceleration.tolist()
    inp.max_jerk = limits.jerk.tolist()
    traj, error = _ruckig_calculate(otg, inp)
    if error:
        return _fail(REASON_PLANNER, error)
    q_end, _, _ = traj.at_time(traj.duration)
    return PlanResult(True, REASON_OK, '', RuckigPlan(start, np.array(q_end), traj,
                                                      exact_extrema=False))
