"""
The motion laws of thesis §4.7.1, time-synchronised like the quintic (§4.7.2).

Each law is a normalised rest-to-rest time law r(s), s = t / T in [0, 1], r(0) = 0, r(1) = 1,
r' = r'' = 0 at both ends except where the law itself jumps; a move is
q(t) = q_start + D r(t / T), D = q_goal - q_start, all joints on one T (time-synchronised).
Its peaks are |qd|max = C_v |D| / T, |qdd|max = C_a |D| / T^2, |qddd|max = C_j |D| / T^3 with
the law's velocity, acceleration and jerk factors (C_v, C_a, C_j), derived below and checked
numerically in test_motion_laws.py (fine grids refined by a bounded scalar optimiser, and
derivatives by finite differences of r).

What §4.7.1 defines (it names the laws and says what each is good for; it gives no formula
except for the quintic, eq. 4.45):

* ``trapezoidal`` — "trapezoidal velocity profile": constant acceleration A on [0, a], cruise
  at V on [a, 1 - a], constant deceleration on [1 - a, 1]; r(1) = 1 gives V = 1 / (1 - a),
  A = V / a = 1 / (a (1 - a)). Factors C_v = 1 / (1 - a), C_a = 1 / (a (1 - a)), infinite
  jerk (the thesis's objection: torque steps). The acceleration fraction a in (0, 1/2] is
  chosen per move: the shortest T within velocity and acceleration limits is, with
  Tv = max_j |D_j| / v_j and Ta = max_j |D_j| / a_j, T = Tv + Ta / Tv at a = Ta / (Ta + Tv^2)
  when Tv^2 >= Ta (the classic D/v + v/a), else the triangle a = 1/2, T = 2 sqrt(Ta).
* ``cycloidal`` — "polynomial interpolation with sinusoidal acceleration, also called
  cycloidal": r = s - sin(2 pi s) / (2 pi), r' = 1 - cos(2 pi s), r'' = 2 pi sin(2 pi s),
  r''' = 4 pi^2 cos(2 pi s). C_v = 2 (s = 1/2), C_a = 2 pi (s = 1/4), C_j = 4 pi^2 (a finite
  jump at both ends, as the thesis says: "the third derivative is finite").
* ``sinusoidal_jerk`` — "sinusoidal jerk, very smooth ... loses time in those phases": the
  thesis gives no formula; ours is the law whose jerk is a sine on each half, zero at both
  ends and in the middle: r'' = 8 sin^2(2 pi s) on [0, 1/2], -8 sin^2(2 pi s) on [1/2, 1]
  (8 from r(1) = 1: r'(1/2) = 8/4 = 2, r(1/2) = 8/16 = 1/2). r''' = 16 pi sin(4 pi s) on the
  first half (continuous everywhere, zero at the ends). C_v = 2, C_a = 8 (s = 1/4, 3/4),
  C_j = 16 pi (s = 1/8, 3/8, ...).
* ``quintic`` — eq. 4.45 (trajectory.quintic_profile): C_v = 15/8, C_a = 10/sqrt(3),
  C_j = 60 (eqs. 4.46–4.47).

For fixed-shape laws the shortest duration within the limits is
T = max_j max(C_v |D_j| / v_j, sqrt(C_a |D_j| / a_j)); the trapezoid's shape is chosen with it.
Every law's r is monotone (r' >= 0), so w . q(t) runs monotonically between its ends and the
path check of a plan is exact from its two ends (``linear_range``), as for the quintic.
"""

from dataclasses import dataclass
import math
from typing import Callable, Dict, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .trajectory import (_vec, HoldPlan, KinematicLimits, MotionState,
                         QUINTIC_PEAK_ACCELERATION, QUINTIC_PEAK_JERK, QUINTIC_PEAK_VELOCITY,
                         quintic_profile)

