"""
Time-optimal parameterisation of a joint-space path under the drives' torque limits.

TOPP-RA (Pham & Pham, T-RO 2018), our implementation: a path q(s) of the motor joints
(:class:`GeometricPath`, s strictly increasing on a grid s_0 .. s_N) is timed by the squared
path speed x = sd^2 at the gridpoints and a constant path acceleration u = sdd on each interval
(x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i). The motor torques along the path are exactly

    tau(s, sd, sdd) = a(s) sdd + b(s) sd^2 + c(s) + f(s) sd

with a = M q', b = M q'' + C(q, q') q', c = g(q) + Fs sign(q'), f = Fv q': read off
``robot.motor_torques`` at (qd, qdd) = (0, q') and (q', q'') (no friction) minus the static
torque at (0, 0); Coulomb friction through sign(dq/ds), since sd > 0 on the way. Viscous
friction (linear in sd, not in x) is handled exactly by iteration: each pass replaces f sd by a
linear bound in x that holds for every x (the tangent of sqrt at the previous pass's speed
where the term can only hurt, the chord from 0 to the velocity bound where it helps), so each
pass is feasible and the last is exact at its own solution (a convex-concave procedure).

Constraints are written at both ends of every interval with that interval's u (TOPP-RA's
"interpolation" discretisation): each is a half-plane in (x_i, x_{i+1}), and the per-gridpoint
two-variable LPs of the backward pass (controllable sets K_i) and of the greedy forward pass
have closed forms by eliminating x_{i+1} (Fourier-Motzkin; module notes in docs/time-optimal.md).

Torque rate: the piecewise-constant sdd of TOPP-RA is smoothed by a moving average of width
T_f over s(t) (a causal box filter, which adds T_f to the duration): the path jerk becomes
(sdd(t) - sdd(t - T_f)) / T_f, so each motor's torque rate is bounded by choosing T_f from
its ``torque_rate_limit_nm_s``. Averaging keeps the torques within the constraint set up to
the coefficients' variation over the window; every plan is then checked densely (motor_torques
at PLAN_CHECK_RATE_HZ on the final samples, torque and torque rate) and re-planned with the
offending motor's bound tightened until it has no violation.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .description import ANGLE_BOUND_RAD, MAGNITUDE_BOUND, MOTOR_JOINTS
from .geometry import bad_value_message
from .limits import check_limits, REASON_INVALID_INPUT, within_limits
from .trajectory import (KinematicLimits, PlanResult, PROFILE_QUINTIC, QuinticHermite,
                         REASON_OK, SampledPlan, validate_speed_scale)

PROFILE_TIME_OPTIMAL = 'time_optimal'
REASON_STATIC_TORQUE = 'static_torque'       # a motor cannot hold the arm somewhere on the path
REASON_INFEASIBLE = 'path_infeasible'        # no speed profile within the limits (or sd_start)

N = len(MOTOR_JOINTS)
DEFAULT_GRID_POINTS = 101      # straight_path / path_through grid (docs/time-optimal.md)
# torque_margin until the config carries it (issue 11, the torque-check helper adds
# `torque_margin` to the description): the feedback's share of the peak torque
DEFAULT_TORQUE_MARGIN = 0.9
VISCOUS_PASSES = 2             # passes of the viscous-friction iteration
SD_FLOOR_FRACTION = 0.05       # tangent points of the viscous bound >= this x the speed bound
X_CAP = 1e12                   # (rad/s)^2 cap of x where nothing bounds the path speed
PLAN_DT_S = 2e-3               # knots of the returned SampledPlan
PLAN_CHECK_RATE_HZ = 1000.0    # dense torque check of the final plan (>= 1 kHz)
MAX_REPLANS = 6                # tightening rounds after a dense-check violation
TIGHTEN = 1.0 - 2e-3           # ... each sets the bound to limit^2 / peak x this
FILTER_WIDTH_GROWTH = 1.25     # torque-rate over the bound: widen the filter by at least this


@dataclass(frozen=True)
class GeometricPath:
    """A joint-space path q(s) of the motor joints, MOTOR_JOINTS order, sampled on s."""

    s: np.ndarray             # (K,) strictly increasing, s[0] = 0
    q: np.ndarray             # (K, 4) MOTOR_JOINTS order
    dq: np.ndarray            # (K, 4) dq/ds
    ddq: np.ndarray           # (K, 4) d2q/ds2


def straight_path(q_start: ArrayLike, q_goal: ArrayLike,
                  n: int = DEFAULT_GRID_POINTS) -> GeometricPath:
    """Return the straight joint-space segment, s = joint-space arc length (rad), n points."""
    q0, q1 = (np.asarray(x, dtype=float).reshape(N) for x in (q_start, q_goal))
    d = q1 - q0
    length = float(np.linalg.norm(d))
    n = max(int(n), 2)
    if length == 0.0:          # a path that does not move: s in [0, 1], dq = 0
        s = np.linspace(0.0, 1.0, n)
        return GeometricPath(s, np.tile(q0, (n, 1)), np.zeros((n, N)), np.zeros((n, N)))
    s = np.linspace(0.0, length, n)
    u = d / length
    return GeometricPath(s, q0 + s[:, None] * u, np.tile(u, (n, 1)), np.zeros((n, N)))


def path_through(q_points: ArrayLike, n: Optional[int] = None) -> GeometricPath:
    """
    Return a C2 path through the points (M, 4): a natural cubic spline in chord length.

    s is the cumulative chord length (rad) of the points; the spline is sampled on n points
    (default DEFAULT_GRID_POINTS per segment, at most 2000) that include every given point.
    Repeated consecutive points are dropped.
    """
    p = np.asarray(q_points, dtype=float)
    if p.ndim != 2 or p.shape[1] != N or p.shape[0] < 2:
        raise ValueError(f'q_points: expected shape (M >= 2, {N}), got {p.shape}')
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 0.0])
    p = p[keep]
    if p.shape[0] < 2:
        return straight_path(p[0], p[0], n or DEFAULT_GRID_POINTS)
    if p.shape[0] == 2:
        return straight_path(p[0], p[1], n or DEFAULT_GRID_POINTS)
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    m = _natural_spline_moments(knots, p)
    segments = p.shape[0] - 1
    n = int(n) if n else min(2000, (DEFAULT_GRID_POINTS - 1) * segments + 1)
    per = max(1, (n - 1) // segments)
    s = np.concatenate([np.linspace(knots[k], knots[k + 1], per + 1)[:-1]
                        for k in range(segments)] + [knots[-1:]])
    i = np.clip(np.searchsorted(knots, s, side='right') - 1, 0, segments - 1)
    h = (knots[1:] - knots[:-1])[i][:, None]
    a = (knots[i + 1][:, None] - s[:, None]) / h
    b = 1.0 - a
    m0, m1, y0, y1 = m[i], m[i + 1], p[i], p[i + 1]
    q = a * y0 + b * y1 + ((a ** 3 - a) * m0 + (b ** 3 - b) * m1) * h * h / 6.0
    dq = (y1 - y0) / h + ((1.0 - 3.0 * a * a) * m0 + (3.0 * b * b - 1.0) * m1) * h / 6.0
    ddq = a * m0 + b * m1
    return GeometricPath(s, q, dq, ddq)


def _natural_spline_moments(x, y):
    """Second derivatives at the knots of the natural cubic spline through (x, y (M, n))."""
    m = x.size
    h = np.diff(x)
    A = np.zeros((m, m))
    r = np.zeros_like(y)
    A[0, 0] = A[-1, -1] = 1.0
    for k in range(1, m - 1):
        A[k, k - 1], A[k, k], A[k, k + 1] = h[k - 1] / 6.0, (h[k - 1] + h[k]) / 3.0, h[k] / 6.0
        r[k] = (y[k + 1] - y[k]) / h[k] - (y[k] - y[k - 1]) / h[k - 1]
    return np.linalg.solve(A, r)


# ------------------------------------------------------------------------------ validation
def validate_path(path: GeometricPath) -> str:
    """Return '' if the path's arrays have the right shapes and values, else the reason."""
    try:
        s = np.asarray(path.s, dtype=float)
        arrays = {name: np.asarray(getattr(path, name), dtype=float)
                  for name in ('q', 'dq', 'ddq')}
    except (TypeError, ValueError, AttributeError) as exc:
        return f'path: not a GeometricPath of numbers ({exc})'
    if s.ndim != 1 or s.size < 2:
        return f'path.s: expected shape (K,) with K >= 2, got {s.shape}'
    for name, a in arrays.items():
        if a.shape != (s.size, N):
            return f'path.{name}: expected shape ({s.size}, {N}) in motor order, got {a.shape}'
    message = bad_value_message('path.s', s, MAGNITUDE_BOUND, 'rad')
    if message:
        return message
    if s[0] != 0.0:
        return f'path.s: must start at 0, got s[0] = {float(s[0])!r}'
    steps = np.diff(s)
    if not np.all(steps > 0.0):
        k = int(np.argmax(~(steps > 0.0)))
        return (f'path.s: must increase strictly, got s[{k}] = {float(s[k])!r} then '
                f's[{k + 1}] = {float(s[k + 1])!r}')
    for name, bound, unit in (('q', ANGLE_BOUND_RAD, 'rad'), ('dq', MAGNITUDE_BOUND, 'rad/rad'),
                              ('ddq', MAGNITUDE_BOUND, 'rad/rad^2')):
        message = bad_value_message(f'path.{name}', arrays[name], bound, unit)
        if message:
            return message
    return ''


