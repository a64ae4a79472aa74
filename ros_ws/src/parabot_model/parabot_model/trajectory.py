"""
Joint-space motion profiles of the motor joints (thesis §4.7.2), pure Python.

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

Bounded work: a move lasts at most ``max_duration_s`` (default :data:`MAX_DURATION_S`, below
ruckig's numerical limit :data:`RUCKIG_MAX_DURATION_S`), and a speed scale below
:func:`min_speed_scale` (the scale at which the longest move inside the joint box would take
``max_duration_s``) is refused. The path check costs O(1) memory and time whatever the
duration: a quintic is a straight segment in joint space (its ends decide), a ruckig plan is
piecewise cubic between its phase switches (:meth:`RuckigPlan.linear_range`, exact); a plan
given by samples (:class:`SampledPlan`, for planners that produce samples) is checked at its
knots and in between in bounded chunks.

Expected failures (target outside the limits, too short a duration, bad speed scale, unknown
profile, a ruckig error) are data: :class:`PlanResult` with ``success=False``, a ``reason`` from
:data:`REASONS` and a ``message`` naming the joint or field and the value. Only wrong shapes
raise (programmer errors).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike
import ruckig

from .description import ANGLE_BOUND_RAD, MAGNITUDE_BOUND, MOTOR_JOINTS, RobotDescription
from .geometry import bad_value_message
from .limits import (check_limits, format_outside, LIMIT_TOL_RAD, REASON_INVALID_INPUT,
                     REASON_JOINT_LIMITS, REASON_PARALLELOGRAM)

PROFILE_QUINTIC = 'quintic'
PROFILE_JERK_LIMITED = 'jerk_limited'
PROFILES = (PROFILE_QUINTIC, PROFILE_JERK_LIMITED)

REASON_OK = ''
REASON_UNKNOWN_PROFILE = 'unknown_profile'
REASON_DURATION = 'duration_too_short'        # a given duration violates the limits
REASON_PLANNER = 'planner_error'              # ruckig refused the input or failed
REASON_TOO_LONG = 'duration_too_long'         # the move would last longer than max_duration_s
REASONS = (REASON_OK, REASON_INVALID_INPUT, REASON_JOINT_LIMITS, REASON_PARALLELOGRAM,
           REASON_UNKNOWN_PROFILE, REASON_DURATION, REASON_PLANNER, REASON_TOO_LONG)

QUINTIC_PEAK_VELOCITY = 15.0 / 8.0                 # |r'|max, eq. 4.46
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)  # |r''|max, eq. 4.47
QUINTIC_PEAK_JERK = 60.0                           # |r'''|max, at s = 0 and s = 1
REST_TOL = 1e-9               # |qd| (rad/s) and |qdd| (rad/s^2) below this count as at rest
PATH_CHECK_DT_S = 1e-3        # a sampled plan is checked against the limits at this step
PATH_CHECK_CHUNK = 10_000     # ... this many samples at a time (bounded memory)
# ruckig refuses a trajectory longer than about 7.6e3 s (ErrorTrajectoryDuration, -101;
# measured here: 7600 s planned, 8000 s refused); moves are bounded well below it
RUCKIG_MAX_DURATION_S = 7600.0
MAX_DURATION_S = 3600.0       # default bound of a move's duration (a goal asking more: refused)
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
    def at_rest(cls, q: ArrayLike) -> 'MotionState':
        q = _vec(q, 'q').copy()
        return cls(q, np.zeros(N), np.zeros(N))

    def is_at_rest(self, tol: float = REST_TOL) -> bool:
        return bool(np.all(np.abs(self.qd) <= tol) and np.all(np.abs(self.qdd) <= tol))


@dataclass(frozen=True)
class KinematicLimits:
    """Per-joint limits in motor order: rad/s, rad/s^2, rad/s^3."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    @classmethod
    def from_description(cls, desc: RobotDescription,
                         speed_scale: float = 1.0) -> 'KinematicLimits':
        lim = [desc.limits[j] for j in MOTOR_JOINTS]
        base = cls(np.array([x.velocity for x in lim]), np.array([x.acceleration for x in lim]),
                   np.array([x.jerk for x in lim]))
        return base.scaled(speed_scale)

    def scaled(self, s: float) -> 'KinematicLimits':
        """Time scaling by s: velocity * s, acceleration * s^2, jerk * s^3."""
        s = float(s)
        return KinematicLimits(self.velocity * s, self.acceleration * s * s,
                               self.jerk * s ** 3)


