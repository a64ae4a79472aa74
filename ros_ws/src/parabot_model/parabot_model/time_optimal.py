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
friction (linear in sd, not in x) is replaced by a linear bound in x that holds for every x:
the tangent of sd = sqrt(x) at a chosen speed where the term can only hurt, the chord from 0 to
the velocity bound where it helps. The first pass takes the tangent at the velocity bound, so
the bound is exact at top speed and conservative by at most Fv |q'| sd_max / 2 when slow (0.075
N.m here, 0.9 % of the bound); more passes (VISCOUS_PASSES, by iteration: each takes the
tangent at the previous pass's speed, a convex-concave procedure) converge to the exact
optimum, and each pass is feasible. One pass is the default: a second shortens moves by
about 0.1 % for twice the work (docs/time-optimal.md).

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
from .trajectory import (KinematicLimits, PlanResult, QuinticHermite, REASON_OK, SampledPlan,
                         validate_speed_scale)

PROFILE_TIME_OPTIMAL = 'time_optimal'
REASON_STATIC_TORQUE = 'static_torque'       # a motor cannot hold the arm somewhere on the path
REASON_INFEASIBLE = 'path_infeasible'        # no speed profile within the limits (or sd_start)

N = len(MOTOR_JOINTS)
DEFAULT_GRID_POINTS = 101      # straight_path / path_through grid (docs/time-optimal.md)
MIN_GRID_POINTS = 21           # a coarser path is resampled (one interval cannot start and stop)
# torque_margin until the config carries it (issue 11, the torque-check helper adds
# `torque_margin` to the description): the feedback's share of the peak torque
DEFAULT_TORQUE_MARGIN = 0.9
VISCOUS_PASSES = 1             # passes of the viscous-friction iteration (module docstring)
SD_FLOOR_FRACTION = 0.05       # tangent points of the viscous bound >= this x the speed bound
X_CAP = 1e12                   # (rad/s)^2 cap of x where nothing bounds the path speed
PLAN_DT_S = 2e-3               # knots of the returned SampledPlan (at most this far apart)
KNOT_MIN_GAP_S = 1e-6         # kinks of the filtered sdd closer than this are merged
KNOT_GRID_GAP_S = 1e-4        # and a grid knot closer than this to a kink left out
MIN_FILTER_WIDTH_S = 4e-3      # smoothing of sdd even without a torque-rate bound
# what TOPP-RA is given first, below the true limits: room for the plan's interpolation
# between its knots and for a check sampled at other instants (measured: < 2e-4 of the torque
# limit at 5 kHz, ~1e-6 of the velocity limit)
TORQUE_RESERVE = 1e-3
KINEMATIC_RESERVE = 1e-5
PLAN_CHECK_RATE_HZ = 1000.0    # dense check of every plan: >= 1 kHz (and at the kinks)
MAX_REPLANS = 6                # tightening rounds after a dense-check violation
TIGHTEN = 1.0 - 1e-4           # ... each sets the bound to bound x limit / peak x this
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
    k = q.shape[0]
    # one batch call for the three evaluations
    tau = robot.motor_torques(np.vstack([q, q, q]), np.vstack([zero, zero, dq]),
                              np.vstack([zero, dq, ddq]), include_friction=False)
    g = tau[:k]
    a = tau[k:2 * k] - g
    b = tau[2 * k:] - g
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
    One-sided rows A u + B x <= H per gridpoint (K, 2G) with the viscous term linearised.

    Columns k < G are upper bounds (torque of each motor, then the `extra` rows (A, B, lo,
    hi)), column G + k the lower bound of the same constraint (A negated).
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
        A = [np.hstack([A[0], np.where(up, ea, 0.0)]), np.hstack([A[1], np.where(dn, -ea, 0.0)])]
        B = [np.hstack([B[0], np.where(up, eb, 0.0)]), np.hstack([B[1], np.where(dn, -eb, 0.0)])]
        H = [np.hstack([H[0], np.where(up, hi, 1.0)]), np.hstack([H[1], np.where(dn, -lo, 1.0)])]
    return np.hstack(A), np.hstack(B), np.hstack(H)


def _interval_rows(A, B, H, ds):
    """
    Rows alpha x_i + beta x_{i+1} <= h per interval (N, 4G): both ends, u = (y - x) / (2 ds).

    Row at i:   A_i u + B_i x <= H_i  ->  alpha = B_i - A_i / (2 ds), beta = A_i / (2 ds)
    row at i+1: A_j u + B_j y <= H_j  ->  alpha = -A_j / (2 ds), beta = A_j / (2 ds) + B_j
    Columns: the upper rows of both ends, then the lower rows in the same order (pairs k and
    k + 2G bound the same quantity from both sides).
    """
    g = A.shape[1] // 2
    w = 1.0 / (2.0 * ds)[:, None]
    a0, a1 = A[:-1] * w, A[1:] * w
    alpha = B[:-1] - a0, -a1
    beta = a0, a1 + B[1:]
    h = H[:-1], H[1:]
    order = [(end, half) for half in (slice(0, g), slice(g, 2 * g)) for end in (0, 1)]
    return (np.hstack([alpha[e][:, k] for e, k in order]),
            np.hstack([beta[e][:, k] for e, k in order]),
            np.hstack([h[e][:, k] for e, k in order]))


def _pair_bounds(alpha, beta, h):
    """
    Return (lo, hi) (N,) on x_i from every pair of rows with x_{i+1} eliminated.

    A row p with beta_p <= 0 (a lower bound on y) times beta_q >= 0 plus a row q with
    beta_q >= 0 times -beta_p >= 0: (beta_q alpha_p - beta_p alpha_q) x <= beta_q h_p -
    beta_p h_q (Fourier-Motzkin). The two rows bounding one quantity from both sides have
    opposite betas (exactly for the rows at x_i; up to the viscous linearisation at x_{i+1}):
    the one with the smaller beta goes to the lower side, the other to the upper side, and
    only lower x upper pairs are formed. An interval where that split is not clean (both
    betas of one pair of one sign) takes every pair.
    """
    m = alpha.shape[1] // 2
    b1, b2 = beta[:, :m], beta[:, m:]
    swap = b1 > b2
    P = [np.where(swap, x[:, m:], x[:, :m]) for x in (alpha, beta, h)]
    Q = [np.where(swap, x[:, :m], x[:, m:]) for x in (alpha, beta, h)]
    lo, hi = _pairs(P, Q)
    messy = np.any(P[1] > 0.0, axis=1) | np.any(Q[1] < 0.0, axis=1)
    if messy.any():
        rows = [x[messy] for x in (alpha, beta, h)]
        lo[messy], hi[messy] = _pairs(rows, rows)
    return lo, hi


def _pairs(P, Q):
    ap, bp, hp = (x[:, :, None] for x in P)
    aq, bq, hq = (x[:, None, :] for x in Q)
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
    """
    Backward pass (controllable sets K_i = [kmin_i, kmax_i]), then the greedy forward pass.

    Backward, given K_{i+1} = [y_lo, y_hi]: a row alpha x + beta y <= h holds for some y in
    K_{i+1} iff alpha x <= h - min(beta y_lo, beta y_hi); with the row pairs (_pair_bounds)
    and 0 <= x <= x_ub this is K_i exactly. Forward: the largest y in K_{i+1} that every row
    allows at x_i.
    """
    n = alpha.shape[0]
    pair_lo, pair_hi = _pair_bounds(alpha, beta, h)
    lo = np.maximum(pair_lo, 0.0)
    hi = np.minimum(pair_hi, x_ub[:-1])
    with np.errstate(divide='ignore', invalid='ignore'):
        c1 = h / alpha           # x <= c1 - c2 y (alpha > 0) or x >= c1 - c2 y (alpha < 0)
        c2 = beta / alpha
        d1 = h / beta            # y <= d1 - d2 x (beta > 0) or y >= d1 - d2 x (beta < 0)
        d2 = alpha / beta
    # alpha = 0: a bound on y alone (and beta = 0 too: 0 <= h, the pair bounds check it)
    y_cap_hi = np.min(np.where((alpha == 0.0) & (beta > 0.0), d1, np.inf), axis=1)
    y_cap_lo = np.max(np.where((alpha == 0.0) & (beta < 0.0), d1, -np.inf), axis=1)
    apos, aneg = alpha > 0.0, alpha < 0.0
    bneg, bpos = beta < 0.0, beta > 0.0
    # backward: four groups by the signs of alpha and beta (flat lists, slices per interval);
    # the rows with beta >= 0 meet kmin_{i+1}, which is 0 on most paths: their bound at 0 is
    # precomputed, the lists are built when some kmin > 0 needs them
    g_hi_hi = _ragged(apos & bneg, c1, c2)
    g_lo_hi = _ragged(aneg & bneg, c1, c2)
    hi_at0 = np.min(np.where(apos & ~bneg, c1, np.inf), axis=1).tolist()
    lo_at0 = np.max(np.where(aneg & ~bneg, c1, -np.inf), axis=1).tolist()
    g_hi_lo = g_lo_lo = None
    kmin = [0.0] * (n + 1)
    kmax = [0.0] * (n + 1)
    lo_l, hi_l = lo.tolist(), hi.tolist()
    cap_lo, cap_hi = y_cap_lo.tolist(), y_cap_hi.tolist()
    y_lo = y_hi = 0.0
    for i in range(n - 1, -1, -1):
        if cap_lo[i] > y_lo:
            y_lo = cap_lo[i]
        if cap_hi[i] < y_hi:
            y_hi = cap_hi[i]
        x_lo, x_hi = lo_l[i], hi_l[i]
        if y_lo > y_hi:
            x_hi = -1.0
        if y_lo == 0.0:
            if hi_at0[i] < x_hi:
                x_hi = hi_at0[i]
            if lo_at0[i] > x_lo:
                x_lo = lo_at0[i]
        else:
            if g_hi_lo is None:
                g_hi_lo = _ragged(apos & ~bneg, c1, c2)
                g_lo_lo = _ragged(aneg & ~bneg, c1, c2)
            for (cs, ds, ks), up in ((g_hi_lo, True), (g_lo_lo, False)):
                for k in range(ks[i], ks[i + 1]):
                    v = cs[k] - ds[k] * y_lo
                    if up and v < x_hi:
                        x_hi = v
                    elif not up and v > x_lo:
                        x_lo = v
        cs, ds, ks = g_hi_hi
        for k in range(ks[i], ks[i + 1]):
            v = cs[k] - ds[k] * y_hi
            if v < x_hi:
                x_hi = v
        cs, ds, ks = g_lo_hi
        for k in range(ks[i], ks[i + 1]):
            v = cs[k] - ds[k] * y_hi
            if v > x_lo:
                x_lo = v
        if x_lo > x_hi * (1.0 + 1e-12) + 1e-12:
            return _Profile(False, np.zeros(n + 1), np.zeros(n), fail_index=i)
        if x_lo > x_hi:
            x_lo = x_hi
        kmin[i], kmax[i] = x_lo, x_hi
        y_lo, y_hi = x_lo, x_hi
    if x_start > kmax[0] * (1.0 + 1e-9) + 1e-12:
        return _Profile(False, np.zeros(n + 1), np.zeros(n), fail_index=-1, k0_max=kmax[0])
    if x_start < kmin[0] * (1.0 - 1e-9) - 1e-12:
        return _Profile(False, np.zeros(n + 1), np.zeros(n), fail_index=-2, k0_max=kmin[0])
    # forward: the largest x_{i+1} (the rows' lower bounds on it hold: x_i is controllable)
    fc, fd, fk = _ragged(bpos, d1, d2)
    x = [0.0] * (n + 1)
    xi = max(min(x_start, kmax[0]), kmin[0])
    x[0] = xi
    for i in range(n):
        y_hi, y_lo = kmax[i + 1], kmin[i + 1]
        if cap_hi[i] < y_hi:
            y_hi = cap_hi[i]
        if cap_lo[i] > y_lo:
            y_lo = cap_lo[i]
        for k in range(fk[i], fk[i + 1]):
            v = fc[k] - fd[k] * xi
            if v < y_hi:
                y_hi = v
        # y_hi < y_lo only by rounding (x_i is controllable)
        xi = y_hi if y_hi > y_lo else y_lo
        x[i + 1] = xi
    x[-1] = 0.0
    return _Profile(True, np.array(x), np.zeros(n), k0_max=kmax[0])


def _ragged(mask, c, d):
    """(c[mask], d[mask]) as flat lists and the start of each row's entries (n + 1)."""
    starts = np.concatenate([[0], np.cumsum(np.count_nonzero(mask, axis=1))]).tolist()
    return c[mask].tolist(), d[mask].tolist(), starts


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

    def __init__(self, s, x, u, s_pre, sd_pre, sdd_pre=0.0):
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
        # t < 0: s = s_pre + sd_pre t + sdd_pre t^2 / 2
        self.s_pre, self.sd_pre, self.sdd_pre = s_pre, sd_pre, sdd_pre

    def __call__(self, t):
        """(S1, s, sd) at sorted times t (any real): S1 = integral of s from 0."""
        t = np.asarray(t, dtype=float)
        i = np.clip(np.searchsorted(self.t, t, side='right') - 1, 0, self.u.size - 1)
        tau = t - self.t[i]
        s0, v0, a = self.s[i], self.sd[i], self.u[i]
        v = v0 + a * tau
        s = s0 + (v0 + v) * (tau / 2.0)
        S1 = self.S1[i] + tau * (s0 + tau * (v0 / 2.0 + a * tau / 6.0))
        # t is sorted: the times before the start and after the end are a prefix and a suffix
        nb = int(np.searchsorted(t, 0.0, side='left'))
        na = int(np.searchsorted(t, self.duration, side='right'))
        if nb:
            tb = t[:nb]
            a0 = self.sdd_pre
            s[:nb] = self.s_pre + tb * (self.sd_pre + a0 * tb / 2.0)
            v[:nb] = self.sd_pre + a0 * tb
            S1[:nb] = tb * (self.s_pre + tb * (self.sd_pre / 2.0 + a0 * tb / 6.0))
        if na < t.size:
            s[na:] = self.s[-1]
            v[na:] = 0.0
            S1[na:] = self.S1[-1] + self.s[-1] * (t[na:] - self.duration)
        return S1, s, v


def _filtered(law, width, t):
    """s, sd, sdd at t of the law averaged over [t - width, t] (width > 0)."""
    S1, s, v = law(t)
    S1d, sdl, vd = law(t - width)
    return (S1 - S1d) / width, (s - sdl) / width, (v - vd) / width


class _PathEval:
    """q, q', q'' at any s of a GeometricPath: exact for a straight one, else QuinticHermite."""

    def __init__(self, path):
        self.path = path
        d = path.dq[0]
        self.linear = bool(np.all(path.ddq == 0.0) and np.all(path.dq == d))
        if not self.linear:
            self.spline = QuinticHermite(path.s, path.q, path.dq, path.ddq)

    def __call__(self, s):
        if self.linear:
            p = self.path
            s = np.clip(s, p.s[0], p.s[-1])
            q = p.q[0] + (s - p.s[0])[..., None] * p.dq[0]
            return q, np.broadcast_to(p.dq[0], q.shape), np.zeros_like(q)
        return self.spline(s)

    def subpath(self, s0, n):
        """Return the path from s = s0 to its end on n points, s shifted to start at 0."""
        s = np.linspace(s0, self.path.s[-1], n)
        q, dq, ddq = self(s)
        return GeometricPath(s - s0, q, np.array(dq), ddq)


# ------------------------------------------------------------------------------ the planner
@dataclass(frozen=True)
class DenseCheck:
    """Peaks along a plan's samples: |tau| and |dtau/dt| per motor, and where |tau| peaks."""

    peak_torque_nm: np.ndarray      # (4,)
    peak_rate_nm_s: np.ndarray      # (4,) finite differences between samples, Coulomb removed
    t_peak_s: np.ndarray            # (4,) where |tau| peaks
    peak_velocity: np.ndarray       # (4,) |qd| rad/s
    peak_acceleration: np.ndarray   # (4,) |qdd| rad/s^2
    peak_jerk: np.ndarray           # (4,) |dqdd/dt| rad/s^3 (finite differences)


def check_samples(robot, t, q, qd, qdd, kinematic: bool = True) -> DenseCheck:
    """
    Evaluate motor_torques (batch) on samples (t (n,), q, qd, qdd (n, 4)) and their peaks.

    kinematic False leaves the acceleration and jerk peaks out (zeros).
    """
    tau = robot.motor_torques(q, qd, qdd)
    mag = np.abs(tau)
    dt = np.diff(t)[:, None]
    # the rate of the commanded torque without the Coulomb step when a joint starts or stops
    d = np.diff(tau, axis=0)
    d -= np.diff(np.sign(qd), axis=0) * robot.dynamics.Fs
    np.abs(d, out=d)
    d /= dt
    rate = d.max(axis=0)
    i = mag.argmax(axis=0)
    vel = np.abs(qd).max(axis=0)
    if not kinematic:
        return DenseCheck(mag[i, np.arange(N)], rate, t[i], vel, np.zeros(N), np.zeros(N))
    return DenseCheck(mag[i, np.arange(N)], rate, t[i], vel, np.max(np.abs(qdd), axis=0),
                      np.max(np.abs(np.diff(qdd, axis=0)) / dt, axis=0))


def dense_check(robot, plan, rate_hz: float = PLAN_CHECK_RATE_HZ) -> DenseCheck:
    """Sample the plan (its own interpolation) at rate_hz and at its knots and check it."""
    T = plan.duration_s
    n = int(math.ceil(T * rate_hz))
    t = np.union1d(np.linspace(0.0, T, n + 1), plan.t)
    q, qd, qdd = plan.sample_arrays(t)
    return check_samples(robot, t, q, qd, qdd)


def parameterize_path(robot, path: GeometricPath, *, speed_scale: float = 1.0,
                      torque_margin: Optional[float] = None,
                      respect_kinematic_limits: bool = False,
                      sd_max: Optional[ArrayLike] = None,
                      accel_rows: Optional[Sequence[ArrayLike]] = None,
                      sd_start: float = 0.0,
                      sdd_start: float = 0.0,
                      torque_rate_limit: bool = True) -> PlanResult:
    """
    Time-optimal timing of `path` under the motor torque and joint velocity limits.

    Returns a trajectory.PlanResult whose plan is a SampledPlan ending at rest at the path's
    end. torque_margin: fraction of each drive's peak_torque_nm allowed (default: the
    description's torque_margin, else DEFAULT_TORQUE_MARGIN). respect_kinematic_limits adds
    the configured acceleration and jerk limits. sd_max (K,): an extra bound on ds/dt per
    gridpoint; accel_rows (A, B, lo, hi), each (K, m): lo <= A sdd + B sd^2 <= hi per
    gridpoint. sd_start, sdd_start: the path speed and acceleration at s = 0 (a path started
    while moving: the plan starts with exactly these, so a preemption keeps q, qd and qdd
    continuous). A speed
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
    try:
        sdd_start = float(sdd_start)
    except (TypeError, ValueError):
        return _fail(REASON_INVALID_INPUT, f'sdd_start: expected a number, got {sdd_start!r}')
    if not abs(sdd_start) <= MAGNITUDE_BOUND:
        return _fail(REASON_INVALID_INPUT, f'sdd_start: {sdd_start!r} is not in '
                                           f'[-{MAGNITUDE_BOUND:g}, {MAGNITUDE_BOUND:g}]')
    if sd_start == 0.0 and sdd_start < 0.0:
        return _fail(REASON_INVALID_INPUT, f'sdd_start: {sdd_start!r} < 0 at rest would leave '
                                           f'the path backwards')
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
                 bool(respect_kinematic_limits), sd_max, extra,
                 (sd_start / scale, sdd_start / (scale * scale)),
                 bool(torque_rate_limit))


@dataclass(frozen=True)
class TimeOptimalProfile:
    """TOPP-RA's own output, before smoothing: path speed at the gridpoints, sdd per interval."""

    success: bool
    message: str
    s: np.ndarray              # (K,) the path's grid
    sd: np.ndarray             # (K,) ds/dt at the gridpoints
    sdd: np.ndarray            # (K-1,) d2s/dt2 on each interval (constant)
    duration_s: float          # sum of 2 ds / (sd_i + sd_{i+1})


def topp_ra_profile(robot, path: GeometricPath, *, torque_margin: Optional[float] = None,
                    viscous: bool = True) -> TimeOptimalProfile:
    """
    Return the bare TOPP-RA profile of `path` under the torque and joint velocity limits.

    The time-optimal profile of the discretised problem, without the torque-rate smoothing or
    the dense check of :func:`parameterize_path` (for comparisons with other solvers and the
    benchmark); viscous False leaves the viscous friction out (a solver that cannot model
    it gets the same problem).
    """
    message = validate_path(path)
    if message:
        return TimeOptimalProfile(False, message, path.s, path.s * 0.0, path.s[1:] * 0.0, 0.0)
    limit = torque_limits(robot, torque_margin)
    a, b, c, f = path_dynamics(robot, path)
    if not viscous:
        f = np.zeros_like(f)
    klim = KinematicLimits.from_description(robot.description)
    x_ub = _velocity_bound(path, klim.velocity, None)
    prof = _solve(path, a, b, c, f, limit, x_ub, None, 0.0)
    if not prof.ok:
        res = _infeasible(path, prof, 0.0, limit, c, 0.0)
        return TimeOptimalProfile(False, res.message, path.s, path.s * 0.0, path.s[1:] * 0.0,
                                  0.0)
    sd = np.sqrt(prof.x)
    with np.errstate(divide='ignore'):
        duration = float(np.sum(2.0 * np.diff(path.s) / (sd[:-1] + sd[1:])))
    return TimeOptimalProfile(True, '', path.s, sd, prof.u, duration)


def _static_failure(robot, path, limit, c):
    """
    Return the failure at the first gridpoint where a motor cannot hold the arm, or None.

    c: the static torque with Coulomb friction along the path (path_dynamics).
    """
    creep = c
    g = c - robot.dynamics.Fs * np.sign(path.dq)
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


def _plan(robot, path, scale, limit, kinematic, sd_max, extra, start, rate_limited):
    full_coeffs = path_dynamics(robot, path)
    failure = _static_failure(robot, path, limit, full_coeffs[2])
    if failure is not None:
        return failure
    if not np.any(path.dq):
        q = path.q[[0, -1]]
        return PlanResult(True, REASON_OK, 'path does not move: a hold of one knot interval',
                          SampledPlan([0.0, PLAN_DT_S], q, np.zeros((2, N)), np.zeros((2, N)),
                                      profile=PROFILE_TIME_OPTIMAL))
    klim = KinematicLimits.from_description(robot.description)
    rate_limit = torque_rate_limits(robot) if rate_limited else np.full(N, math.inf)
    evaluator = _PathEval(path)
    # what TOPP-RA is given, shrunk from the true limits where the dense check finds excess
    bound = limit * (1.0 - TORQUE_RESERVE)
    vel_scale = np.full(N, 1.0 - KINEMATIC_RESERVE)
    acc_scale = np.full(N, 1.0 - KINEMATIC_RESERVE)
    width = MIN_FILTER_WIDTH_S
    shift = -1.0
    sd0, sdd0 = start
    check = None
    for _ in range(MAX_REPLANS + 1):
        # a path started while moving (docs/time-optimal.md): the filter's history is the
        # motion at constant acceleration sdd0, TOPP-RA starts at s = shift with speed
        # sd_start, chosen so that the filtered start is s = 0 at speed sd0 and acceleration sdd0
        sd_start = sd0 + sdd0 * width / 2.0
        if sd_start < 0.0:
            return _fail(REASON_INFEASIBLE, (
                f'sdd_start: {sdd0 * scale * scale!r} brakes too hard for the smoothing (the '
                f'path speed {sd0 * scale!r} would reverse within {width:.3g} s)'))
        if sd0 * width / 2.0 + sdd0 * width * width / 12.0 != shift:
            shift = sd0 * width / 2.0 + sdd0 * width * width / 12.0
            if shift >= path.s[-1]:
                return _fail(REASON_INFEASIBLE, (
                    f'sd_start: {sd0 * scale!r} (ds/dt) is too fast to stop on this path '
                    f'(length {float(path.s[-1]):.6g})'))
            sub, sub_extra, sub_sd_max = _restricted(path, evaluator, shift, extra, sd_max)
            coeffs = full_coeffs if sub is path else path_dynamics(robot, sub)
            if sub is not path:
                failure = _static_failure(robot, sub, limit, coeffs[2])
                if failure is not None:
                    return failure
        rows = _kinematic_rows(sub, sub_extra, klim.acceleration * acc_scale) if kinematic \
            else sub_extra
        x_ub = _velocity_bound(sub, klim.velocity * vel_scale, sub_sd_max)
        prof = _solve(sub, *coeffs, bound, x_ub, rows, sd_start)
        if not prof.ok:
            return _infeasible(sub, prof, sd0 * scale, limit, coeffs[2], shift)
        stops = np.flatnonzero((prof.x[:-1] <= 0.0) & (prof.x[1:] <= 0.0))
        if stops.size:
            i = int(stops[0])
            return _fail(REASON_INFEASIBLE, (
                f'path: the fastest profile within the limits stands still between s = '
                f'{float(sub.s[i] + shift):.6g} and {float(sub.s[i + 1] + shift):.6g} (a motor '
                f'at its limit at rest there)'))
        needed = _filter_width(sub, prof, coeffs[0], rate_limit, klim if kinematic else None)
        if needed > width:
            width = needed
            if sd0 > 0.0 or sdd0 != 0.0:
                continue            # the shift depends on the width
        law = _TimeLaw(sub.s + shift, prof.x, prof.u, shift, sd_start, sdd0)
        t, q, qd, qdd, knot = _law_samples(law, width, evaluator)
        check = check_samples(robot, t, q, qd, qdd, kinematic)
        over = check.peak_torque_nm > limit
        rate_over = check.peak_rate_nm_s > rate_limit
        vel_over = check.peak_velocity > klim.velocity
        acc_over = kinematic & (check.peak_acceleration > klim.acceleration)
        jerk_over = kinematic & (check.peak_jerk > klim.jerk)
        if not (over.any() or rate_over.any() or vel_over.any() or acc_over.any()
                or jerk_over.any()):
            plan = SampledPlan(t[knot] / scale, q[knot], qd[knot] * scale,
                               qdd[knot] * scale * scale, profile=PROFILE_TIME_OPTIMAL)
            return PlanResult(True, REASON_OK, '', plan)
        with np.errstate(divide='ignore', invalid='ignore'):
            bound = np.where(over, bound * limit / check.peak_torque_nm * TIGHTEN, bound)
            vel_scale = np.where(vel_over, vel_scale * klim.velocity / check.peak_velocity
                                 * TIGHTEN, vel_scale)
            acc_scale = np.where(acc_over, acc_scale * klim.acceleration
                                 / check.peak_acceleration * TIGHTEN, acc_scale)
            # the path's own third derivative gives a jerk d3q/ds3 sd^3 that no smoothing
            # removes: slow the joint down (jerk ~ speed^3 along a fixed path)
            vel_scale = np.where(jerk_over, np.minimum(
                vel_scale, check.peak_velocity / klim.velocity
                * np.cbrt(klim.jerk / check.peak_jerk) * TIGHTEN), vel_scale)
        if rate_over.any() or jerk_over.any():
            growth = max(float(np.max(check.peak_rate_nm_s / rate_limit)),
                         float(np.max(np.where(jerk_over, check.peak_jerk / klim.jerk, 0.0))))
            width *= max(FILTER_WIDTH_GROWTH, growth)
    if check is None:           # every round widened the filter of a moving start
        return _fail(REASON_INFEASIBLE, (
            f'time-optimal: the torque-rate smoothing of this start while moving (ds/dt '
            f'{sd0 * scale!r}, d2s/dt2 {sdd0 * scale * scale!r}) did not settle: its filter '
            f'width grew to {width:.3g} s in {MAX_REPLANS} rounds'))
    worst = int(np.argmax(check.peak_torque_nm / limit))
    excess = [f'{MOTOR_JOINTS[j]} {what} {float(peak[j]):.4g} (limit {float(lim[j]):.4g})'
              for what, peak, lim, over_j in (
                  ('velocity', check.peak_velocity, klim.velocity, vel_over),
                  ('acceleration', check.peak_acceleration, klim.acceleration, acc_over),
                  ('jerk', check.peak_jerk, klim.jerk, jerk_over))
              for j in np.flatnonzero(over_j)]
    return _fail(REASON_INFEASIBLE, (
        f'time-optimal: no plan within the limits after {MAX_REPLANS} tightening rounds: '
        f'{MOTOR_JOINTS[worst]} peaks at {float(check.peak_torque_nm[worst]):.4g} N.m '
        f'(limit {float(limit[worst]):.4g} N.m), torque rate '
        f'{float(check.peak_rate_nm_s[worst]):.4g} N.m/s (limit '
        f'{float(rate_limit[worst]):.4g} N.m/s)'
        + (f'; over its kinematic limits: {", ".join(excess)}' if excess else '')))


def _restricted(path, evaluator, shift, extra, sd_max):
    """
    Return the path from s = shift (itself when shift = 0) and its per-gridpoint bounds.

    On at least MIN_GRID_POINTS gridpoints (a coarser grid is refined).
    """
    n = max(path.s.size, MIN_GRID_POINTS)
    if shift == 0.0 and n == path.s.size:
        return path, extra, sd_max
    sub = evaluator.subpath(shift, n)
    s_abs = sub.s + shift

    def resample(v):
        return np.stack([np.interp(s_abs, path.s, v[:, j]) for j in range(v.shape[1])], axis=1)

    sub_extra = None if extra is None else tuple(resample(v) for v in extra)
    sub_sd_max = None if sd_max is None else np.interp(s_abs, path.s, sd_max)
    return sub, sub_extra, sub_sd_max


def _kinematic_rows(path, extra, acceleration):
    """Return extra (or None) with lo <= q' sdd + q'' sd^2 <= hi for each joint acceleration."""
    lo = np.broadcast_to(-acceleration, path.q.shape)
    kin = (path.dq, path.ddq, lo, -lo)
    return kin if extra is None else tuple(np.hstack([r, kr]) for r, kr in zip(extra, kin))


def _law_samples(law, width, evaluator):
    """
    Sample the filtered law every <= 1 / PLAN_CHECK_RATE_HZ and at its kinks: t, q, qd, qdd, knot.

    The kinks of the filtered sdd are at each TOPP-RA gridpoint's time and that time + width;
    `knot` marks the plan's knots: the kinks and every <= PLAN_DT_S. Between kinks a straight
    path's q(t) is a cubic, which the plan's quintic Hermite interpolation reproduces exactly,
    so the plan between its knots is the law the check sampled.
    """
    T = law.duration + width
    m = max(1, int(math.ceil(T * PLAN_CHECK_RATE_HZ - 1e-9)))
    every = max(1, int(round(PLAN_DT_S * PLAN_CHECK_RATE_HZ)))
    kinks = np.sort(np.concatenate([law.t[1:], law.t[:-1] + width]))
    kinks = kinks[np.concatenate([[True], np.diff(kinks) > KNOT_MIN_GAP_S])]
    grid = np.linspace(0.0, T, m + 1)
    # a grid point close to a kink gives way to it (a tiny interval amplifies rounding)
    i = np.clip(np.searchsorted(kinks, grid), 1, kinks.size - 1)
    near = np.minimum(np.abs(grid - kinks[i - 1]), np.abs(grid - kinks[i]))
    keep = (near > KNOT_GRID_GAP_S) | (grid == 0.0) | (grid == T)
    is_knot = (np.arange(grid.size) % every == 0) | (grid == T)
    inner = kinks[(kinks > KNOT_GRID_GAP_S) & (kinks < T - KNOT_GRID_GAP_S)]
    kept = grid[keep]
    at = np.searchsorted(kept, inner)         # both sorted: insert the kinks in place
    t = np.insert(kept, at, inner)
    knot = np.insert(is_knot[keep], at, True)
    s, sd, sdd = _filtered(law, width, t)
    q, dq, ddq = evaluator(s)
    qd = dq * sd[:, None]
    qdd = dq * sdd[:, None] + ddq * (sd * sd)[:, None]
    qd[-1] = 0.0
    qdd[-1] = 0.0
    return t, q, qd, qdd, knot


def _solve(path, a, b, c, f, bound, x_ub, rows, sd_start):
    """
    TOPP-RA with the viscous-friction iteration (VISCOUS_PASSES passes).

    The first pass takes the tangent of the viscous bound at the velocity bound; it
    overestimates the friction of a slow motion by up to Fv |q'| sd_max / 2, which can leave
    a path whose static torque is that close to a limit without a way to start or stop. Then
    the pass is repeated with the tangent at SD_FLOOR_FRACTION of the velocity bound (nearly
    exact when slow), and iterated from its solution.
    """
    sd_ub = np.sqrt(x_ub)
    sd0 = sd_ub.copy()
    ds = np.diff(path.s)
    prof = None
    viscous = bool(np.any(f))
    passes = VISCOUS_PASSES if viscous else 1
    k = 0
    while k < passes:
        A, B, H = _gridpoint_rows(a, b, c, f, bound, sd0, sd_ub, rows)
        alpha, beta, h = _interval_rows(A, B, H, ds)
        prof = _topp_ra(alpha, beta, h, x_ub, sd_start * sd_start)
        if not prof.ok:
            if not viscous or k > 0 or passes > VISCOUS_PASSES:
                return prof
            sd0 = SD_FLOOR_FRACTION * sd_ub     # the slow end exact, then one more pass
            passes += 1
            continue
        sd0 = np.maximum(np.sqrt(prof.x), SD_FLOOR_FRACTION * sd_ub)
        k += 1
    u = np.diff(prof.x) / (2.0 * ds)
    return _Profile(True, prof.x, u, k0_max=prof.k0_max)


def _filter_width(path, prof, a, rate_limit, klim):
    """
    Return the moving-average width T_f bounding each motor's torque rate (and jerk if klim).

    The dominant term of dtau/dt is a (sdd(t) - sdd(t - T_f)) / T_f, and |sdd(t) -
    sdd(t - T_f)| <= max sdd - min(sdd, 0): T_f = max over motors of that times max|a| over
    the rate limit (the dense check widens it if the other terms push the rate over).
    """
    if not prof.u.size:
        return 0.0
    du = float(np.max(prof.u)) - min(0.0, float(np.min(prof.u)))
    width = float(np.max(np.max(np.abs(a), axis=0) * du / rate_limit))
    if klim is not None:
        width = max(width, float(np.max(np.max(np.abs(path.dq), axis=0) * du / klim.jerk)))
    return width if math.isfinite(width) else 0.0


def _infeasible(path, prof, sd_start, limit, c, shift):
    if prof.fail_index == -2:
        return _fail(REASON_INFEASIBLE, (
            f'sd_start: {sd_start!r} (ds/dt) is below {math.sqrt(prof.k0_max):.6g}, the '
            f'slowest speed at which the path start is within the limits'))
    if prof.fail_index < 0:
        return _fail(REASON_INFEASIBLE, (
            f'sd_start: {sd_start!r} (ds/dt) is above {math.sqrt(prof.k0_max):.6g}, the '
            f'fastest start from which the path can be followed within the limits'))
    i = prof.fail_index
    j = int(np.argmax(np.abs(c[i]) / limit))
    return _fail(REASON_INFEASIBLE, (
        f'path: no speed within the limits near s = {float(path.s[i] + shift):.6g} (q = '
        f'{np.round(path.q[i], 4).tolist()} rad); {MOTOR_JOINTS[j]} needs '
        f'{float(c[i, j]):.4g} N.m there at creeping speed, limit {float(limit[j]):.4g} N.m'))


__all__ = ['GeometricPath', 'straight_path', 'path_through', 'parameterize_path',
           'topp_ra_profile', 'TimeOptimalProfile', 'path_dynamics', 'torque_limits',
           'torque_rate_limits', 'dense_check', 'check_samples', 'DenseCheck', 'validate_path',
           'PROFILE_TIME_OPTIMAL', 'REASON_STATIC_TORQUE', 'REASON_INFEASIBLE']