def _validate_rows(accel_rows, k):
    if accel_rows is None:
        return '', None
    try:
        rows = [np.asarray(x, dtype=float) for x in accel_rows]
    except (TypeError, ValueError) as exc:
        return f'accel_rows: expected (A, B, lo, hi) arrays ({exc})', None
    if len(rows) != 4:
        return f'accel_rows: expected 4 arrays (A, B, lo, hi), got {len(rows)}', None
    rows = [r.reshape(k, 1) if r.ndim == 1 and r.size == k else r for r in rows]
    shape = rows[0].shape
    for name, r in zip(('A', 'B', 'lo', 'hi'), rows):
        if r.ndim != 2 or r.shape[0] != k or r.shape != shape:
            return (f'accel_rows.{name}: expected shape ({k}, m) like accel_rows.A '
                    f'{shape}, got {r.shape}'), None
    for name, r in zip(('A', 'B'), rows[:2]):
        message = bad_value_message(f'accel_rows.{name}', r, MAGNITUDE_BOUND, '')
        if message:
            return message, None
    lo, hi = rows[2], rows[3]
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
        return 'accel_rows: lo and hi must not be NaN (use -inf / inf for no bound)', None
    if np.any(lo > hi):
        i, j = np.argwhere(lo > hi)[0]
        return (f'accel_rows: lo[{i}, {j}] = {float(lo[i, j])!r} > hi[{i}, {j}] = '
                f'{float(hi[i, j])!r}'), None
    return '', rows