LAW_QUINTIC = 'quintic'
LAW_TRAPEZOIDAL = 'trapezoidal'
LAW_CYCLOIDAL = 'cycloidal'
LAW_SINUSOIDAL_JERK = 'sinusoidal_jerk'
LAWS = (LAW_TRAPEZOIDAL, LAW_QUINTIC, LAW_CYCLOIDAL, LAW_SINUSOIDAL_JERK)
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class MotionLaw:
    """
    A normalised law: profile(s) -> (r, r', r'', r''') and its peak factors.

    shape: the trapezoid's acceleration fraction a (0 for the fixed-shape laws).
    """

    name: str
    profile: Callable[[np.ndarray], Tuple[np.ndarray, ...]]
    velocity_factor: float
    acceleration_factor: float
    jerk_factor: float
    shape: float = 0.0


def cycloidal_profile(s: ArrayLike) -> Tuple[np.ndarray, ...]:
    s = np.asarray(s, dtype=float)
    w = TWO_PI * s
    return (s - np.sin(w) / TWO_PI, 1.0 - np.cos(w), TWO_PI * np.sin(w),
            TWO_PI ** 2 * np.cos(w))


def sinusoidal_jerk_profile(s: ArrayLike) -> Tuple[np.ndarray, ...]:
    """Return the sinusoidal-jerk law: r'' = +-8 sin^2(2 pi s) on each half, mirrored."""
    s = np.asarray(s, dtype=float)
    first = s <= 0.5
    u = np.where(first, s, 1.0 - s)              # distance from the nearer end
    # on [0, 1/2]: r'' = 4 (1 - cos 4 pi u), r' = 4 u - sin(4 pi u) / pi,
    # r = 2 u^2 + (cos(4 pi u) - 1) / (4 pi^2)
    c = np.cos(2.0 * TWO_PI * u)
    r_u = 2.0 * u * u + (c - 1.0) / (4.0 * math.pi ** 2)
    rd = 4.0 * u - np.sin(2.0 * TWO_PI * u) / math.pi
    rdd_u = 4.0 * (1.0 - c)
    rddd_u = 16.0 * math.pi * np.sin(2.0 * TWO_PI * u)
    r = np.where(first, r_u, 1.0 - r_u)
    return r, rd, np.where(first, rdd_u, -rdd_u), rddd_u


def trapezoidal_profile(a: float) -> Callable[[np.ndarray], Tuple[np.ndarray, ...]]:
    """Return the trapezoid with acceleration fraction a in (0, 1/2] (jerk 0 between steps)."""
    if not 0.0 < a <= 0.5:
        raise ValueError(f'a: the acceleration fraction must be in (0, 1/2], got {a!r}')
    V = 1.0 / (1.0 - a)
    A = V / a

    def profile(s):
        s = np.asarray(s, dtype=float)
        u = np.minimum(s, 1.0 - s)
        rise = u <= a
        r_u = np.where(rise, 0.5 * A * u * u, 0.5 * A * a * a + V * (u - a))
        rd = np.where(rise, A * u, V)
        rdd = np.where(rise, A, 0.0) * np.where(s <= 0.5, 1.0, -1.0)
        r = np.where(s <= 0.5, r_u, 1.0 - r_u)
        return r, rd, rdd, np.zeros_like(s)
    return profile


def law(name: str, shape: float = 0.5) -> MotionLaw:
    """Return a law by name; `shape` is the trapezoid's acceleration fraction."""
    if name == LAW_QUINTIC:
        return MotionLaw(name, quintic_profile, QUINTIC_PEAK_VELOCITY,
                         QUINTIC_PEAK_ACCELERATION, QUINTIC_PEAK_JERK)
    if name == LAW_CYCLOIDAL:
        return MotionLaw(name, cycloidal_profile, 2.0, TWO_PI, TWO_PI ** 2)
    if name == LAW_SINUSOIDAL_JERK:
        return MotionLaw(name, sinusoidal_jerk_profile, 2.0, 8.0, 16.0 * math.pi)
    if name == LAW_TRAPEZOIDAL:
        a = float(shape)
        return MotionLaw(name, trapezoidal_profile(a), 1.0 / (1.0 - a), 1.0 / (a * (1.0 - a)),
                         math.inf, a)
    raise ValueError(f'law: unknown {name!r} (expected one of {", ".join(LAWS)})')


