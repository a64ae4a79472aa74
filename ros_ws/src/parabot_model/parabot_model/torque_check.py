"""
The torque check of a plan (thesis §4.7.3: can the motors follow the trajectory?), pure.

:func:`check_torques` evaluates the motor torques along a plan (``robot.motor_torques``: rigid
bodies with the configured payload, rotor inertia, Coulomb and viscous friction) against each
drive's ``peak_torque_nm`` x ``torque_margin`` (config/parabot.yaml) and answers with a
:class:`TorqueCheck`: the verdict, the worst motor, its torque, limit and time in the plan, the
peak per motor and a message like ``joint2 needs 13.0 N.m at t = 0.420 s, limit 8.10 N.m``.

How dense, and why a peak cannot hide between samples. The samples are the plan's knots (the
phase switches of a ruckig plan, the samples of a sampled plan, the ends of a quintic), the
midpoint of every knot interval and a uniform grid of at most ``dt_s`` (default
:data:`CHECK_DT_S`, 5 ms). Between two knots q, qd, qdd are polynomials, so the smooth part of
the torque (everything but the Coulomb term) is smooth there, and between two samples it
exceeds the larger of its two sampled values by at most max|tau''| h^2 / 8 (the error bound of
linear interpolation). tau'' is estimated by the second divided differences of the sampled
torque on triples of samples inside one knot interval (every knot interval holds one, its
midpoint), taken twice over for safety, per interval (the triples at its two ends); the
verdict compares the largest of these interval bounds with the limit, so a plan is only passed
when the bound says no peak between samples reaches it (:attr:`TorqueCheck.between_nm`: the
bound above the sampled peak, typically 1e-3 N.m at 5 ms). The Coulomb term
Fs sign(qd) jumps where a velocity changes sign: at a sample where qd is 0, or next to a sign
change, the check takes the worse side, |tau_smooth| + Fs.

The check is one batch of ``motor_torques`` (vectorised closed form) on K samples; a 2 s plan
at 5 ms is about 420 samples. :func:`scaled_torque_coefficients` and
:func:`shortest_time_scale` give the closed form of the torque under a time scaling
(tau = (A qdd + c(qd)) / lambda^2 + Fv qd / lambda + g + Fs sign(qd)), which the slow-down of a
quintic (motion.py) solves for the duration without search.
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from .command_limits import peak_torques
from .description import MOTOR_JOINTS

CHECK_DT_S = 0.005          # the longest step between two check samples, s
MIN_INTERVALS = 16          # a short plan is still sampled at least this finely
SAMPLED_SPLIT = 4           # a sampled plan's knot intervals: at least this many steps each
BETWEEN_SAFETY = 2.0        # the curvature estimate taken this many times over
N = len(MOTOR_JOINTS)


@dataclass(frozen=True)
class TorqueCheck:
    """
    The torque verdict on a plan.

    ok: every motor within its limit everywhere (sampled peak + between-sample bound);
    joint, torque_nm, limit_nm, t_s: the motor nearest (or farthest beyond) its limit, its
    signed torque at the worst sample, its limit (peak x margin) and the sample's time in the
    plan; peaks_nm (4,): max |tau| sampled per motor; limits_nm (4,); between_nm (4,): the
    bound on how much a peak between samples may exceed the sampled one; message: '' if ok,
    else e.g. ``joint2 needs 13.0 N.m at t = 0.420 s, limit 8.10 N.m``.
    """

    ok: bool
    joint: str
    torque_nm: float
    limit_nm: float
    t_s: float
    peaks_nm: np.ndarray
    limits_nm: np.ndarray
    between_nm: np.ndarray
    message: str = ''
    samples: int = 0

    @property
    def utilisation(self) -> float:
        """Largest (peak + between-sample bound) / limit over the motors (> 1: infeasible)."""
        return float(np.max((self.peaks_nm + self.between_nm) / self.limits_nm))


def fmt3(x: float) -> str:
    """Return x with 3 significant digits, trailing zeros kept (13.0, 8.10, 0.420)."""
    return f'{float(x):#.3g}'.rstrip('.')


def torque_limits(robot, torque_margin: Optional[float] = None) -> np.ndarray:
    """Return each motor's allowed torque, peak_torque_nm x margin (N.m, motor order)."""
    margin = robot.description.torque_margin if torque_margin is None else float(torque_margin)
    if not (math.isfinite(margin) and 0.0 < margin <= 1.0):
        raise ValueError(f'torque_margin: {margin!r} is not in (0, 1]')
    return peak_torques(robot) * margin