def _fail(reason, message):
    return PlanResult(False, reason, message, None)


# ------------------------------------------------------------------------------ dynamics
def path_dynamics(robot, path: GeometricPath) -> Tuple[np.ndarray, ...]:
    """
    Return (a, b, c, f), each (K, 4): tau = a sdd + b sd^2 + c + f sd along the path.

    a = motor_torques(q, 0, q') - g, b = motor_torques(q, q', q'') - g (both without
    friction), g = motor_torques(q, 0, 0); c = g + Fs sign(q'), f = Fv q' (sd > 0).
    """
    q, dq, ddq = path.q, path.dq, path.ddq
    zero = np.zeros_like(q)
    mt = robot.motor_torques
    g = mt(q, zero, zero, include_friction=False)
    a = mt(q, zero, dq, include_friction=False) - g
    b = mt(q, dq, ddq, include_friction=False) - g
    dyn = robot.dynamics
    return a, b, g + dyn.Fs * np.sign(dq), dyn.Fv * dq


def torque_limits(robot, torque_margin: Optional[float] = None) -> np.ndarray:
    """Each motor's bound (N.m): design.drives peak_torque_nm x torque_margin."""
    if torque_margin is None:
        # the description's torque_margin once the config carries it (issue 11)
        torque_margin = getattr(robot.description, 'torque_margin', DEFAULT_TORQUE_MARGIN)
    return np.asarray(robot.dynamics.peak_torque, dtype=float) * float(torque_margin)


def torque_rate_limits(robot) -> np.ndarray:
    """Each drive's torque_rate_limit_nm_s (N.m/s), inf where the config gives none."""
    drives = robot.inertial_model.drives
    return np.array([float(getattr(drives[j], 'torque_rate_limit_nm_s', None) or math.inf)
                     for j in MOTOR_JOINTS])