def shortest_duration(name: str, delta: ArrayLike, velocity: ArrayLike,
                      acceleration: ArrayLike) -> Tuple[float, MotionLaw]:
    """
    Return (T, law): the shortest synchronised duration within the limits, and the law.

    For the trapezoid the acceleration fraction is chosen with T (module doc).
    """
    d = np.abs(np.asarray(delta, dtype=float))
    tv = float(np.max(d / np.asarray(velocity, dtype=float)))
    ta = float(np.max(d / np.asarray(acceleration, dtype=float)))
    if name == LAW_TRAPEZOIDAL:
        if tv == 0.0 and ta == 0.0:
            return 0.0, law(name, 0.5)
        if tv * tv >= ta:
            return tv + ta / tv, law(name, ta / (ta + tv * tv))
        return 2.0 * math.sqrt(ta), law(name, 0.5)
    m = law(name)
    t_v = m.velocity_factor * d / np.asarray(velocity, dtype=float)
    t_a = np.sqrt(m.acceleration_factor * d / np.asarray(acceleration, dtype=float))
    return float(max(np.max(t_v), np.max(t_a))), m


class LawPlan:
    """A rest-to-rest move along one motion law, q_start -> q_goal in duration_s."""

    def __init__(self, q_start: ArrayLike, q_goal: ArrayLike, duration_s: float,
                 motion_law: MotionLaw) -> None:
        self.q_start = _vec(q_start, 'q_start').copy()
        self.q_goal = _vec(q_goal, 'q_goal').copy()
        self.duration_s = float(duration_s)
        self.delta = self.q_goal - self.q_start
        self.law = motion_law
        self.profile = motion_law.name

    def sample_arrays(self, t: ArrayLike) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd of shape t.shape + (4,); t is clamped to [0, duration_s]."""
        t = np.asarray(t, dtype=float)
        T = self.duration_s
        if T <= 0.0:
            return HoldPlan(self.q_goal).sample_arrays(t)
        s = np.clip(t / T, 0.0, 1.0)[..., None]
        r, rd, rdd, _ = self.law.profile(s)
        return (self.q_start + self.delta * r, self.delta * rd / T, self.delta * rdd / T ** 2)

    def evaluate(self, t: float) -> MotionState:
        if t >= self.duration_s:
            return MotionState.at_rest(self.q_goal)
        q, qd, qdd = self.sample_arrays(float(t))
        return MotionState(q, qd, qdd)

    def linear_range(self, w: ArrayLike) -> Tuple[float, float, float, float]:
        """(min, max, t_min, t_max) of w . q(t): monotone between the ends (r' >= 0)."""
        y0, y1 = float(np.dot(w, self.q_start)), float(np.dot(w, self.q_goal))
        T = self.duration_s
        return (y0, y1, 0.0, T) if y0 <= y1 else (y1, y0, T, 0.0)

    def peaks(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(|qd|max, |qdd|max, |qddd|max) per joint, closed form (module doc)."""
        T = self.duration_s
        d = np.abs(self.delta)
        m = self.law
        return (m.velocity_factor * d / T, m.acceleration_factor * d / T ** 2,
                m.jerk_factor * d / T ** 3)


def plan_law(name: str, q_start: ArrayLike, q_goal: ArrayLike, limits: KinematicLimits,
             duration_s: float = None) -> LawPlan:
    """
    Return the move along law `name`: the shortest within the limits, or `duration_s`.

    With duration_s the trapezoid keeps the shape of its shortest move (time scaling).
    """
    q_start, q_goal = _vec(q_start, 'q_start'), _vec(q_goal, 'q_goal')
    T, m = shortest_duration(name, q_goal - q_start, limits.velocity, limits.acceleration)
    return LawPlan(q_start, q_goal, T if duration_s is None else float(duration_s), m)


def factors_table() -> Dict[str, Tuple[float, float, float]]:
    """(C_v, C_a, C_j) of each law; the trapezoid at its velocity-optimal triangle (a = 1/2)."""
    return {n: (law(n).velocity_factor, law(n).acceleration_factor, law(n).jerk_factor)
            for n in LAWS}