_FRICTION = {}       # id(robot) -> (robot, (Fs, Fv)): read once per robot


def friction_coefficients(robot) -> Tuple[np.ndarray, np.ndarray]:
    """Return (Coulomb Fs, viscous Fv) of each drive, motor order (design.drives)."""
    entry = _FRICTION.get(id(robot))
    if entry is None or entry[0] is not robot:
        model = robot.inertial_model
        entry = _FRICTION[id(robot)] = (robot, (
            np.asarray(model.drive_vector('coulomb_friction_nm'), dtype=float),
            np.asarray(model.drive_vector('viscous_friction_nm_s_rad'), dtype=float)))
    return entry[1]


def plan_knots(plan) -> np.ndarray:
    """Return the times (s) between which each joint is one polynomial, 0 and the end too."""
    T = float(plan.duration_s)
    if hasattr(plan, 'knots'):
        knots = plan.knots()[0]            # ruckig: its phase switches (cached)
    elif hasattr(plan, 'breakpoints'):
        knots = np.asarray(plan.breakpoints(), dtype=float)
    elif getattr(plan, 't', None) is not None:
        knots = np.asarray(plan.t, dtype=float)
    else:
        knots = np.array([0.0, T])
    return knots if knots.size >= 2 else np.array([0.0, max(T, 0.0)])


def check_times(plan, dt_s: float = CHECK_DT_S) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (t, is_knot): the sample times of the check and which of them are knots.

    Every knot interval is cut into n >= 2 equal steps of at most dt_s (so each holds a
    sample that is not a knot; a sampled plan's, whose knots are close and whose torque bends
    fast between them, into at least SAMPLED_SPLIT); a plan's whole span into at least
    MIN_INTERVALS steps.
    """
    knots = plan_knots(plan)
    T = float(plan.duration_s)
    h = np.diff(knots)
    step = min(float(dt_s), T / MIN_INTERVALS) if T > 0.0 else float(dt_s)
    split = SAMPLED_SPLIT if getattr(plan, 't', None) is not None else 2
    n = np.maximum(split, np.ceil(h / step - 1e-9).astype(int))
    n[h <= 1e-9] = 1
    index = np.repeat(np.arange(h.size), n)
    offset = np.arange(index.size) - np.repeat(np.cumsum(n) - n, n)
    t = np.append(knots[index] + h[index] * offset / np.repeat(n, n), knots[-1])
    return t, np.append(offset == 0, True)


def smooth_torques(robot, q, qd, qdd) -> np.ndarray:
    """Return the torque without its Coulomb term: rigid body + rotor + viscous, (K, 4)."""
    _, fv = friction_coefficients(robot)
    return robot.motor_torques(q, qd, qdd, include_friction=False) + fv * qd


def coulomb_terms(robot, qd) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return (coulomb, worst) for samples qd (K, 4).

    coulomb = Fs sign(qd); worst (K, 4) bool: samples where qd is 0 or changes sign in an
    adjacent interval, where the Coulomb term may take either sign (the check takes the worse).
    """
    fs, _ = friction_coefficients(robot)
    sign = np.sign(qd)
    worst = sign == 0.0
    change = sign[1:] != sign[:-1]
    worst[1:] |= change
    worst[:-1] |= change
    return fs * sign, worst


def interval_bounds(t, tau_smooth, magnitude, is_knot) -> np.ndarray:
    """
    Return an upper bound of each motor's |tau| on each sample interval, (K - 1, 4).

    The larger of the interval's two sampled magnitudes + BETWEEN_SAFETY x |tau''| h^2 / 8,
    with tau'' the second divided difference of the smooth torque on the triple of samples
    centred on either end of the interval whose middle sample is not a knot (such a triple
    lies inside one polynomial piece; every interval has one, see check_times).
    """
    h = np.diff(t)
    curvature = np.zeros_like(tau_smooth)
    if t.size >= 3:
        d = np.diff(tau_smooth, axis=0) / h[:, None]
        c = 2.0 * np.abs(d[1:] - d[:-1]) / (h[:-1] + h[1:])[:, None]    # |tau''| somewhere
        c[is_knot[1:-1]] = 0.0
        curvature[1:-1] = c
    local = np.maximum(curvature[:-1], curvature[1:])
    return np.maximum(magnitude[:-1], magnitude[1:]) + \
        BETWEEN_SAFETY * local * (h * h / 8.0)[:, None]