def quintic_profile(s: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Thesis eq. 4.45 and its derivatives with respect to s = t / T: r, r', r'', r'''."""
    s = np.asarray(s, dtype=float)
    r = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rd = 30.0 * s * s * (1.0 - s) ** 2
    rdd = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    rddd = 60.0 - 360.0 * s + 360.0 * s * s
    return r, rd, rdd, rddd


def quintic_time_law(t: ArrayLike, t_f: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Thesis eq. 4.45 in time, s = t / t_f clipped to [0, 1]: r(t), dr/dt, d2r/dt2."""
    s = np.clip(np.asarray(t, dtype=float) / t_f, 0.0, 1.0)
    r, rd, rdd, _ = quintic_profile(s)
    return r, rd / t_f, rdd / (t_f * t_f)


def quintic_min_duration(delta: ArrayLike, limits: KinematicLimits) -> float:
    """Shortest T with 15/8 |D_j| / T <= v_j and 10/sqrt(3) |D_j| / T^2 <= a_j for all j."""
    return quintic_duration_for(_vec(delta, 'delta'), limits.velocity, limits.acceleration)


def quintic_duration_for(delta: ArrayLike, velocity: ArrayLike,
                         acceleration: ArrayLike) -> float:
    """quintic_min_duration for any number of joints (arrays of one shape, no checks)."""
    d = np.abs(np.asarray(delta, dtype=float))
    t_v = QUINTIC_PEAK_VELOCITY * d / np.asarray(velocity, dtype=float)
    t_a = np.sqrt(QUINTIC_PEAK_ACCELERATION * d / np.asarray(acceleration, dtype=float))
    return float(max(np.max(t_v), np.max(t_a)))


class HoldPlan:
    """Stand still at q (the reference when idle)."""

    profile = 'hold'
    duration_s = 0.0

    def __init__(self, q: ArrayLike) -> None:
        self.q_start = self.q_goal = _vec(q, 'q').copy()

    def evaluate(self, t: float) -> MotionState:
        return MotionState.at_rest(self.q_goal)

    def sample_arrays(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        q = np.broadcast_to(self.q_goal, t.shape + (N,)).copy()
        return q, np.zeros_like(q), np.zeros_like(q)

    def linear_range(self, w: ArrayLike) -> Tuple[float, float, float, float]:
        """(min, max, t_min, t_max) of w . q(t): constant."""
        y = float(np.dot(w, self.q_goal))
        return y, y, 0.0, 0.0


class QuinticPlan:
    """Rest-to-rest quintic (eq. 4.45) from q_start to q_goal in duration_s."""

    profile = PROFILE_QUINTIC

    def __init__(self, q_start: ArrayLike, q_goal: ArrayLike, duration_s: float) -> None:
        self.q_start = _vec(q_start, 'q_start').copy()
        self.q_goal = _vec(q_goal, 'q_goal').copy()
        self.duration_s = float(duration_s)
        self.delta = self.q_goal - self.q_start

    def sample_arrays(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd of shape t.shape + (4,); t is clamped to [0, duration_s]."""
        t = np.asarray(t, dtype=float)
        T = self.duration_s
        if T <= 0.0:
            return HoldPlan(self.q_goal).sample_arrays(t)
        s = np.clip(t / T, 0.0, 1.0)[..., None]
        r, rd, rdd, _ = quintic_profile(s)
        return (self.q_start + self.delta * r, self.delta * rd / T, self.delta * rdd / T ** 2)

    def evaluate(self, t: float) -> MotionState:
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self.sample_arrays(float(t))
        return MotionState(q, qd, qdd)

    def linear_range(self, w: ArrayLike) -> Tuple[float, float, float, float]:
        """
        Return (min, max, t_min, t_max) of w . q(t), exact.

        q(t) = q_start + delta r(t / T) with r rising monotonically from 0 to 1, so w . q(t) runs
        monotonically between its ends.
        """
        y0, y1 = float(np.dot(w, self.q_start)), float(np.dot(w, self.q_goal))
        T = self.duration_s
        return (y0, y1, 0.0, T) if y0 <= y1 else (y1, y0, T, 0.0)

    def peaks(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(|qd|max, |qdd|max, |qddd|max) per joint, closed form (eqs. 4.46, 4.47)."""
        T = self.duration_s
        d = np.abs(self.delta)
        return (QUINTIC_PEAK_VELOCITY * d / T, QUINTIC_PEAK_ACCELERATION * d / T ** 2,
                QUINTIC_PEAK_JERK * d / T ** 3)


class RuckigPlan:
    """A jerk-limited state-to-state trajectory computed by ruckig (offline)."""

    profile = PROFILE_JERK_LIMITED

    def __init__(self, start: MotionState, q_goal: ArrayLike,
                 trajectory: 'ruckig.Trajectory') -> None:
        self.start = start
        self.q_start = start.q.copy()
        self.q_goal = _vec(q_goal, 'q_goal').copy()
        self._trajectory = trajectory
        self.duration_s = float(trajectory.duration)
        self._knots = None      # (breakpoints, q, qd, qdd there), computed on first use

    def evaluate(self, t: float) -> MotionState:
        t = float(t)
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self._trajectory.at_time(max(t, 0.0))
        return MotionState(np.array(q), np.array(qd), np.array(qdd))

    def sample_arrays(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Return q, qd, qdd of shape t.shape + (4,), vectorised; rest at q_goal from the end on.

        Between two breakpoints every joint moves with constant jerk, so the state there is
        the cubic from the breakpoint's state (ruckig's own, at_time) with jerk (qdd(end) -
        qdd(start)) / h: the same polynomial ruckig evaluates, without a Python call per
        sample (ruckig's at_time costs ~5 us a sample through the binding).
        """
        t = np.asarray(t, dtype=float)
        tb, q0, v0, a0 = self.knots()
        shape = t.shape + (N,)
        if tb.size < 2:
            return HoldPlan(self.q_goal).sample_arrays(t)
        tc = np.clip(t, 0.0, self.duration_s).reshape(-1)
        i = np.clip(np.searchsorted(tb, tc, side='right') - 1, 0, tb.size - 2)
        h = np.diff(tb)
        jerk = (a0[1:] - a0[:-1]) / h[:, None]
        u = (tc - tb[i])[:, None]
        a, v, j = a0[i], v0[i], jerk[i]
        q = q0[i] + u * (v + u * (a / 2.0 + u * j / 6.0))
        qd = v + u * (a + u * j / 2.0)
        qdd = a + u * j
        end = (t.reshape(-1) >= self.duration_s)
        q[end], qd[end], qdd[end] = self.q_goal, 0.0, 0.0
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def knots(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return (breakpoints, q, qd, qdd there) from ruckig's at_time, computed once."""
        if self._knots is None:
            tb = self.breakpoints()
            states = [self._trajectory.at_time(float(x)) for x in tb]
            self._knots = (tb,) + tuple(np.array([s[k] for s in states], dtype=float)
                                        for k in range(3))
        return self._knots

    def position_extrema(self) -> Tuple[np.ndarray, np.ndarray]:
        """(min, max) of each joint over the whole trajectory (ruckig, exact)."""
        ext = self._trajectory.position_extrema
        return np.array([b.min for b in ext]), np.array([b.max for b in ext])

    def breakpoints(self) -> np.ndarray:
        """
        Return the sorted times (s) where some joint switches its jerk.

        Ruckig's phases (a braking pre-phase of two segments, then seven phases) per joint,
        merged; 0 and the duration included. Between two of them every joint moves with
        constant jerk.
        """
        times = [0.0, self.duration_s]
        for prof in self._trajectory.profiles[0]:
            edges = np.cumsum(list(prof.brake.t) + list(prof.t))
            times.extend(edges.tolist())
        t = np.unique(np.clip(np.array(times), 0.0, self.duration_s))
        return t[np.concatenate(([True], np.diff(t) > 1e-12))]

    def linear_range(self, w: ArrayLike) -> Tuple[float, float, float, float]:
        """
        Return (min, max, t_min, t_max) of y(t) = w . q(t) over the plan, exact to rounding.

        Between breakpoints y is a cubic (constant jerk (y''(end) - y''(start)) / h), so its
        extrema are at the breakpoints or where y' = y'(0) + y''(0) tau + jerk tau^2 / 2 vanishes.
        """
        lo, hi, t_lo, t_hi = self.linear_ranges(np.atleast_2d(np.asarray(w, dtype=float)))
        return float(lo[0]), float(hi[0]), float(t_lo[0]), float(t_hi[0])

    def linear_ranges(self, W: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray,
                                                   np.ndarray]:
        """linear_range for each row w of W (m, 4) at once: (min, max, t_min, t_max), each (m,)."""
        W = np.asarray(W, dtype=float)
        tb, q, qd, qdd = self.knots()
        y, yd, ydd = q @ W.T, qd @ W.T, qdd @ W.T          # (K, m)
        cand_t, cand_y = [np.broadcast_to(tb[:, None], y.shape)], [y]
        if tb.size > 1:
            h = np.diff(tb)[:, None]
            y0, v0, a0 = y[:-1], yd[:-1], ydd[:-1]
            jerk = (ydd[1:] - a0) / h
            # roots of jerk/2 tau^2 + a0 tau + v0 on (0, h)
            roots = []
            lin = np.abs(jerk) * h < 1e-12 * (np.abs(a0) + 1.0)
            with np.errstate(divide='ignore', invalid='ignore'):
                roots.append(np.where(lin & (a0 != 0.0), -v0 / a0, np.nan))
                disc = a0 * a0 - 2.0 * jerk * v0
                sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
                for sign in (1.0, -1.0):
                    roots.append(np.where(~lin, (-a0 + sign * sq) / jerk, np.nan))
            for tau in roots:
                ok = np.isfinite(tau) & (tau > 0.0) & (tau < h)
                tau = np.where(ok, tau, 0.0)
                val = y0 + v0 * tau + a0 * tau ** 2 / 2.0 + jerk * tau ** 3 / 6.0
                cand_t.append(np.where(ok, tb[:-1, None] + tau, 0.0))
                cand_y.append(np.where(ok, val, np.nan))
        t_all, y_all = np.concatenate(cand_t), np.concatenate(cand_y)
        cols = np.arange(W.shape[0])
        i, k = np.nanargmin(y_all, axis=0), np.nanargmax(y_all, axis=0)
        return y_all[i, cols], y_all[k, cols], t_all[i, cols], t_all[k, cols]


class QuinticHermite:
    """
    The piecewise quintic through knots x (K,) matching y, y' and y'' (K, n) at each knot.

    One polynomial per interval, q(u) = sum c_k u^k with u = (x - x_i) / h in [0, 1]; a
    function that is itself a polynomial of degree <= 5 between the knots is reproduced
    exactly. Used for a SampledPlan in time and a sampled geometric path in s.
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, dy: np.ndarray, ddy: np.ndarray) -> None:
        self.x = x
        h = np.diff(x)[:, None]
        c0, c1, c2 = y[:-1], h * dy[:-1], h * h * ddy[:-1] / 2.0
        P = y[1:] - (c0 + c1 + c2)
        V = h * dy[1:] - (c1 + 2.0 * c2)
        A = h * h * ddy[1:] - 2.0 * c2
        self._h = h[:, 0]
        self._c = np.stack([c0, c1, c2, 10.0 * P - 4.0 * V + A / 2.0,
                            -15.0 * P + 7.0 * V - A, 6.0 * P - 3.0 * V + A / 2.0])

    def __call__(self, x: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """y, y', y'' of shape x.shape + (n,); x is clamped to [x[0], x[-1]]."""
        x = np.clip(np.asarray(x, dtype=float), self.x[0], self.x[-1])
        i = np.clip(np.searchsorted(self.x, x, side='right') - 1, 0, self._h.size - 1)
        h = self._h[i][..., None]
        u = ((x - self.x[i])[..., None]) / h
        c = self._c[:, i]
        y = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
        dy = (c[1] + u * (2 * c[2] + u * (3 * c[3] + u * (4 * c[4] + u * 5 * c[5])))) / h
        ddy = (2 * c[2] + u * (6 * c[3] + u * (12 * c[4] + u * 20 * c[5]))) / (h * h)
        return y, dy, ddy


class SampledPlan:
    """
    A plan given by samples (any planner that produces them: time-optimal, Cartesian).

    t (K,) s from 0, strictly increasing; q, qd, qdd (K, 4) in motor order; the last sample is
    at rest (the plan's q_goal). Between samples a quintic Hermite polynomial matches q, qd
    and qdd at both ends, so position, velocity and acceleration are continuous (a plan that
    is itself a polynomial of degree <= 5 between its samples is reproduced exactly).
    """

    def __init__(self, t: ArrayLike, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                 profile: str = 'sampled') -> None:
        t = np.asarray(t, dtype=float)
        arrays = [np.asarray(x, dtype=float) for x in (q, qd, qdd)]
        if t.ndim != 1 or t.size < 2 or any(a.shape != (t.size, N) for a in arrays):
            raise ValueError(f'SampledPlan: expected t (K,) with K >= 2 and q, qd, qdd (K, {N}),'
                             f' got {t.shape}, {[a.shape for a in arrays]}')
        if t[0] != 0.0 or not np.all(np.diff(t) > 0.0):
            raise ValueError('SampledPlan: t must start at 0 and increase strictly')
        if not all(np.all(np.isfinite(a)) for a in [t] + arrays):
            raise ValueError('SampledPlan: samples must be finite')
        if np.any(arrays[1][-1] != 0.0) or np.any(arrays[2][-1] != 0.0):
            raise ValueError('SampledPlan: the last sample must be at rest (qd = qdd = 0)')
        self.profile = profile
        self.t = t
        self.q, self.qd, self.qdd = arrays
        self.q_start = self.q[0].copy()
        self.q_goal = self.q[-1].copy()
        self.duration_s = float(t[-1])
        self._spline = QuinticHermite(t, self.q, self.qd, self.qdd)

    def sample_arrays(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd of shape t.shape + (4,); t is clamped to [0, duration_s]."""
        return self._spline(t)

    def evaluate(self, t: float) -> MotionState:
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self.sample_arrays(float(t))
        return MotionState(q, qd, qdd)


# type hint of a plan (PlanResult.plan; any object with the same attributes also works)
Plan = Union[HoldPlan, QuinticPlan, RuckigPlan, SampledPlan]


@dataclass(frozen=True)
class PlanResult:
    success: bool
    reason: str             # REASONS
    message: str            # failure: what is wrong, naming joint/field and value; else a note
    plan: Optional[Plan] = None  # QuinticPlan | RuckigPlan | SampledPlan | HoldPlan | None


@dataclass(frozen=True)
class Samples:
    """A plan sampled at a fixed rate: t (K,) s from the plan start; q, qd, qdd (K, 4)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


def _fail(reason, message) -> PlanResult:
    return PlanResult(False, reason, message, None)


def evaluate(plan: Plan, t: float) -> MotionState:
    """Return the state of `plan` at time t (s from its start; clamped to [0, duration])."""
    return plan.evaluate(t)


def sample(plan: Plan, rate_hz: float, max_points: Optional[int] = None) -> Samples:
    """
    Sample `plan` at `rate_hz` from 0 to its duration.

    The last sample is exactly at the end (the target, velocity and acceleration zero). With
    `max_points` a long plan is sampled at the lower rate that gives at most that many samples
    (bounded memory).
    """
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0.0:
        raise ValueError(f'rate_hz: must be finite and > 0, got {rate_hz!r}')
    T = plan.duration_s
    if max_points is not None:
        if int(max_points) < 2:
            raise ValueError(f'max_points: must be >= 2, got {max_points!r}')
        if T * rate_hz > int(max_points) - 2:
            rate_hz = (int(max_points) - 2) / T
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


def validate_speed_scale(speed_scale: float, lowest: float = 0.0) -> str:
    """
    Return '' if speed_scale is in (0, 1] and >= lowest, else the reason naming the value.

    See min_speed_scale for `lowest`.
    """
    try:
        s = float(speed_scale)
    except (TypeError, ValueError):
        return f'speed_scale: expected a number in (0, 1], got {speed_scale!r}'
    if not math.isfinite(s) or not 0.0 < s <= 1.0:
        return f'speed_scale: {s!r} is not in (0, 1]'
    if s < lowest:
        return (f'speed_scale: {s!r} is below {lowest:.3g}, the slowest scale at which every '
                f'move inside the limits fits in the longest allowed duration')
    return ''


def validate_duration(duration_s: Optional[float],
                      max_duration_s: float = MAX_DURATION_S) -> str:
    """
    Return '' if duration_s is finite, >= 0 and <= max_duration_s, else the reason.

    duration_s None = unset; the reason names the value.
    """
    if duration_s is None:
        return ''
    d = float(duration_s)
    if not math.isfinite(d) or d < 0.0:
        return f'duration: {d!r} s must be finite and >= 0'
    if d > max_duration_s:
        return f'duration: {d!r} s exceeds the longest allowed move, {max_duration_s:g} s'
    return ''


def validate_target(desc: RobotDescription, q_goal: ArrayLike) -> Tuple[str, str]:
    """
    Return (reason, message) for a motor-joint target.

    ('', '') when it is finite, within the joint limits and the parallelogram range
    (joint2 - joint5), else the reason and a message naming the joint and the value.
    """
    reason, message = check_limits(desc, _vec(q_goal, 'q_goal'))
    if reason:
        return reason, f'target: {message}'
    return REASON_OK, ''


PSI_WEIGHTS = np.array([0.0, 1.0, -1.0, 0.0])   # psi = joint2 - joint5 = PSI_WEIGHTS . q
PATH_WEIGHTS = np.vstack((np.eye(N), PSI_WEIGHTS))   # what check_path bounds: q_i and psi


def linear_range(plan: Plan, w: ArrayLike,
                 dt_s: float = PATH_CHECK_DT_S) -> Tuple[float, float, float, float]:
    """
    Return (min, max, t_min, t_max) of w . q(t) over the plan.

    The plan's own (exact) range when it has one, else its values at its knots (a SampledPlan's
    t) and every dt_s, evaluated PATH_CHECK_CHUNK samples at a time (bounded memory).
    """
    if hasattr(plan, 'linear_range'):
        return plan.linear_range(w)
    lo, hi, t_lo, t_hi = _sampled_ranges(plan, np.atleast_2d(np.asarray(w, dtype=float)), dt_s)
    return float(lo[0]), float(hi[0]), float(t_lo[0]), float(t_hi[0])


def _sampled_ranges(plan, W: np.ndarray, dt_s: float):
    """
    Return (min, max, t_min, t_max), each (m,), of W q(t) over a plan's samples.

    One pass over the sample times of `_check_times` for all rows of W (m, 4): the plan is
    evaluated once per time, not once per row. A first minimum (maximum) is kept on ties.
    """
    m = W.shape[0]
    lo, hi = np.full(m, math.inf), np.full(m, -math.inf)
    t_lo, t_hi = np.zeros(m), np.zeros(m)
    for t in _check_times(plan, dt_s):
        y = plan.sample_arrays(t)[0] @ W.T            # (n, m)
        i, k = np.argmin(y, axis=0), np.argmax(y, axis=0)
        cols = np.arange(m)
        y_lo, y_hi = y[i, cols], y[k, cols]
        better_lo, better_hi = y_lo < lo, y_hi > hi
        lo, t_lo = np.where(better_lo, y_lo, lo), np.where(better_lo, t[i], t_lo)
        hi, t_hi = np.where(better_hi, y_hi, hi), np.where(better_hi, t[k], t_hi)
    return lo, hi, t_lo, t_hi


def _check_times(plan, dt_s):
    """Chunks of at most PATH_CHECK_CHUNK times: the plan's knots, a dt_s grid, the end."""
    knots = np.asarray(getattr(plan, 't', ()), dtype=float)
    for i in range(0, knots.size, PATH_CHECK_CHUNK):
        yield knots[i:i + PATH_CHECK_CHUNK]
    n = int(math.floor(plan.duration_s / dt_s)) + 1
    for k0 in range(0, n, PATH_CHECK_CHUNK):
        yield np.arange(k0, min(n, k0 + PATH_CHECK_CHUNK)) * dt_s
    yield np.array([plan.duration_s])


def check_path(desc: RobotDescription, plan: Plan,
               dt_s: float = PATH_CHECK_DT_S) -> Tuple[str, str]:
    """
    Return (reason, message) if the plan leaves the joint limits or the parallelogram range.

    Anywhere on its way: each joint's and psi's range over the plan (:func:`linear_range`:
    exact for quintic and ruckig plans, in O(1) memory whatever the duration).
    """
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    if hasattr(plan, 'linear_ranges'):       # all five ranges in one pass
        ranges = [tuple(r) for r in np.array(plan.linear_ranges(PATH_WEIGHTS)).T.tolist()]
    elif hasattr(plan, 'linear_range'):
        ranges = [linear_range(plan, w, dt_s) for w in PATH_WEIGHTS]
    else:                                    # sampled: one pass over the samples for all five
        ranges = [tuple(r) for r in
                  np.array(_sampled_ranges(plan, PATH_WEIGHTS, dt_s)).T.tolist()]
    for i, joint in enumerate(MOTOR_JOINTS):
        qmin, qmax, _, _ = ranges[i]
        if qmin < lo[i] - LIMIT_TOL_RAD or qmax > hi[i] + LIMIT_TOL_RAD:
            value = float(qmin if qmin < lo[i] - LIMIT_TOL_RAD else qmax)
            value, low, high = format_outside(value, lo[i], hi[i])
            return REASON_JOINT_LIMITS, (f'path: {joint} reaches {value} outside its limits '
                                         f'[{low}, {high}]')
    pmin, pmax = desc.parallelogram_range
    psi_lo, psi_hi, t_lo, t_hi = ranges[N]
    if psi_lo < pmin - LIMIT_TOL_RAD or psi_hi > pmax + LIMIT_TOL_RAD:
        value, t = (psi_lo, t_lo) if psi_lo < pmin - LIMIT_TOL_RAD else (psi_hi, t_hi)
        value, low, high = format_outside(value, pmin, pmax)
        return REASON_PARALLELOGRAM, (f'path: parallelogram angle joint2 - joint5 reaches '
                                      f'{value} at t = {t:.3f} s, outside [{low}, {high}]')
    return REASON_OK, ''


def longest_move_s(desc: RobotDescription) -> float:
    """
    Return the duration at speed scale 1 of the longest rest-to-rest move inside the joint box.

    Each joint over its whole range, the slower of the quintic and the jerk-limited profile.
    """
    limits = KinematicLimits.from_description(desc)
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    t_q = quintic_min_duration(hi - lo, limits)
    res = plan_jerk_limited(MotionState.at_rest(lo), hi, limits)
    return max(t_q, res.plan.duration_s if res.success else 0.0)


def min_speed_scale(desc: RobotDescription, max_duration_s: float = MAX_DURATION_S) -> float:
    """
    Return the smallest speed scale a move may ask.

    The one at which the longest move inside the joint box (:func:`longest_move_s`) takes
    max_duration_s (a move at scale s lasts 1/s as long as at scale 1).
    """
    return min(1.0, longest_move_s(desc) / float(max_duration_s))


def plan_quintic(q_start: ArrayLike, q_goal: ArrayLike, limits: KinematicLimits,
                 duration_s: Optional[float] = None) -> PlanResult:
    """
    Rest-to-rest quintic.

    duration_s None (or 0): the shortest within the limits; else that duration, refused
    (REASON_DURATION) if it needs more than the velocity or acceleration limits allow.
    """
    q_start, q_goal = _vec(q_start, 'q_start'), _vec(q_goal, 'q_goal')
    for name, v in (('q_start', q_start), ('q_goal', q_goal)):
        message = bad_value_message(name, v, ANGLE_BOUND_RAD, 'rad')
        if message:
            return _fail(REASON_INVALID_INPUT, message)
    t_min = quintic_min_duration(q_goal - q_start, limits)
    if duration_s is None or duration_s == 0.0:
        return PlanResult(True, REASON_OK, '', QuinticPlan(q_start, q_goal, t_min))
    T = float(duration_s)
    if not math.isfinite(T) or T < 0.0:
        return _fail(REASON_INVALID_INPUT, f'duration: {T!r} s must be finite and >= 0')
    plan = QuinticPlan(q_start, q_goal, T)
    if T < t_min * (1.0 - 1e-12):
        v, a, _ = plan.peaks()
        for peak, limit, what, unit in ((v, limits.velocity, 'velocity', 'rad/s'),
                                        (a, limits.acceleration, 'acceleration', 'rad/s^2')):
            for i, joint in enumerate(MOTOR_JOINTS):
                if peak[i] > limit[i] * (1.0 + 1e-12):
                    return _fail(REASON_DURATION, (
                        f'duration: {T:.6g} s too short: {joint} would peak at {peak[i]:.6g} '
                        f'{unit} > {what} limit {limit[i]:.6g} {unit} (shortest quintic '
                        f'{t_min:.6g} s)'))
    return PlanResult(True, REASON_OK, '', plan)


def plan_jerk_limited(start: MotionState, q_goal: ArrayLike, limits: KinematicLimits,
                      minimum_duration_s: Optional[float] = None) -> PlanResult:
    """
    Plan with ruckig from `start` (any q, qd, qdd) to rest at q_goal, time-synchronized.

    With minimum_duration_s the move is stretched to at least that long. ruckig's errors (its
    RuntimeError / RuckigError on invalid input, or an error Result) come back as REASON_PLANNER
    with ruckig's message.
    """
    q_goal = _vec(q_goal, 'q_goal')
    for name, v, bound, unit in (('start.q', start.q, ANGLE_BOUND_RAD, 'rad'),
                                 ('start.qd', start.qd, MAGNITUDE_BOUND, 'rad/s'),
                                 ('start.qdd', start.qdd, MAGNITUDE_BOUND, 'rad/s^2'),
                                 ('q_goal', q_goal, ANGLE_BOUND_RAD, 'rad')):
        message = bad_value_message(name, _vec(v, name), bound, unit)
        if message:
            return _fail(REASON_INVALID_INPUT, message)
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


def plan_move(desc: RobotDescription, start: MotionState, q_goal: ArrayLike,
              profile: str = PROFILE_QUINTIC, speed_scale: float = 1.0,
              duration_s: Optional[float] = None, max_duration_s: float = MAX_DURATION_S,
              lowest_speed_scale: float = 0.0) -> PlanResult:
    """
    Validate and plan a move of the motor joints from `start` to rest at q_goal.

    profile: 'quintic' or 'jerk_limited'; speed_scale in (0, 1] (and >= lowest_speed_scale,
    see min_speed_scale) scales the limits (module docstring); duration_s None/0 = shortest
    within the limits, at most max_duration_s (<= RUCKIG_MAX_DURATION_S), like the planned
    move. A quintic is rest to rest: if `start` is moving (a preemption), the move is planned
    jerk-limited from `start` instead (with duration_s as its minimum duration), and the
    message says so. The whole path is checked against the joint limits and the
    parallelogram range, in time and memory independent of the duration.
    """
    if profile not in PROFILES:
        return _fail(REASON_UNKNOWN_PROFILE,
                     f'profile: unknown {profile!r} (expected one of {", ".join(PROFILES)})')
    max_duration_s = min(float(max_duration_s), RUCKIG_MAX_DURATION_S)
    msg = validate_speed_scale(speed_scale, lowest_speed_scale) or \
        validate_duration(duration_s, max_duration_s)
    if msg:
        return _fail(REASON_INVALID_INPUT, msg)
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
        if not start.is_at_rest():
            # taking over a moving state: the full jerk limit. With v, a of one sign the
            # velocity still grows by a^2 / (2 j) while a is brought to 0; the running plan
            # kept v + a^2 / (2 j_old) within its limit, so any j >= j_old stays within it,
            # a scaled-down jerk (s^3 j) would overshoot the velocity limit
            limits = KinematicLimits(limits.velocity, limits.acceleration,
                                     KinematicLimits.from_description(desc).jerk)
        res = plan_jerk_limited(start, q_goal, limits, duration_s or None)
    if not res.success:
        return res
    if res.plan.duration_s > max_duration_s:
        return _fail(REASON_TOO_LONG, (
            f'speed_scale: {float(speed_scale)!r} makes this move last '
            f'{res.plan.duration_s:.6g} s, longer than the longest allowed, '
            f'{max_duration_s:g} s'))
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
        # its first line says what failed; the rest repeats the whole input
        return None, f'ruckig: {str(exc).strip().splitlines()[0].strip()}'
    except ValueError as exc:
        # an error code the binding's Result enum lacks (-101: ErrorTrajectoryDuration, a
        # trajectory longer than ruckig's numerical range, RUCKIG_MAX_DURATION_S)
        return None, f'ruckig: {exc} (a trajectory longer than ruckig can compute?)'
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        return None, f'ruckig: {result.name}'
    return traj, ''


def stop_plan(start: MotionState, limits: KinematicLimits) -> Optional[PlanResult]:
    """
    Bring a moving state to rest as fast as the limits allow (each joint on its own).

    Ruckig's velocity interface with target velocity 0. The plan's q_goal is where it stops.
    """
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
    return PlanResult(True, REASON_OK, '', RuckigPlan(start, np.array(q_end), traj))