# ------------------------------------------------------------------------------ TOPP-RA
def _gridpoint_rows(a, b, c, f, limit, sd0, sd_ub, extra):
    """
    One-sided rows A u + B x <= H per gridpoint (K, R) with the viscous term linearised.

    Torque rows (upper and lower per motor) and `extra` rows (A, B, lo, hi).
    """
    A = [a, -a]
    B = [b.copy(), -b]
    H = [limit - c, limit + c]
    F = [f, -f]
    sd0 = sd0[:, None]
    sd_ub = sd_ub[:, None]
    for k in range(2):
        pos = F[k] >= 0.0
        with np.errstate(divide='ignore', invalid='ignore'):
            B[k] = B[k] + np.where(pos, F[k] / (2.0 * sd0), F[k] / sd_ub)
            H[k] = H[k] - np.where(pos, F[k] * sd0 / 2.0, 0.0)
    if extra is not None:
        ea, eb, lo, hi = extra
        up, dn = np.isfinite(hi), np.isfinite(lo)
        A += [np.where(up, ea, 0.0), np.where(dn, -ea, 0.0)]
        B += [np.where(up, eb, 0.0), np.where(dn, -eb, 0.0)]
        H += [np.where(up, hi, 1.0), np.where(dn, -lo, 1.0)]
    return np.hstack(A), np.hstack(B), np.hstack(H)


def _interval_rows(A, B, H, ds):
    """
    Rows alpha x_i + beta x_{i+1} <= h per interval (N, 2R): both ends, u = (y - x) / (2 ds).

    Row at i:   A_i u + B_i x <= H_i  ->  alpha = B_i - A_i / (2 ds), beta = A_i / (2 ds)
    row at i+1: A_j u + B_j y <= H_j  ->  alpha = -A_j / (2 ds), beta = A_j / (2 ds) + B_j
    """
    w = 1.0 / (2.0 * ds)[:, None]
    a0, a1 = A[:-1] * w, A[1:] * w
    alpha = np.hstack([B[:-1] - a0, -a1])
    beta = np.hstack([a0, a1 + B[1:]])
    return alpha, beta, np.hstack([H[:-1], H[1:]])


def _pair_bounds(alpha, beta, h):
    """
    Return (lo, hi) (N,) on x_i from every pair of rows with x_{i+1} eliminated.

    A row with beta <= 0 (a lower bound on y) times beta_q >= 0 plus a row with beta >= 0
    times -beta_p >= 0: (beta_q alpha_p - beta_p alpha_q) x <= beta_q h_p - beta_p h_q.
    """
    ap, bp, hp = alpha[:, :, None], beta[:, :, None], h[:, :, None]
    aq, bq, hq = alpha[:, None, :], beta[:, None, :], h[:, None, :]
    valid = (bp <= 0.0) & (bq >= 0.0)
    gam = np.where(valid, bq * ap - bp * aq, 0.0)
    dlt = np.where(valid, bq * hp - bp * hq, 0.0)
    return _x_interval(gam.reshape(gam.shape[0], -1), dlt.reshape(dlt.shape[0], -1))


def _x_interval(gam, dlt):
    """Interval {x : gam x <= dlt for every column}, row-wise; lo > hi when empty."""
    with np.errstate(divide='ignore', invalid='ignore'):
        r = dlt / gam
    hi = np.min(np.where(gam > 0.0, r, np.inf), axis=-1)
    lo = np.max(np.where(gam < 0.0, r, -np.inf), axis=-1)
    bad = np.any((gam == 0.0) & (dlt < 0.0), axis=-1)
    return np.where(bad, np.inf, lo), np.where(bad, -np.inf, hi)


@dataclass(frozen=True)
class _Profile:
    ok: bool
    x: np.ndarray             # (K,) sd^2 at the gridpoints
    u: np.ndarray             # (K-1,) sdd per interval
    fail_index: int = -1      # first gridpoint whose controllable set is empty
    k0_max: float = 0.0       # largest x at s = 0 from which the path can be completed