def verdict(t, tau_smooth, qd, is_knot, limits_nm, robot) -> TorqueCheck:
    """Return the TorqueCheck of sampled smooth torques (K, 4) at times t with velocities qd."""
    fs, _ = friction_coefficients(robot)
    coulomb, worst = coulomb_terms(robot, qd)
    tau = tau_smooth + coulomb
    magnitude = np.where(worst, np.abs(tau_smooth) + fs, np.abs(tau))
    shown = np.where(worst, tau_smooth + np.copysign(fs, tau_smooth), tau)
    cols = np.arange(N)
    peaks = magnitude[np.argmax(magnitude, axis=0), cols]
    if t.size >= 2:
        upper = interval_bounds(t, tau_smooth, magnitude, is_knot)
        w = np.argmax(upper, axis=0)
        bound = upper[w, cols]
        # the worst interval's sample with the larger torque
        k = np.where(magnitude[w, cols] >= magnitude[w + 1, cols], w, w + 1)
    else:
        bound, k = peaks, np.argmax(magnitude, axis=0)
    between = np.maximum(bound - peaks, 0.0)
    ratio = bound / limits_nm
    i = int(np.argmax(ratio))
    ok = bool(ratio[i] <= 1.0)
    joint, ti, torque, limit = MOTOR_JOINTS[i], float(t[k[i]]), float(shown[k[i], i]), \
        float(limits_nm[i])
    message = ''
    if not ok:
        message = (f'{joint} needs {fmt3(abs(torque))} N.m at t = {ti:.3f} s, limit '
                   f'{fmt3(limit)} N.m')
        if abs(torque) <= limit:
            message += (f' (with {fmt3(bound[i] - abs(torque))} N.m allowed for a peak '
                        f'between samples)')
    return TorqueCheck(ok, joint, torque, limit, ti, peaks, np.asarray(limits_nm, float),
                       between, message, int(t.size))


def check_torques(robot, plan, torque_margin: Optional[float] = None,
                  dt_s: float = CHECK_DT_S) -> TorqueCheck:
    """
    Check the motor torques along `plan` against peak_torque_nm x torque_margin.

    torque_margin None = the robot config's (description.torque_margin). Samples and the
    between-sample bound: module docstring.
    """
    return check_with_limits(robot, plan, torque_limits(robot, torque_margin), dt_s)


def check_with_limits(robot, plan, limits_nm, dt_s: float = CHECK_DT_S) -> TorqueCheck:
    """check_torques against given limits (N.m, motor order) instead of peak x margin."""
    t, is_knot = check_times(plan, dt_s)
    q, qd, qdd = plan.sample_arrays(t)
    return verdict(t, smooth_torques(robot, q, qd, qdd), qd, is_knot, limits_nm, robot)


def gravity_torques(robot, q) -> np.ndarray:
    """Return g(q): the motor torques that hold the arm (and payload) at rest at q, (K, 4)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    zero = np.zeros_like(q)
    return robot.motor_torques(q, zero, zero, include_friction=False)


def static_torques(robot, q, gravity=None) -> np.ndarray:
    """Return |g(q)| + Fs: the most a motor may need to hold (or start moving) at q, (K, 4)."""
    fs, _ = friction_coefficients(robot)
    g = gravity_torques(robot, q) if gravity is None else gravity
    return np.abs(g) + fs


def check_static(robot, q, limits_nm, gravity=None) -> str:
    """
    Return '' when every motor can hold the arm at each pose q (K, 4), else the reason.

    q: the poses of a path, the last one its target. The reason names the motor, the static
    torque (gravity with the payload + Coulomb friction, static_torques), the limit and where
    (the target first), e.g. ``joint2 cannot hold the arm at the target: static torque
    9.46 N.m (gravity and payload 9.31 + Coulomb friction 0.150), limit 8.10 N.m``.
    gravity: g(q) if already computed (gravity_torques).
    """
    fs, _ = friction_coefficients(robot)
    static = static_torques(robot, q, gravity)
    over = static / limits_nm
    if over[-1].max() > 1.0:
        k, i, where = over.shape[0] - 1, int(np.argmax(over[-1])), 'at the target'
    else:
        k, i = np.unravel_index(int(np.argmax(over)), over.shape)
        if over[k, i] <= 1.0:
            return ''
        pose = ', '.join(f'{x:.3f}' for x in np.atleast_2d(q)[k])
        where = f'on its way to the target (at q = [{pose}] rad)'
    return (f'{MOTOR_JOINTS[i]} cannot hold the arm {where}: static torque '
            f'{fmt3(static[k, i])} N.m (gravity and payload {fmt3(static[k, i] - fs[i])} + '
            f'Coulomb friction {fmt3(fs[i])}), limit {fmt3(limits_nm[i])} N.m')


# --- the torque under a time scaling --------------------------------------------------------

def scaled_torque_coefficients(robot, q, qd, qdd, gravity=None, smooth=None):
    """
    Return (a, b, c, worst) with tau(x) = a x^2 + b x + c at each sample (K, 4).

    For the samples (q, qd, qdd) of a plan played 1/x times slower (time t -> t / x: qd -> x qd,
    qdd -> x^2 qdd): a = A(q) qdd + c(q, qd) (inertial, centrifugal and Coriolis, quadratic in
    the velocity), b = Fv qd, c = g(q) + Fs sign(qd) (the Coulomb term does not scale). worst:
    samples where the Coulomb sign may flip (coulomb_terms): there |a x^2 + b x + g| + Fs counts.
    gravity, smooth: g(q) and smooth_torques(q, qd, qdd) if already computed.
    """
    g = gravity_torques(robot, q) if gravity is None else gravity
    _, fv = friction_coefficients(robot)
    b = fv * qd
    tau = smooth_torques(robot, q, qd, qdd) if smooth is None else smooth
    coulomb, worst = coulomb_terms(robot, qd)
    return tau - b - g, b, g + coulomb, worst


def _first_positive_root(a, b, c):
    """Smallest x > 0 with a x^2 + b x + c = 0 per element (inf when none); stable formula."""
    disc = b * b - 4.0 * a * c
    with np.errstate(divide='ignore', invalid='ignore'):
        sq = np.sqrt(np.where(disc >= 0.0, disc, np.nan))
        qq = -0.5 * (b + np.where(b >= 0.0, 1.0, -1.0) * sq)
        r1 = qq / a
        r2 = c / qq
    best = np.full(np.shape(a), np.inf)
    for r in (r1, r2):
        best = np.where(np.isfinite(r) & (r > 0.0) & (r < best), r, best)
    return best


def largest_speed_factor(a, b, c, bound) -> float:
    """
    Return the largest x such that |a x'^2 + b x' + c| <= bound for every x' in [0, x].

    Arrays of one shape; requires |c| <= bound (else 0.0: no speed fits). Closed form: the
    smallest positive root of a x^2 + b x + c = +-bound over all elements (inf: any speed).
    """
    if np.any(np.abs(c) > bound):
        return 0.0
    x_hi = _first_positive_root(a, b, c - bound)
    x_lo = _first_positive_root(a, b, c + bound)
    return float(min(np.min(x_hi), np.min(x_lo)))


def shortest_time_scale(robot, q, qd, qdd, limits_nm, allowance_nm=0.0,
                        coefficients=None) -> float:
    """
    Return the smallest lambda such that the samples, played lambda times slower, fit.

    The plan's samples (q, qd, qdd) (K, 4) played lambda times slower (t -> lambda t) ask
    tau = a / lambda^2 + b / lambda + c (scaled_torque_coefficients); the answer is the
    smallest lambda from which on every slower play stays within limits_nm - allowance_nm at
    every sample (closed form, largest_speed_factor), or inf when the static torque alone
    (the arm held at a sample's pose) exceeds it. lambda < 1 means the plan could be faster.
    coefficients: scaled_torque_coefficients of the samples if already computed.
    """
    a, b, c, worst = coefficients or scaled_torque_coefficients(robot, q, qd, qdd)
    fs, _ = friction_coefficients(robot)
    coulomb, _ = coulomb_terms(robot, qd)
    bound = np.broadcast_to(np.asarray(limits_nm, float) - allowance_nm, a.shape)
    c = np.where(worst, c - coulomb, c)
    bound = np.where(worst, bound - fs, bound)
    x = largest_speed_factor(a, b, c, bound)
    return math.inf if x == 0.0 else 0.0 if math.isinf(x) else 1.0 / x