def _topp_ra(alpha, beta, h, x_ub, x_start):
    """Backward pass (controllable sets), then the greedy forward pass."""
    n = alpha.shape[0]
    pair_lo, pair_hi = _pair_bounds(alpha, beta, h)
    lo = np.maximum(pair_lo, 0.0)
    hi = np.minimum(pair_hi, x_ub[:-1])
    kmin = np.zeros(n + 1)
    kmax = np.zeros(n + 1)
    al, be, hh = alpha.tolist(), beta.tolist(), h.tolist()
    lo_l, hi_l = lo.tolist(), hi.tolist()
    y_lo = y_hi = 0.0
    for i in range(n - 1, -1, -1):
        x_lo, x_hi = lo_l[i], hi_l[i]
        for ar, br, hr in zip(al[i], be[i], hh[i]):
            r = hr - (br * y_lo if br >= 0.0 else br * y_hi)
            if ar > 0.0:
                v = r / ar
                if v < x_hi:
                    x_hi = v
            elif ar < 0.0:
                v = r / ar
                if v > x_lo:
                    x_lo = v
            elif r < 0.0:
                x_hi = -1.0
        if x_lo > x_hi * (1.0 + 1e-12) + 1e-12:
            return _Profile(False, kmin, np.zeros(n), fail_index=i)
        x_lo = min(x_lo, x_hi)
        kmin[i], kmax[i] = x_lo, x_hi
        y_lo, y_hi = x_lo, x_hi
    if x_start > kmax[0] * (1.0 + 1e-9) + 1e-12:
        return _Profile(False, kmin, np.zeros(n), fail_index=-1, k0_max=float(kmax[0]))
    x = np.empty(n + 1)
    xi = max(min(x_start, kmax[0]), kmin[0])
    x[0] = xi
    kmin_l, kmax_l = kmin.tolist(), kmax.tolist()
    for i in range(n):
        y_hi, y_lo = kmax_l[i + 1], kmin_l[i + 1]
        for ar, br, hr in zip(al[i], be[i], hh[i]):
            if br > 0.0:
                v = (hr - ar * xi) / br
                if v < y_hi:
                    y_hi = v
            elif br < 0.0:
                v = (hr - ar * xi) / br
                if v > y_lo:
                    y_lo = v
        # the largest admissible x_{i+1}; y_hi < y_lo only by rounding (x_i is controllable)
        xi = max(y_hi, y_lo)
        x[i + 1] = xi
    x[-1] = 0.0
    return _Profile(True, x, np.zeros(n), k0_max=float(kmax[0]))


def _velocity_bound(path, velocity, sd_max):
    """x_ub (K,): (v_j / |q'_j|)^2 over the joints and sd_max^2, capped at X_CAP."""
    with np.errstate(divide='ignore'):
        sd = np.min(np.where(np.abs(path.dq) > 0.0, velocity / np.abs(path.dq), np.inf), axis=1)
    if sd_max is not None:
        sd = np.minimum(sd, sd_max)
    return np.minimum(sd * sd, X_CAP)


# ------------------------------------------------------------------------------ time domain
class _TimeLaw:
    """s(t) of the TOPP-RA profile (piecewise quadratic) with its integral, extended in time."""

    def __init__(self, s, x, u, s_pre, sd_pre):
        sd = np.sqrt(np.maximum(x, 0.0))
        ds = np.diff(s)
        with np.errstate(divide='ignore'):
            dt = 2.0 * ds / (sd[:-1] + sd[1:])
        self.t = np.concatenate([[0.0], np.cumsum(dt)])
        self.s, self.sd, self.u = s, sd, u
        # integral of s over each interval
        self.S1 = np.concatenate([[0.0], np.cumsum(s[:-1] * dt + sd[:-1] * dt ** 2 / 2.0
                                                   + u * dt ** 3 / 6.0)])
        self.duration = float(self.t[-1])
        self.s_pre, self.sd_pre = s_pre, sd_pre   # t < 0: s = s_pre + sd_pre t

    def __call__(self, t):
        """(S1, s, sd) at times t (any real): S1 = integral of s from 0."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.t, t, side='right') - 1, 0, self.u.size - 1)
        tau = t - self.t[i]
        s0, v0, a = self.s[i], self.sd[i], self.u[i]
        s = s0 + v0 * tau + a * tau * tau / 2.0
        v = v0 + a * tau
        S1 = self.S1[i] + s0 * tau + v0 * tau * tau / 2.0 + a * tau ** 3 / 6.0
        before, after = t < 0.0, t > self.duration
        s = np.where(before, self.s_pre + self.sd_pre * t, s)
        v = np.where(before, self.sd_pre, v)
        S1 = np.where(before, self.s_pre * t + self.sd_pre * t * t / 2.0, S1)
        T, S = self.duration, self.s[-1]
        s = np.where(after, S, s)
        v = np.where(after, 0.0, v)
        S1 = np.where(after, self.S1[-1] + S * (t - T), S1)
        return S1, s, v


def _filtered(law, width, t):
    """s, sd, sdd at t of the law averaged over [t - width, t] (width 0: the law itself)."""
    S1, s, v = law(t)
    if width <= 0.0:
        i = np.clip(np.searchsorted(law.t, t, side='right') - 1, 0, law.u.size - 1)
        a = np.where((t < 0.0) | (t > law.duration), 0.0, law.u[i])
        return s, v, a
    S1d, sdl, vd = law(t - width)
    return (S1 - S1d) / width, (s - sdl) / width, (v - vd) / width


def _samples(law, width, spline, dt_s):
    """Knots (t, q, qd, qdd) of the plan: every dt_s and the end (at rest)."""
    T = law.duration + width
    k = int(math.ceil(T / dt_s - 1e-9))
    t = np.linspace(0.0, T, max(k, 1) + 1)
    s, sd, sdd = _filtered(law, width, t)
    q, dq, ddq = spline(s)
    qd = dq * sd[:, None]
    qdd = dq * sdd[:, None] + ddq * (sd * sd)[:, None]
    qd[-1] = 0.0
    qdd[-1] = 0.0
    return t, q, qd, qdd


# ------------------------------------------------------------------------------ the planner
@dataclass(frozen=True)
class DenseCheck:
    """Peaks of the final plan at PLAN_CHECK_RATE_HZ: |tau| and |dtau/dt| per motor."""

    peak_torque_nm: np.ndarray      # (4,)
    peak_rate_nm_s: np.ndarray      # (4,) finite differences between samples, Coulomb removed
    t_peak_s: np.ndarray            # (4,) where |tau| peaks


def dense_check(robot, plan, rate_hz: float = PLAN_CHECK_RATE_HZ) -> DenseCheck:
    """Evaluate motor_torques along the sampled plan (batch) at rate_hz and at its knots."""
    T = plan.duration_s
    n = int(math.ceil(T * rate_hz))
    t = np.union1d(np.linspace(0.0, T, n + 1), plan.t)
    q, qd, qdd = plan.sample_arrays(t)
    tau = robot.motor_torques(q, qd, qdd)
    peak = np.max(np.abs(tau), axis=0)
    t_peak = t[np.argmax(np.abs(tau), axis=0)]
    # the rate of the commanded torque without the Coulomb step at a joint's start / stop
    smooth = tau - robot.dynamics.Fs * np.sign(qd)
    rate = np.max(np.abs(np.diff(smooth, axis=0)) / np.diff(t)[:, None], axis=0)
    return DenseCheck(peak, rate, t_peak)


def parameterize_path(robot, path: GeometricPath, *, speed_scale: float = 1.0,
                      torque_margin: Optional[float] = None,
                      respect_kinematic_limits: bool = False,
                      sd_max: Optional[ArrayLike] = None,
                      accel_rows: Optional[Sequence[ArrayLike]] = None,
                      sd_start: float = 0.0,
                      torque_rate_limit: bool = True) -> PlanResult:
    """
    Time-optimal timing of `path` under the motor torque and joint velocity limits.

    Returns a trajectory.PlanResult whose plan is a SampledPlan ending at rest at the path's
    end. torque_margin: fraction of each drive's peak_torque_nm allowed (default: the
    description's torque_margin, else DEFAULT_TORQUE_MARGIN). respect_kinematic_limits adds
    the configured acceleration and jerk limits. sd_max (K,): an extra bound on ds/dt per
    gridpoint; accel_rows (A, B, lo, hi), each (K, m): lo <= A sdd + B sd^2 <= hi per
    gridpoint. sd_start: the path speed at s = 0 (a path started while moving, > 0). A speed
    scale s < 1 stretches the time-optimal plan by 1/s (velocities x s, accelerations x s^2).
    """
    message = validate_path(path)
    if message:
        return _fail(REASON_INVALID_INPUT, message)
    message = validate_speed_scale(speed_scale)
    if message:
        return _fail(REASON_INVALID_INPUT, message)
    k = path.s.size
    try:
        sd_start = float(sd_start)
    except (TypeError, ValueError):
        return _fail(REASON_INVALID_INPUT, f'sd_start: expected a number >= 0, got {sd_start!r}')
    if not (0.0 <= sd_start <= MAGNITUDE_BOUND):
        return _fail(REASON_INVALID_INPUT, f'sd_start: {sd_start!r} is not in [0, '
                                           f'{MAGNITUDE_BOUND:g}]')
    if torque_margin is not None:
        try:
            torque_margin = float(torque_margin)
        except (TypeError, ValueError):
            torque_margin = math.nan
        if not 0.0 < torque_margin <= 1.0:
            return _fail(REASON_INVALID_INPUT, f'torque_margin: {torque_margin!r} is not in '
                                               f'(0, 1]')
    if sd_max is not None:
        sd_max = np.asarray(sd_max, dtype=float)
        if sd_max.shape != (k,):
            return _fail(REASON_INVALID_INPUT, f'sd_max: expected shape ({k},), got '
                                               f'{sd_max.shape}')
        if np.any(np.isnan(sd_max)) or np.any(sd_max < 0.0):
            i = int(np.argmax(np.isnan(sd_max) | (sd_max < 0.0)))
            return _fail(REASON_INVALID_INPUT, f'sd_max[{i}]: {float(sd_max[i])!r} must be '
                                               f'>= 0')
    message, extra = _validate_rows(accel_rows, k)
    if message:
        return _fail(REASON_INVALID_INPUT, message)
    path = GeometricPath(*(np.asarray(getattr(path, f), dtype=float)
                           for f in ('s', 'q', 'dq', 'ddq')))
    inside = within_limits(robot.description, path.q)
    if not np.all(inside):
        i = int(np.argmin(inside))
        reason, message = check_limits(robot.description, path.q[i])
        return _fail(reason, f'path.q[{i}] (s = {float(path.s[i]):.6g}): {message}')
    scale = float(speed_scale)
    return _plan(robot, path, scale, torque_limits(robot, torque_margin),
                 bool(respect_kinematic_limits), sd_max, extra, sd_start / scale,
                 bool(torque_rate_limit))


def _static_failure(robot, path, limit):
    """Return the failure at the first gridpoint where a motor cannot hold the arm, or None."""
    zero = np.zeros_like(path.q)
    g = robot.motor_torques(path.q, zero, zero, include_friction=False)
    creep = g + robot.dynamics.Fs * np.sign(path.dq)
    creeping = 'move at creeping speed (gravity + Coulomb friction)'
    for what, tau in (('hold the arm at rest', g), (creeping, creep)):
        over = np.abs(tau) > limit
        if over.any():
            i, j = (int(v) for v in np.argwhere(over)[0])
            return _fail(REASON_STATIC_TORQUE, (
                f'static torque: {MOTOR_JOINTS[j]} needs {float(tau[i, j]):.4g} N.m to {what} '
                f'at s = {float(path.s[i]):.6g} (q = {np.round(path.q[i], 4).tolist()} rad), '
                f'limit {float(limit[j]):.4g} N.m'))
    return None


def _plan(robot, path, scale, limit, kinematic, sd_max, extra, sd_start, rate_limited):
    failure = _static_failure(robot, path, limit)
    if failure is not None:
        return failure
    desc = robot.description
    klim = KinematicLimits.from_description(desc)
    rate_limit = torque_rate_limits(robot) if rate_limited else np.full(N, math.inf)
    s_pre, sd_pre = 0.0, sd_start
    spline = QuinticHermite(path.s, path.q, path.dq, path.ddq)
    if not np.any(path.dq):
        q = path.q[[0, -1]]
        return PlanResult(True, REASON_OK, 'path does not move: a hold of one knot interval',
                          SampledPlan([0.0, PLAN_DT_S], q, np.zeros((2, N)), np.zeros((2, N)),
                                      profile=PROFILE_TIME_OPTIMAL))
    a, b, c, f = path_dynamics(robot, path)
    x_ub = _velocity_bound(path, klim.velocity, sd_max)
    rows = extra
    if kinematic:
        acc = klim.acceleration
        lo, hi = np.broadcast_to(-acc, path.q.shape), np.broadcast_to(acc, path.q.shape)
        kin = (path.dq, path.ddq, lo, hi)
        rows = kin if rows is None else tuple(np.hstack([r, kr]) for r, kr in zip(rows, kin))
    bound = limit.copy()
    width = 0.0
    note = ''
    for attempt in range(MAX_REPLANS + 1):
        prof = _solve(path, a, b, c, f, bound, x_ub, rows, sd_start)
        if not prof.ok:
            return _infeasible(robot, path, prof, sd_start, limit, c)
        law = _TimeLaw(path.s, prof.x, prof.u, s_pre, sd_pre)
        width = max(width, _filter_width(path, prof, a, rate_limit, klim if kinematic else None))
        t, q, qd, qdd = _samples(law, width, spline, PLAN_DT_S)
        plan = SampledPlan(t / scale, q, qd * scale, qdd * scale * scale,
                           profile=PROFILE_TIME_OPTIMAL) if scale != 1.0 else \
            SampledPlan(t, q, qd, qdd, profile=PROFILE_TIME_OPTIMAL)
        check = dense_check(robot, plan)
        over = check.peak_torque_nm > limit
        rate_over = check.peak_rate_nm_s > rate_limit
        if not over.any() and not rate_over.any():
            return PlanResult(True, REASON_OK, note, plan)
        if over.any():
            bound = np.where(over, bound * limit / check.peak_torque_nm * TIGHTEN, bound)
        if rate_over.any():
            width *= max(FILTER_WIDTH_GROWTH, float(np.max(check.peak_rate_nm_s / rate_limit)))
    worst = int(np.argmax(check.peak_torque_nm / limit))
    return _fail(REASON_INFEASIBLE, (
        f'time-optimal: no plan within the limits after {MAX_REPLANS} tightening rounds: '
        f'{MOTOR_JOINTS[worst]} peaks at {float(check.peak_torque_nm[worst]):.4g} N.m, limit '
        f'{float(limit[worst]):.4g} N.m'))


def _solve(path, a, b, c, f, bound, x_ub, rows, sd_start):
    """TOPP-RA with the viscous-friction iteration (VISCOUS_PASSES passes)."""
    sd_ub = np.sqrt(x_ub)
    sd0 = sd_ub.copy()
    ds = np.diff(path.s)
    prof = None
    for _ in range(VISCOUS_PASSES):
        A, B, H = _gridpoint_rows(a, b, c, f, bound, sd0, sd_ub, rows)
        alpha, beta, h = _interval_rows(A, B, H, ds)
        prof = _topp_ra(alpha, beta, h, x_ub, sd_start * sd_start)
        if not prof.ok:
            return prof
        sd0 = np.maximum(np.sqrt(prof.x), SD_FLOOR_FRACTION * sd_ub)
    u = np.diff(prof.x) / (2.0 * ds)
    return _Profile(True, prof.x, u, k0_max=prof.k0_max)


def _filter_width(path, prof, a, rate_limit, klim):
    """
    Moving-average width T_f bounding each motor's torque rate (and the jerk if klim).

    The dominant term of dtau/dt is a (sdd(t) - sdd(t - T_f)) / T_f: T_f = max over motors
    of max|a| (max sdd - min sdd) / rate limit.
    """
    du = float(np.max(prof.u) - min(0.0, float(np.min(prof.u)))) if prof.u.size else 0.0
    du = max(du, float(np.max(prof.u)) - float(np.min(prof.u)))
    width = float(np.max(np.max(np.abs(a), axis=0) * du / rate_limit))
    if klim is not None:
        width = max(width, float(np.max(np.max(np.abs(path.dq), axis=0) * du / klim.jerk)))
    return width if math.isfinite(width) else 0.0


def _infeasible(robot, path, prof, sd_start, limit, c):
    if prof.fail_index < 0:
        return _fail(REASON_INFEASIBLE, (
            f'sd_start: {sd_start!r} (ds/dt) is above {math.sqrt(prof.k0_max):.6g}, the '
            f'fastest start from which the path can be followed within the limits'))
    i = prof.fail_index
    j = int(np.argmax(np.abs(c[i]) / limit))
    return _fail(REASON_INFEASIBLE, (
        f'path: no speed within the limits near s = {float(path.s[i]):.6g} (q = '
        f'{np.round(path.q[i], 4).tolist()} rad); {MOTOR_JOINTS[j]} needs '
        f'{float(c[i, j]):.4g} N.m there at creeping speed, limit {float(limit[j]):.4g} N.m'))


__all__ = ['GeometricPath', 'straight_path', 'path_through', 'parameterize_path',
           'path_dynamics', 'torque_limits', 'dense_check', 'PROFILE_TIME_OPTIMAL',
           'PROFILE_QUINTIC']
