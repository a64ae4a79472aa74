"""
Cartesian paths of the tool point: LIN, CIRC and blended sequences, to joint paths and plans.

What this module owns (pure, no ROS):

* **Task-space geometry.** A LIN segment is the straight line from the previous point to the
  waypoint; a CIRC segment an arc through a VIA point or about a CENTER (collinear points, a
  half circle about a centre, unequal radii: refused, never guessed); a corner with a blend
  radius r is replaced by a quintic Hermite curve from where the path enters the sphere of
  radius r about the corner to where it leaves it, matching position, tangent and curvature
  of both segments (G2: no stop, the velocity stays continuous). The path parameter s is the
  arc length on lines and arcs, and the Hermite parameter (unit speed at both ends, tangents
  BLEND_TANGENT x the chord) on blends. A corner without a blend stops the tool there (the
  path is split into runs, each timed from rest to rest).
* **The roll.** At a given tool position this 4-DOF arm has one orientation freedom, the roll
  joint4 about the tool axis z4 (R_0_4 = Rz(t1) B(t5) Rz(t4), see ik.py): the roll is
  interpolated linearly in s along each segment, between the roll that reaches each
  waypoint's orientation (IK within ``orientation_tolerance``, else ORIENTATION_UNREACHABLE);
  on a blend a cubic Hermite joins the two slopes.
* **The joint path** (:func:`sample_joint_path`, also what a collision checker takes): the
  analytic IK (ik.IkSolver.solve_batch) at every sample, on ONE shoulder branch for the whole
  path (the start state's: sign of rho = d2 cos t2 - L cos t5), with dq/ds and d2q/ds2 from
  the arm's closed-form first and second order kinematics (checked against finite differences
  in test_cartesian.py). The step: the joint path is a chord between samples, whose joint
  error is at most h^2 / 8 |q''|, moving the tool by at most ||J_p|| h^2 / 8 |q''|; each
  interval is refined until that bound is below DEVIATION_TOL_M / 2, then every chord midpoint
  is checked through fk and split while its deviation exceeds DEVIATION_TOL_M.
* **Refusal before anything moves.** A path leaving the workspace, hitting a joint or
  parallelogram limit, or crossing the shoulder singularity rho = 0 (a jump of pi in the
  branch's joint1) answers with the reason, the path parameter s, the pose there and
  ``fraction`` (MoveIt's: the part of the path achieved before the first failure, located by
  two dense refinements of the failing interval).
* **Timing** (:func:`plan_cartesian`): time_optimal.parameterize_path on the joint path, with
  the joint velocity, acceleration and torque limits (its own), the tool speed
  (``sd_max = v_max s / |dp/ds|``) and the tool acceleration as rows (the disc
  |a| <= a_max s^2 by an inscribed 12-gon in (tangential, normal) acceleration). A moving
  start state (a preemption) continues its velocity exactly: the path begins with an entry
  blend tangent to the current tool velocity that joins the first segment, timed from
  sd_start = |v_tool|; where that is impossible (a pure roll motion, or timing fails), the
  current move is first braked to rest within the limits (trajectory.stop_plan) and the path
  starts from there.
"""

from dataclasses import dataclass, field
import math
from typing import List, Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .description import LENGTH_BOUND_M, MOTOR_JOINTS
from .geometry import bad_value_message
from .ik import (IkSolver, REASON_INVALID_INPUT, REASON_JOINT_LIMITS, REASON_ORIENTATION,
                 REASON_OUT_OF_REACH, REASON_PARALLELOGRAM, REASON_SINGULAR)
from .limits import check_limits, within_limits
from .time_optimal import GeometricPath, parameterize_path, torque_limits
from .trajectory import check_path, KinematicLimits, MotionState, PlanResult, \
    QuinticHermite, SampledPlan, stop_plan

PATH_PTP, PATH_LIN, PATH_CIRC = 'PTP', 'LIN', 'CIRC'
PATH_TYPES = (PATH_PTP, PATH_LIN, PATH_CIRC)
CIRC_VIA, CIRC_CENTER = 'VIA', 'CENTER'
CIRC_POINT_TYPES = (CIRC_VIA, CIRC_CENTER)
REASON_OK = ''
REASON_TIMING = 'timing_failed'          # the time parameterisation found no feasible timing
REASONS = (REASON_OK, REASON_OUT_OF_REACH, REASON_JOINT_LIMITS, REASON_PARALLELOGRAM,
           REASON_SINGULAR, REASON_ORIENTATION, REASON_INVALID_INPUT, REASON_TIMING)

DEVIATION_TOL_M = 1e-4       # the tool stays this close to the programmed path between samples
DEFAULT_MAX_STEP_M = 0.005   # largest sample spacing along s when the caller gives none
MIN_STEP_M = 1e-6            # smallest max_step a caller may ask
MAX_SAMPLES = 100_000        # bounded work: a path that needs more samples is refused
MIN_SEGMENT_M = 1e-6         # a segment shorter than this is a zero-length segment
COLLINEAR_SIN = 1e-6         # CIRC VIA: sin of the angle at the start below this: collinear
CIRC_RADIUS_TOL_M = 1e-4     # CIRC CENTER: |start - c| and |goal - c| must agree this well
HALF_CIRCLE_SIN = 1e-6       # CIRC CENTER: |sin(angle)| below this: half circle (or none)
BLEND_TANGENT = 1.3          # blend tangent length over its chord (fastest corners of 0.8..1.6)
REVERSAL_COS = -0.999        # a blended corner turning more than ~177 deg: refused
AXIS_JUMP_RAD = 0.5 * math.pi  # joint1 jumping more than this between samples: rho = 0 crossed
STOP_TANGENT_SIN = 1e-6      # corners whose tangents differ less than this are not stops
PARTIAL_AXIS_MARGIN_M = 0.02  # the achieved part of a path through rho = 0 ends this far away
REFINE_POINTS = 200          # points per dense refinement of a failing interval (twice)
ENTRY_MIN_M = 0.02           # shortest entry blend of a moving start, m (then x 4)
POLYGON_COS = math.cos(math.pi / 12.0)   # inscribed 12-gon of the acceleration disc


# --- inputs ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Waypoint:
    """
    One segment's end: the tool point (m, base_link) and how the tool gets there.

    rotation: the tool orientation to reach there (3x3), or None (position only: the roll of
    the previous waypoint is kept). path_type LIN or CIRC; circ_point (m) with circ_point_type
    VIA (the arc passes through it) or CENTER (the arc's centre). blend_radius_m: the radius of
    the sphere about this waypoint inside which the path is blended into the next segment
    (0: the tool stops here; ignored on the last waypoint).
    """

    position: np.ndarray
    rotation: Optional[np.ndarray] = None
    path_type: str = PATH_LIN
    circ_point: Optional[np.ndarray] = None
    circ_point_type: str = CIRC_VIA
    blend_radius_m: float = 0.0


@dataclass(frozen=True)
class CartesianLimits:
    """Tool-point speed (m/s) and acceleration (m/s^2) limits, at speed scale 1."""

    max_speed_m_s: float
    max_accel_m_s2: float


def validate_waypoints(waypoints: Sequence[Waypoint], field_name: str = 'waypoints') -> str:
    """Return '' if the waypoints are well formed, else the reason naming the field."""
    if len(waypoints) == 0:
        return f'{field_name}: empty (at least one waypoint is needed)'
    for k, w in enumerate(waypoints):
        name = f'{field_name}[{k}]'
        p = np.asarray(w.position, dtype=float)
        if p.shape != (3,):
            return f'{name}.position: expected 3 values, got shape {p.shape}'
        msg = bad_value_message(f'{name}.position', p, LENGTH_BOUND_M, 'm')
        if msg:
            return msg
        if w.rotation is not None:
            R = np.asarray(w.rotation, dtype=float)
            if R.shape != (3, 3) or not np.all(np.isfinite(R)):
                return f'{name}.orientation: not a finite rotation'
            if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or abs(np.linalg.det(R) - 1) > 1e-6:
                return f'{name}.orientation: not a rotation matrix'
        if w.path_type not in (PATH_LIN, PATH_CIRC):
            return (f'{name}.path_type: {w.path_type!r} is not LIN or CIRC (a PTP move is a '
                    f'joint move of its own, not part of a Cartesian sequence)')
        if w.path_type == PATH_CIRC:
            if w.circ_point is None:
                return f'{name}.circ_point: missing (CIRC needs a VIA or CENTER point)'
            c = np.asarray(w.circ_point, dtype=float)
            if c.shape != (3,):
                return f'{name}.circ_point: expected 3 values, got shape {c.shape}'
            msg = bad_value_message(f'{name}.circ_point', c, LENGTH_BOUND_M, 'm')
            if msg:
                return msg
            if w.circ_point_type not in CIRC_POINT_TYPES:
                return (f'{name}.circ_point_type: {w.circ_point_type!r} is not VIA or '
                        f'CENTER')
        r = w.blend_radius_m
        if not (isinstance(r, (int, float, np.floating)) and math.isfinite(r)
                and 0.0 <= r <= LENGTH_BOUND_M):
            return f'{name}.blend_radius: {r!r} must be finite and >= 0 m'
    return ''


# --- task-space pieces ----------------------------------------------------------------------
# Each piece is parameterised by u in [0, length]; derivs(u) -> p, dp/du, d2p/du2 (n, 3).

class _Line:
    def __init__(self, a, b, index):
        self.a, self.b, self.index = a, b, index
        d = b - a
        self.length = float(np.linalg.norm(d))
        self.t = d / self.length

    def derivs(self, u):
        u = np.asarray(u, dtype=float)
        p = self.a + u[:, None] * self.t
        return p, np.broadcast_to(self.t, p.shape), np.zeros_like(p)

    def u_at_distance(self, r, from_end):
        """Parameter of the point at distance r from the end (or the start); NaN if none."""
        if r >= self.length:
            return math.nan
        return self.length - r if from_end else r


class _Arc:
    def __init__(self, c, R, e1, e2, angle, index):
        self.c, self.R, self.e1, self.e2, self.angle = c, R, e1, e2, angle
        self.index = index
        self.length = R * angle

    def derivs(self, u):
        phi = np.asarray(u, dtype=float) / self.R
        cs, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
        radial = cs * self.e1 + sn * self.e2
        return (self.c + self.R * radial, -sn * self.e1 + cs * self.e2, -radial / self.R)

    def u_at_distance(self, r, from_end):
        """Parameter of the point at chord distance r from the end (or start); NaN if none."""
        x = r / (2.0 * self.R)
        if x > 1.0:
            return math.nan
        du = 2.0 * self.R * math.asin(x)
        if du > self.length:
            return math.nan
        return self.length - du if from_end else du


class _Blend:
    """Quintic Hermite p(tau), tau = u / length, G2 with both neighbours."""

    def __init__(self, p0, t0, k0, p1, t1, k1, index):
        ell = BLEND_TANGENT * float(np.linalg.norm(p1 - p0))
        self.length, self.index = ell, index
        V0, V1, A0, A1 = ell * t0, ell * t1, ell * ell * k0, ell * ell * k1
        D = p1 - p0
        self.c = np.array([p0, V0, 0.5 * A0,
                           10 * D - 6 * V0 - 4 * V1 - 0.5 * (3 * A0 - A1),
                           -15 * D + 8 * V0 + 7 * V1 + 0.5 * (3 * A0 - 2 * A1),
                           6 * D - 3 * V0 - 3 * V1 - 0.5 * (A0 - A1)])

    def derivs(self, u):
        tau = (np.asarray(u, dtype=float) / self.length)[:, None]
        c = self.c
        p = c[0] + tau * (c[1] + tau * (c[2] + tau * (c[3] + tau * (c[4] + tau * c[5]))))
        dp = c[1] + tau * (2 * c[2] + tau * (3 * c[3] + tau * (4 * c[4] + tau * 5 * c[5])))
        ddp = 2 * c[2] + tau * (6 * c[3] + tau * (12 * c[4] + tau * 20 * c[5]))
        return p, dp / self.length, ddp / (self.length * self.length)


@dataclass
class _Span:
    """A piece used over [u0, u1] of its own parameter, placed at s0 on the run."""

    piece: object
    u0: float
    u1: float
    s0: float
    roll: Tuple[float, float, float, float]   # r(u0), r(u1), dr/du at u0, at u1

    @property
    def length(self):
        return self.u1 - self.u0


@dataclass
class TaskRun:
    """
    A stretch of the path the tool follows without stopping: spans placed along s.

    ``evaluate(s)`` -> tool point p, dp/ds, d2p/ds2 (n, 3) and roll r, dr/ds, d2r/ds2 (n,).
    """

    spans: List[_Span] = field(default_factory=list)

    @property
    def length(self) -> float:
        return self.spans[-1].s0 + self.spans[-1].length if self.spans else 0.0

    def evaluate(self, s):
        s = np.asarray(s, dtype=float)
        n = s.size
        starts = np.array([sp.s0 for sp in self.spans])
        which = np.clip(np.searchsorted(starts, s, side='right') - 1, 0, len(self.spans) - 1)
        p, dp, ddp = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        r, dr, ddr = np.empty(n), np.empty(n), np.empty(n)
        for k in np.unique(which):
            sp = self.spans[k]
            m = which == k
            u = np.clip(s[m] - sp.s0, 0.0, sp.length)
            p[m], dp[m], ddp[m] = sp.piece.derivs(sp.u0 + u)
            r[m], dr[m], ddr[m] = _hermite5(sp.roll, sp.length, u)
        return p, dp, ddp, r, dr, ddr

    def span_index(self, s: float) -> int:
        """Return the waypoint index of the segment (or blend) at s."""
        starts = [sp.s0 for sp in self.spans]
        k = max(0, min(len(starts) - 1, int(np.searchsorted(starts, s, side='right')) - 1))
        return self.spans[k].piece.index


def _hermite5(roll, length, u):
    """
    Return r, dr/du, d2r/du2 of the roll on [0, length] from (r0, r1, dr0, dr1).

    A quintic Hermite with d2r/du2 = 0 at both ends: the roll is C2 along the path (its
    second derivative is 0 on the linear pieces and continuous into a blend), so the wrist's
    jerk stays bounded at the blend's ends; with dr0 = dr1 = (r1 - r0) / length it is the
    straight line itself. Coefficients (t = u / length, a = dr0 h, b = dr1 h, D = r1 - r0 - a,
    E = b - a): r = r0 + a t + (10 D - 4 E) t^3 + (7 E - 15 D) t^4 + (6 D - 3 E) t^5.
    """
    r0, r1, m0, m1 = roll
    if length <= 0.0:
        z = np.zeros_like(u)
        return z + r0, z, z
    h = length
    t = u / h
    a, b = m0 * h, m1 * h
    D, E = r1 - r0 - a, b - a
    c3, c4, c5 = 10.0 * D - 4.0 * E, 7.0 * E - 15.0 * D, 6.0 * D - 3.0 * E
    r = r0 + t * (a + t * t * (c3 + t * (c4 + t * c5)))
    dr = (a + t * t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5))) / h
    ddr = t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)) / (h * h)
    return r, dr, ddr


def _unit(v):
    return v / np.linalg.norm(v)


def _circ_piece(a, w, index, name):
    """(piece, '') for a CIRC segment from a to waypoint w, or (None, reason)."""
    b = np.asarray(w.position, dtype=float)
    c = np.asarray(w.circ_point, dtype=float)
    if w.circ_point_type == CIRC_CENTER:
        ra, rb = np.linalg.norm(a - c), np.linalg.norm(b - c)
        if ra < MIN_SEGMENT_M:
            return None, f'{name}.circ_point: the CENTER is the start point (radius 0)'
        if abs(ra - rb) > CIRC_RADIUS_TOL_M:
            return None, (f'{name}.circ_point: start and goal are {ra:.6g} m and {rb:.6g} m '
                          f'from the CENTER: not on one circle (tolerance '
                          f'{CIRC_RADIUS_TOL_M:g} m)')
        e1 = (a - c) / ra
        v = (b - c) / rb
        cos_t = float(np.clip(e1 @ v, -1.0, 1.0))
        perp = v - cos_t * e1
        if np.linalg.norm(perp) < HALF_CIRCLE_SIN:
            what = 'a half circle' if cos_t < 0 else 'no arc (start = goal)'
            return None, (f'{name}.circ_point: start, CENTER and goal are collinear: '
                          f'{what}, its plane is undetermined (use a VIA point)')
        return _Arc(c, ra, e1, _unit(perp), math.acos(cos_t), index), ''
    # VIA: the circle through a, c, b
    u, v = c - a, b - a
    n = np.cross(u, v)
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < MIN_SEGMENT_M or nv < MIN_SEGMENT_M or np.linalg.norm(c - b) < MIN_SEGMENT_M \
            or np.linalg.norm(n) < COLLINEAR_SIN * nu * nv:
        return None, (f'{name}.circ_point: start, VIA point and goal are collinear or '
                      f'coincide: no circle through them')
    # circumcentre: a + (|u|^2 v x n... ) standard formula
    n2 = n @ n
    centre = a + (np.cross(n, u) * (v @ v) + np.cross(v, n) * (u @ u)) / (2.0 * n2)
    R = float(np.linalg.norm(a - centre))
    e1 = (a - centre) / R
    e2 = _unit(np.cross(_unit(n), e1))      # direction of travel from a towards c (then b)

    def angle_of(x):
        d = x - centre
        return math.atan2(float(d @ e2), float(d @ e1)) % (2.0 * math.pi)
    return _Arc(centre, R, e1, e2, angle_of(b), index), ''


def _segment_pieces(p_start, waypoints, field_name):
    """([piece per waypoint], '') or (None, reason naming the waypoint)."""
    pieces = []
    a = np.asarray(p_start, dtype=float)
    for k, w in enumerate(waypoints):
        name = f'{field_name}[{k}]'
        b = np.asarray(w.position, dtype=float)
        if w.path_type == PATH_CIRC:
            piece, reason = _circ_piece(a, w, k, name)
            if piece is None:
                return None, reason
        else:
            if np.linalg.norm(b - a) < MIN_SEGMENT_M:
                return None, (f'{name}.position: zero-length segment (the tool is already '
                              f'there, {np.linalg.norm(b - a):.3g} m away)')
            piece = _Line(a, b, k)
        if piece.length < MIN_SEGMENT_M:
            return None, f'{name}: zero-length segment'
        pieces.append(piece)
        a = b
    return pieces, ''


def _end_derivs(piece, u):
    p, dp, ddp = piece.derivs(np.array([u]))
    return p[0], dp[0], ddp[0]


def build_runs(p_start, rolls, waypoints, field_name='waypoints', entry=None,
               roll_free=()):
    """
    Return (runs, '') or (None, reason): the path as runs of spans (module docstring).

    p_start (3,): the tool point at the start; rolls: joint4 at the start and at each
    waypoint (len(waypoints) + 1); entry: None, or (unit tangent (3,), dr/ds, length m) of a
    moving start, which then begins with an entry blend joining the first segment that far
    along it (at most half of it); roll_free (bool per waypoint): a waypoint without an
    orientation. With an entry, the leading free waypoints take the roll where the current
    roll rate, brought to 0 at a constant rate over the entry, leaves it.
    """
    pieces, reason = _segment_pieces(p_start, waypoints, field_name)
    if pieces is None:
        return None, reason
    n = len(pieces)
    radii = [float(waypoints[k].blend_radius_m) if k < n - 1 else 0.0 for k in range(n)]
    # trimmed parameter range of each piece: [lo, hi]
    lo = [0.0] * n
    hi = [p.length for p in pieces]
    for k in range(n - 1):
        r = radii[k]
        if r <= 0.0:
            continue
        name = f'{field_name}[{k}].blend_radius'
        ua = pieces[k].u_at_distance(r, True)
        ub = pieces[k + 1].u_at_distance(r, False)
        if not (math.isfinite(ua) and math.isfinite(ub)):
            return None, f'{name}: {r:g} m is larger than a segment at this corner'
        hi[k], lo[k + 1] = ua, ub
    for k in range(1, n):
        if lo[k] > hi[k] - MIN_SEGMENT_M:
            return None, (f'{field_name}[{k - 1}].blend_radius: the blends at both ends of '
                          f'segment {field_name}[{k}] overlap (radii {radii[k - 1]:g} m and '
                          f'{radii[k]:g} m, segment {pieces[k].length:.4g} m)')
    d_entry = None
    if entry is not None:
        d_entry = lo[0] + min(max(ENTRY_MIN_M, entry[2]), 0.5 * (hi[0] - lo[0]))
        chord = float(np.linalg.norm(_end_derivs(pieces[0], d_entry)[0] - p_start))
        rolls = list(rolls)
        r_start = rolls[0]
        if len(roll_free) and roll_free[0]:
            rolls[0] = r_start + 0.5 * entry[1] * chord
        k = 0
        while k < n and k < len(roll_free) and roll_free[k]:
            rolls[k + 1] = rolls[0]
            k += 1
    # roll: linear in u along each piece, from rolls[k] to rolls[k + 1]
    slopes = [(rolls[k + 1] - rolls[k]) / pieces[k].length for k in range(n)]

    def roll_at(k, u):
        return rolls[k] + slopes[k] * u

    runs, run, s = [], TaskRun(), 0.0
    if entry is not None:
        tangent, droll0, _ = entry
        first = pieces[0]
        d = d_entry
        p1, t1, k1 = _end_derivs(first, d)
        blend = _Blend(np.asarray(p_start, float), tangent, np.zeros(3), p1, t1, k1, 0)
        run.spans.append(_Span(blend, 0.0, blend.length, 0.0,
                               (r_start, roll_at(0, d), droll0, slopes[0])))
        s = blend.length
        lo[0] = d
    for k, piece in enumerate(pieces):
        run.spans.append(_Span(piece, lo[k], hi[k], s,
                               (roll_at(k, lo[k]), roll_at(k, hi[k]), slopes[k], slopes[k])))
        s += hi[k] - lo[k]
        if k == n - 1:
            break
        _, ta, ka = _end_derivs(piece, hi[k])
        pb, tb, kb = _end_derivs(pieces[k + 1], lo[k + 1])
        if radii[k] > 0.0:
            if ta @ tb < REVERSAL_COS:
                return None, (f'{field_name}[{k}].blend_radius: the path turns back at this '
                              f'corner (by {math.degrees(math.acos(float(ta @ tb))):.1f} '
                              f'deg): a blend cannot join the segments')
            pa = _end_derivs(piece, hi[k])[0]
            blend = _Blend(pa, ta, ka, pb, tb, kb, k)
            run.spans.append(_Span(blend, 0.0, blend.length, s,
                                   (roll_at(k, hi[k]), roll_at(k + 1, lo[k + 1]), slopes[k],
                                    slopes[k + 1])))
            s += blend.length
        elif np.linalg.norm(np.cross(ta, tb)) > STOP_TANGENT_SIN or ta @ tb < 0 \
                or abs(slopes[k] - slopes[k + 1]) > 1e-9:
            runs.append(run)          # a corner the tool must stop at
            run, s = TaskRun(), 0.0
    runs.append(run)
    return runs, ''


# --- joint paths ----------------------------------------------------------------------------

@dataclass(frozen=True)
class JointPath:
    """
    A sampled joint path of one run: what the timing and a collision checker take.

    s (K,) path parameter (m, from the run's start, strictly increasing); q, dq, ddq (K, 4)
    motor order (dq/ds, d2q/ds2); p, dp, ddp (K, 3) the programmed tool point and its
    derivatives. Joint-space chords between consecutive samples keep the tool within
    DEVIATION_TOL_M of the programmed path (module docstring).
    """

    s: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    p: np.ndarray
    dp: np.ndarray
    ddp: np.ndarray


JOINT_PATH_FIELDS = ('s', 'q', 'dq', 'ddq', 'p', 'dp', 'ddp')


@dataclass(frozen=True)
class JointPathResult:
    """
    Result of :meth:`CartesianPlanner.joint_path`.

    success, reason (REASONS), message (names the field, or the path parameter, the pose and
    the reason); fraction of the path achieved before the first failure (1.0 on success);
    runs: the JointPath of each run (on failure: the runs achieved, the last one cut at the
    last valid sample); s_total (m): the programmed path's length.
    """

    success: bool
    reason: str
    message: str
    fraction: float
    runs: Tuple[JointPath, ...] = ()
    s_total: float = 0.0


def _fail(reason, message, fraction=0.0, runs=(), s_total=0.0):
    return JointPathResult(False, reason, message, fraction, tuple(runs), s_total)


# --- timing ---------------------------------------------------------------------------------

PROFILE_CARTESIAN = 'cartesian'
TIMING_STEP_M = 0.025       # the timing grid: at most this far apart along s ...
TIMING_CHANGE = 0.2          # ... and closer where |dq/ds| or |d2p/ds2| change by more (x)
PLAN_KNOT_DT_S = 2e-3        # knots of a braking pre-phase turned into samples
MOVING_SPEED_M_S = 1e-4      # a start whose tool moves slower than this is braked first


@dataclass(frozen=True)
class CartesianPlanResult:
    """
    Result of :meth:`CartesianPlanner.plan`.

    success, reason, message; fraction (MoveIt's); plan: a trajectory.SampledPlan ending at
    rest (on a geometric failure with allow_partial: the achieved part, success still False);
    path: the JointPathResult it was timed on; note: how a moving start was taken over.
    """

    success: bool
    reason: str
    message: str
    fraction: float
    plan: Optional[SampledPlan] = None
    path: Optional[JointPathResult] = None
    note: str = ''

    def plan_result(self) -> PlanResult:
        """Return the trajectory.PlanResult of this plan (what a timeline installs)."""
        return PlanResult(self.success, self.reason, self.message if not self.success
                          else self.note, self.plan if self.success else None)


def timing_constraints(jp: JointPath, limits: CartesianLimits):
    """
    Return sd_max (K,) and accel_rows of the tool speed and acceleration limits.

    At speed scale 1 (parameterize_path stretches the plan by 1/s: speed x s, acceleration
    x s^2). The acceleration a = dp sdd + ddp sd^2 splits into the tangential part
    |dp| sdd + (t . ddp) sd^2 and the normal part |ddp_perp| sd^2; |a| <= a_max is the disc
    in that plane, replaced by its inscribed regular 12-gon (6 rows lo <= . <= hi).
    """
    speed = np.linalg.norm(jp.dp, axis=1)
    t_hat = jp.dp / speed[:, None]
    along = np.sum(t_hat * jp.ddp, axis=1)
    normal = np.linalg.norm(jp.ddp - along[:, None] * t_hat, axis=1)
    sd_max = limits.max_speed_m_s / speed
    angles = np.radians([15.0, 45.0, 75.0, 105.0, 135.0, 165.0])
    ct, st = np.cos(angles), np.sin(angles)
    A = speed[:, None] * ct
    B = along[:, None] * ct + normal[:, None] * st
    hi = np.full(A.shape, limits.max_accel_m_s2 * POLYGON_COS)
    return sd_max, (A, B, -hi, hi)


CHECK_DT_S = 1e-3            # the kinematic check of a timed run: every sample at 1 kHz
STRETCH_MARGIN = 0.99        # a run over its limits is slowed to this share of the limit
JERK_SHARE = 0.25            # of each joint's jerk limit for each of the path's jerk terms
LOCAL_ROUNDS = 4             # re-timings with the speed capped where the limits were exceeded
LOCAL_MARGIN = 0.97          # ... to this share of the speed there over the excess


def limit_factors(robot, plan, limits: CartesianLimits, speed_scale: float):
    """
    Return (q, qd, f): f (n,) the factor by which each sample exceeds its limits.

    At 1 kHz, or at the plan's own knots when they are at most 2 ms apart.

    f = max of |qd| / v, sqrt(|qdd| / a), cbrt(|jerk| / j) per joint (jerk by differences of
    qdd, on both samples), tool speed |J_p qd| / v_max and sqrt(tool acceleration / a_max)
    (second differences of the fk points), all at speed_scale; f <= 1 within the limits. A
    plan slowed by max f (velocities / f, accelerations / f^2, jerk / f^3) is within them.
    """
    lim = KinematicLimits.from_description(robot.description, speed_scale)
    knots = getattr(plan, 't', None)
    if knots is not None and np.max(np.diff(knots)) <= 2.0 * CHECK_DT_S + 1e-12:
        # a sampled plan with knots at least every 2 ms: its own values (the
        # parameterisation checks its joints at 1 kHz itself)
        t, q, qd, qdd = knots, plan.q, plan.qd, plan.qdd
    else:
        t = np.append(np.arange(0.0, plan.duration_s, CHECK_DT_S), plan.duration_s)
        q, qd, qdd = plan.sample_arrays(t)
    dt = np.diff(t)[:, None]
    f = np.maximum(np.max(np.abs(qd) / lim.velocity, axis=1),
                   np.sqrt(np.max(np.abs(qdd) / lim.acceleration, axis=1)))
    v_tool = np.linalg.norm(np.einsum('nij,nj->ni', robot.jacobian(q)[:, :3], qd), axis=1)
    f = np.maximum(f, v_tool / (limits.max_speed_m_s * speed_scale))
    if t.size > 1:
        fj = np.cbrt(np.max(np.abs(np.diff(qdd, axis=0)) / dt / lim.jerk, axis=1))
        f[1:] = np.maximum(f[1:], fj)
        f[:-1] = np.maximum(f[:-1], fj)
    if t.size > 2:
        p = robot.fk(q)[:, :3, 3]
        h0, h1 = dt[:-1, 0], dt[1:, 0]
        acc = 2.0 * ((p[2:] - p[1:-1]) / h1[:, None] - (p[1:-1] - p[:-2]) / h0[:, None]) \
            / (h0 + h1)[:, None]
        f[1:-1] = np.maximum(f[1:-1], np.sqrt(np.linalg.norm(acc, axis=1)
                                              / (limits.max_accel_m_s2 * speed_scale ** 2)))
    return q, qd, f


def limit_excess(robot, plan, limits: CartesianLimits, speed_scale: float) -> float:
    """Return the largest factor of :func:`limit_factors` (<= 1: within the limits)."""
    return float(np.max(limit_factors(robot, plan, limits, speed_scale)[2]))


def stretched(plan: SampledPlan, factor: float) -> SampledPlan:
    """Return the plan slowed by factor >= 1: t x f, qd / f, qdd / f^2 (the same path)."""
    return SampledPlan(plan.t * factor, plan.q, plan.qd / factor, plan.qdd / factor ** 2,
                       profile=plan.profile)


def _parameterize(robot, path, **kwargs) -> PlanResult:
    """
    Call time_optimal.parameterize_path; an exception it raises becomes a failed result.

    The boundary to another planner (as for ruckig's RuntimeError): a goal or a service
    request gets an answer, and a moving start falls back to braking first.
    """
    try:
        return parameterize_path(robot, path, **kwargs)
    except Exception as exc:      # noqa: B902 (any error of the parameterisation)
        return PlanResult(False, REASON_TIMING, f'time_optimal.parameterize_path raised '
                                                f'{exc!r}')


def _concatenate(plans):
    """One SampledPlan of plans run one after the other (each ends at rest)."""
    if len(plans) == 1:
        return plans[0]
    ts, qs, qds, qdds, t0 = [], [], [], [], 0.0
    for k, pl in enumerate(plans):
        sl = slice(0 if k == 0 else 1, None)
        ts.append(pl.t[sl] + t0)
        qs.append(pl.q[sl])
        qds.append(pl.qd[sl])
        qdds.append(pl.qdd[sl])
        t0 += pl.duration_s
    return SampledPlan(np.concatenate(ts), np.concatenate(qs), np.concatenate(qds),
                       np.concatenate(qdds), profile=PROFILE_CARTESIAN)


def _as_samples(plan):
    """
    Return a braking (ruckig) plan as a SampledPlan.

    Its values every PLAN_KNOT_DT_S and at its phase switches, so that the quintic Hermite
    between knots reproduces its piecewise cubic exactly.
    """
    n = max(1, int(math.ceil(plan.duration_s / PLAN_KNOT_DT_S)))
    t = np.union1d(np.linspace(0.0, plan.duration_s, n + 1), plan.breakpoints())
    t = t[np.concatenate(([True], np.diff(t) > 1e-9))]
    q, qd, qdd = plan.sample_arrays(t)
    qd[-1], qdd[-1] = 0.0, 0.0
    return SampledPlan(t, q, qd, qdd, profile=PROFILE_CARTESIAN)


class CartesianPlanner:
    """Cartesian paths for one robot (the fixed model; no per-call state)."""

    def __init__(self, robot) -> None:
        self.robot = robot
        self.desc = robot.description
        self.d2, self.L = float(robot.geometry.d2), float(robot.geometry.L)
        # distance to the seed on joint1 only: with the seed's joint1 on the wanted shoulder
        # branch, that branch comes first (the other one lies pi away)
        self._solver = IkSolver(robot.geometry, robot.description, weights=(1.0, 0.0, 0.0, 0.0))

    # --- one point set on one branch ---------------------------------------------------------
    def _branch_q(self, p, branch):
        """Motor angles (n, 4; joint4 NaN) on `branch` (+1 front, -1 back) and a status code."""
        n = p.shape[0]
        seed = np.zeros((n, 4))
        base = np.arctan2(p[:, 1], p[:, 0])
        seed[:, 0] = np.remainder(base + (0.0 if branch > 0 else math.pi) + math.pi,
                                  2.0 * math.pi) - math.pi
        res = self._solver.solve_batch(p, seed=seed, position_only=True)
        q = res.q.copy()
        reason = np.array(res.reason, dtype=object)
        with np.errstate(invalid='ignore'):
            rho = self.d2 * np.cos(q[:, 1]) - self.L * np.cos(q[:, 2])
            other = res.success & ~(rho * branch > 0.0)
        # the wanted branch failed (joint1 outside its window there): the other came back
        reason[other] = REASON_JOINT_LIMITS
        axis = np.hypot(p[:, 0], p[:, 1]) <= 1e-12
        reason[axis & res.success] = REASON_SINGULAR
        ok = res.success & ~other & ~axis
        q[~ok, :3] = np.nan
        return q, ok, reason

    def _points(self, run, s, branch, q_prev):
        """Evaluate the run at s: (p, dp, ddp, q with roll, ok mask, reason per sample)."""
        p, dp, ddp, r, dr, ddr = run.evaluate(s)
        q, ok, reason = self._branch_q(p, branch)
        q[:, 3] = r
        lim = within_limits(self.desc, np.where(np.isnan(q), 0.0, q)) if len(q) else ok
        bad_lim = ok & ~lim
        reason[bad_lim] = REASON_JOINT_LIMITS
        ok = ok & lim
        # continuity of the branch: joint1 may not jump (the path crossed rho = 0)
        q1 = np.concatenate(([q_prev[0]], q[:, 0]))
        jump = np.abs(np.diff(q1)) > AXIS_JUMP_RAD
        jump &= ok
        ok = ok & ~jump
        reason[jump] = REASON_SINGULAR
        return (p, dp, ddp, dr, ddr), q, ok, reason

    def _first_failure(self, run, s_good, s_bad, branch, q_good):
        """
        Locate the first failing point in (s_good, s_bad]: (s_last_good, s_fail, reason, q).

        Two dense refinements (REFINE_POINTS each); a joint1 jump that survives them is a
        crossing of the shoulder axis.
        """
        s_fail, reason = s_bad, REASON_SINGULAR
        for _ in range(2):
            s = np.linspace(s_good, s_bad, REFINE_POINTS + 1)[1:]
            _, q, ok, why = self._points(run, s, branch, q_good)
            i = int(np.argmin(ok)) if not ok.all() else len(s) - 1
            if ok.all():      # the failure was between samples only (a joint1 jump resolved)
                return None
            if i > 0:
                s_good, q_good = float(s[i - 1]), q[i - 1]
            s_bad, s_fail, reason = float(s[i]), float(s[i]), why[i]
        return s_good, s_fail, reason, q_good

    def _explain(self, run, s_fail, reason, branch, field_name):
        """Return the failure message: the segment, s, the pose and why."""
        p, _, _, r, _, _ = run.evaluate(np.array([s_fail]))
        p = p[0]
        where = (f'{field_name}[{run.span_index(s_fail)}]: at s = {s_fail:.4f} m, tool point '
                 f'({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m')
        shoulder = 'front' if branch > 0 else 'back'
        if reason == REASON_SINGULAR:
            return (f'{where}: the path crosses the shoulder singularity (rho = 0: the tool '
                    f'point on the base axis z0)')
        res = self.robot.ik(p, position_only=True)
        if reason == REASON_OUT_OF_REACH:
            return f'{where}: outside the workspace ({res.message})'
        why = ''
        for b in res.branches:
            if b.shoulder == shoulder and b.elbow == 'open':
                if b.status:
                    why = b.message
                else:
                    q = np.array(b.q[:3] + (float(r[0]),))
                    why = check_limits(self.desc, q).message or b.message
        return (f'{where}: {"parallelogram" if reason == REASON_PARALLELOGRAM else "joint"} '
                f'limit on the {shoulder} shoulder branch ({why or reason})')

    def _derivatives(self, q, dp, ddp, dr, ddr):
        """dq/ds, d2q/ds2 (n, 4) from the arm's first and second order kinematics."""
        d2, L = self.d2, self.L
        t1, t2, t5 = q[:, 0], q[:, 1], q[:, 2]
        c1, s1, c2, s2, c5, s5 = (np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2), np.cos(t5),
                                  np.sin(t5))
        rho = d2 * c2 - L * c5
        det = d2 * L * (s5 * c2 - s2 * c5)
        # cylindrical components: e_r = (c1, s1, 0), e_t = (-s1, c1, 0), e_z
        rho_d = dp[:, 0] * c1 + dp[:, 1] * s1
        tan_d = -dp[:, 0] * s1 + dp[:, 1] * c1
        z_d = dp[:, 2]
        a1 = tan_d / rho
        a2 = (L * c5 * rho_d - L * s5 * z_d) / det
        a5 = (d2 * c2 * rho_d - d2 * s2 * z_d) / det
        rho_dd = ddp[:, 0] * c1 + ddp[:, 1] * s1 + rho * a1 * a1
        tan_dd = -ddp[:, 0] * s1 + ddp[:, 1] * c1
        b1 = (tan_dd - 2.0 * rho_d * a1) / rho
        r1 = rho_dd + d2 * c2 * a2 * a2 - L * c5 * a5 * a5
        r2 = ddp[:, 2] - d2 * s2 * a2 * a2 + L * s5 * a5 * a5
        b2 = (L * c5 * r1 - L * s5 * r2) / det
        b5 = (d2 * c2 * r1 - d2 * s2 * r2) / det
        return np.stack([a1, a2, a5, dr], axis=1), np.stack([b1, b2, b5, ddr], axis=1)

    def _chord_deviation(self, run, s, q):
        """Tool deviation (m) at the joint-space midpoint of each interval."""
        qm = 0.5 * (q[1:] + q[:-1])
        pm = self.robot.fk(qm)[:, :3, 3]
        p_ideal = run.evaluate(0.5 * (s[1:] + s[:-1]))[0]
        return np.linalg.norm(pm - p_ideal, axis=1)

    def joint_path(self, q_start: ArrayLike, waypoints: Sequence[Waypoint], *,
                   max_step_m: float = 0.0, position_only: bool = False,
                   orientation_tolerance: float = 1e-5, field_name: str = 'waypoints',
                   entry: Optional[Tuple[np.ndarray, float, float]] = None) -> JointPathResult:
        """
        Sample the joint path from q_start through the waypoints (the function to check).

        On one branch (q_start's shoulder), refined to DEVIATION_TOL_M (module docstring);
        max_step_m > 0 caps the spacing of the samples (MoveIt's max_step). position_only:
        the waypoints' orientations are ignored and the roll stays q_start's. entry: see
        :func:`build_runs` (a moving start). Failures are data: JointPathResult.
        """
        q_start = np.asarray(q_start, dtype=float)
        if q_start.shape != (4,):
            raise ValueError(f'q_start: expected shape (4,) in motor order {MOTOR_JOINTS}, '
                             f'got {q_start.shape}')
        msg = validate_waypoints(waypoints, field_name)
        if not msg and not (isinstance(max_step_m, (int, float, np.floating))
                            and math.isfinite(max_step_m) and max_step_m >= 0.0
                            and (max_step_m == 0.0 or max_step_m >= MIN_STEP_M)):
            msg = f'max_step: {max_step_m!r} must be 0 (default) or a length >= {MIN_STEP_M:g} m'
        if msg:
            return _fail(REASON_INVALID_INPUT, msg)
        check = check_limits(self.desc, q_start)
        if not check.ok:
            return _fail(check.reason, f'start_state: {check.message}')
        rho0 = self.d2 * math.cos(q_start[1]) - self.L * math.cos(q_start[2])
        if abs(rho0) < 1e-9:
            return _fail(REASON_SINGULAR, f'start_state: the tool point is on the base axis '
                                          f'(rho = {rho0:.3g} m): no shoulder branch to keep')
        branch = 1.0 if rho0 > 0.0 else -1.0
        p_start = self.robot.fk(q_start)[:3, 3]
        rolls, msg = self._rolls(q_start, waypoints, branch, position_only,
                                 orientation_tolerance, field_name)
        if msg:
            return _fail(REASON_ORIENTATION, msg)
        free = [position_only or w.rotation is None for w in waypoints]
        runs, msg = build_runs(p_start, rolls, waypoints, field_name, entry, free)
        if runs is None:
            return _fail(REASON_INVALID_INPUT, msg)
        total = sum(r.length for r in runs)
        done, q, s_done = [], q_start, 0.0
        for run in runs:
            jp, failure = self.sample_run(run, q, branch, max_step_m, field_name)
            if failure is not None:
                s_good, _, reason, message = failure
                if jp is not None:
                    done.append(jp)
                return _fail(reason, message, (s_done + s_good) / total, done, total)
            done.append(jp)
            q, s_done = jp.q[-1], s_done + run.length
        return JointPathResult(True, REASON_OK, '', 1.0, tuple(done), total)

    def _rolls(self, q_start, waypoints, branch, position_only, tol, field_name):
        """(joint4 at the start and at each waypoint, '') or (None, ORIENTATION reason)."""
        pos = np.array([np.asarray(w.position, dtype=float) for w in waypoints])
        qb, ok, _ = self._branch_q(pos, branch)
        rolls = [float(q_start[3])]
        shoulder = 'front' if branch > 0 else 'back'
        for k, w in enumerate(waypoints):
            if position_only or w.rotation is None or not ok[k]:
                rolls.append(rolls[-1])     # unreachable: the sampling says where and why
                continue
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = w.rotation, pos[k]
            seed = np.append(qb[k, :3], rolls[-1])
            res = self.robot.ik(T, seed=seed)
            best = None
            for sol, err in zip(res.solutions, res.orientation_errors):
                if np.max(np.abs(sol[:3] - qb[k, :3])) < 1e-6:
                    if best is None or err < best[1] - 1e-12:
                        best = (sol, err)
            if best is None or best[1] > tol:
                err = 'no solution' if best is None else f'{best[1]:.6g} rad away'
                return None, (f'{field_name}[{k}].orientation: not reachable on the {shoulder} '
                              f'shoulder branch of the path (closest orientation: {err}, '
                              f'tolerance {tol:g} rad)')
            rolls.append(float(best[0][3]))
        return rolls, ''

    def timing_grid(self, jp: JointPath) -> np.ndarray:
        """
        Return the indices of the samples the timing works on (a subset: cheaper timing).

        At most TIMING_STEP_M apart, closer where |dq/ds| or the path curvature |d2p/ds2|
        change by more than TIMING_CHANGE (near a singularity, on blends); then each interval
        whose quintic Hermite midpoint (what the plan follows between knots) deviates from
        the programmed path by more than DEVIATION_TOL_M / 10 gets its middle sample back.
        """
        s = jp.s
        speed = np.linalg.norm(jp.dq, axis=1)
        curv = np.linalg.norm(jp.ddp, axis=1)
        curv_scale = max(float(curv.max()), 1e-9)
        keep = [0]
        for i in range(1, s.size - 1):
            j = keep[-1]
            if (s[i + 1] - s[j] > TIMING_STEP_M
                    or abs(speed[i] - speed[j]) > TIMING_CHANGE * max(speed[j], 1e-9)
                    or abs(curv[i] - curv[j]) > TIMING_CHANGE * curv_scale):
                keep.append(i)
        keep.append(s.size - 1)
        idx = np.array(keep)
        for _ in range(8):
            spline = QuinticHermite(s[idx], jp.q[idx], jp.dq[idx], jp.ddq[idx])
            mid = np.clip((idx[:-1] + idx[1:]) // 2, 0, s.size - 1)
            wide = idx[1:] - idx[:-1] > 1
            if not wide.any():
                break
            qm = spline(s[mid])[0]
            dev = np.linalg.norm(self.robot.fk(qm)[:, :3, 3] - jp.p[mid], axis=1)
            bad = wide & (dev > 0.1 * DEVIATION_TOL_M)
            if not bad.any():
                break
            idx = np.union1d(idx, mid[bad])
        return idx

    def time_run(self, jp: JointPath, limits: CartesianLimits, speed_scale: float,
                 sd_start: float = 0.0, torque_margin: Optional[float] = None) -> PlanResult:
        """
        Time one run: time_optimal.parameterize_path with the tool limits, checked at 1 kHz.

        The timing is second order (it bounds sd and sdd); the jerk of a path followed at
        constant speed is d3q/ds3 sd^3, so where the joint path's third derivative is large
        (on a tight blend, near a singularity) sd is also bounded by (jerk limit /
        |d3q/ds3|)^(1/3) per joint, from differences of d2q/ds2 on the dense samples (the
        smallest over the samples next to each grid point). A run still above a limit at
        1 kHz (:func:`limit_excess`) is slowed down as a whole.
        """
        klim = KinematicLimits.from_description(self.desc)
        share = JERK_SHARE * klim.jerk
        with np.errstate(divide='ignore', invalid='ignore'):
            dddq = np.gradient(jp.ddq, jp.s, axis=0) if jp.s.size > 2 else np.zeros_like(jp.q)
            sd_jerk = np.min(np.cbrt(share / np.abs(dddq)), axis=1)
        idx = self.timing_grid(jp)
        # the smallest bound between each grid point and its neighbours
        lo_win = np.minimum.reduceat(sd_jerk, idx)
        sd_j = np.minimum(lo_win, np.append(np.inf, lo_win[:-1]))
        jp = JointPath(*(getattr(jp, f)[idx] for f in JOINT_PATH_FIELDS))
        sd_max, rows = timing_constraints(jp, limits)
        sd_max = np.minimum(sd_max, sd_j)
        if sd_start == 0.0:
            # the cross term 3 d2q/ds2 sd sdd of the jerk, with sd <= its bound sd_ub:
            # |sdd| <= share / (3 |d2q/ds2| sd_ub) (from rest only: with a given start speed
            # the bound may leave no way to slow down in time)
            with np.errstate(divide='ignore', invalid='ignore'):
                sd_ub = np.minimum(sd_max, np.min(klim.velocity / np.abs(jp.dq), axis=1))
                sdd_ub = np.min(share / (3.0 * np.abs(jp.ddq) * sd_ub[:, None]), axis=1)
            sdd_ub = np.where(np.isfinite(sdd_ub), np.minimum(sdd_ub, 1e6), 1e6)[:, None]
            rows = tuple(np.hstack([r, x]) for r, x in zip(
                rows, (np.ones_like(sdd_ub), np.zeros_like(sdd_ub), -sdd_ub, sdd_ub)))
        path = GeometricPath(jp.s - jp.s[0], jp.q, jp.dq, jp.ddq)
        scale = float(speed_scale)
        cap = sd_max.copy()
        for k in range(LOCAL_ROUNDS + 1):
            res = _parameterize(self.robot, path, speed_scale=scale,
                                torque_margin=torque_margin, respect_kinematic_limits=True,
                                sd_max=cap, accel_rows=rows, sd_start=sd_start)
            if not res.success:
                return res
            # the timing bounds sd and sdd on its grid; checked at 1 kHz, where a sample is
            # above a limit (jerk on a tight blend, averaging by the torque-rate filter) the
            # path speed at the nearest grid points is capped and the run re-timed
            q, qd, f = limit_factors(self.robot, res.plan, limits, speed_scale)
            excess = float(np.max(f))
            if excess <= 1.0:
                return res
            if excess <= 1.0 + 5e-2 or k == LOCAL_ROUNDS:
                break
            over = np.flatnonzero(f > 1.0)
            d = np.linalg.norm(q[over, None, :] - path.q[None, :, :], axis=2)
            g = np.argmin(d, axis=1)
            with np.errstate(divide='ignore', invalid='ignore'):
                sd_now = np.linalg.norm(qd[over], axis=1) / np.linalg.norm(path.dq[g], axis=1)
            want = sd_now / scale / f[over] * LOCAL_MARGIN
            # only where the path moves (near rest a speed cap changes nothing)
            want = np.where(np.isfinite(want) & (sd_now / scale > 0.1 * cap[g]), want, np.inf)
            if not np.isfinite(want).any():
                break
            for shift in (-1, 0, 1):
                gi = np.clip(g + shift, 0, cap.size - 1)
                np.minimum.at(cap, gi, want)
        # what is left over: the whole run slowed down, stretched when it starts at rest,
        # else re-timed at a lower speed scale (a stretch would change the start velocity)
        for _ in range(3):
            if sd_start == 0.0:
                plan = stretched(res.plan, excess / STRETCH_MARGIN)
                return PlanResult(True, REASON_OK, res.message, plan)
            scale *= STRETCH_MARGIN / excess
            res = _parameterize(self.robot, path, speed_scale=scale,
                                torque_margin=torque_margin, respect_kinematic_limits=True,
                                sd_max=cap, accel_rows=rows, sd_start=sd_start)
            if not res.success:
                return res
            excess = limit_excess(self.robot, res.plan, limits, speed_scale)
            if excess <= 1.0:
                return res
        return PlanResult(False, REASON_TIMING, f'the timing stays above the limits at 1 kHz '
                                                f'(by a factor {excess:.4g})')

    def plan(self, start: MotionState, waypoints: Sequence[Waypoint],
             limits: CartesianLimits, *, speed_scale: float = 1.0, max_step_m: float = 0.0,
             position_only: bool = False, orientation_tolerance: float = 1e-5,
             torque_margin: Optional[float] = None, field_name: str = 'waypoints',
             allow_partial: bool = False) -> CartesianPlanResult:
        """
        Plan the Cartesian path from `start` (any state) through the waypoints, timed.

        Geometry and joint path: :meth:`joint_path`; timing: :meth:`time_run` per run, the
        runs one after the other. A moving start (module docstring): an entry blend tangent
        to the current tool velocity, timed from that speed; else (or if that timing fails)
        a brake to rest first. allow_partial: on a geometric failure, the achieved part is
        still timed and returned in `plan` (MoveIt's compute_cartesian_path).
        """
        if start.is_at_rest():
            return self._plan_from(start.q, None, 0.0, waypoints, limits, speed_scale,
                                   max_step_m, position_only, orientation_tolerance,
                                   torque_margin, field_name, allow_partial)
        q0 = np.asarray(start.q, dtype=float)
        v0 = self.robot.jacobian(q0)[:3] @ np.asarray(start.qd, dtype=float)
        speed = float(np.linalg.norm(v0))
        if speed > MOVING_SPEED_M_S:
            scale = float(speed_scale)
            join = max(ENTRY_MIN_M, 3.0 * speed * speed / (limits.max_accel_m_s2 * scale ** 2))
            for length in (join, 4.0 * join):
                entry = (v0 / speed, float(start.qd[3]) / speed, length)
                res = self._plan_from(q0, entry, speed, waypoints, limits, speed_scale,
                                      max_step_m, position_only, orientation_tolerance,
                                      torque_margin, field_name, allow_partial)
                if res.success or res.reason != REASON_TIMING:
                    return res
        # brake to rest within the limits, then the path from there
        stop = stop_plan(start, KinematicLimits.from_description(self.desc))
        if not stop.success:
            return CartesianPlanResult(False, REASON_TIMING, f'start_state: {stop.message}', 0.0)
        reason, message = check_path(self.desc, stop.plan)
        if reason:
            return CartesianPlanResult(False, reason, f'start_state: braking: {message}', 0.0)
        res = self._plan_from(stop.plan.q_goal, None, 0.0, waypoints, limits, speed_scale,
                              max_step_m, position_only, orientation_tolerance,
                              torque_margin, field_name, allow_partial)
        if res.plan is None:
            return res
        plan = _concatenate([_as_samples(stop.plan), res.plan])
        note = (f'moving start: braked to rest in {stop.plan.duration_s:.3f} s first (tool '
                f'speed {speed:.3g} m/s), then the path')
        return CartesianPlanResult(res.success, res.reason, res.message, res.fraction, plan,
                                   res.path, note)

    def _plan_from(self, q0, entry, sd_start, waypoints, limits, speed_scale, max_step_m,
                   position_only, orientation_tolerance, torque_margin, field_name,
                   allow_partial):
        jp = self.joint_path(q0, waypoints, max_step_m=max_step_m, position_only=position_only,
                             orientation_tolerance=orientation_tolerance,
                             field_name=field_name, entry=entry)
        if not jp.success and not (allow_partial and jp.runs):
            return CartesianPlanResult(False, jp.reason, jp.message, jp.fraction, None, jp)
        plans = []
        for k, run in enumerate(jp.runs):
            if run.s.size < 2:
                continue
            res = self.time_run(run, limits, speed_scale, sd_start if k == 0 else 0.0,
                                torque_margin)
            if not res.success:
                if not jp.success:      # the achieved part of a refused path
                    return CartesianPlanResult(False, jp.reason, (
                        f'{jp.message}; the part before it could not be timed: '
                        f'{res.message}'), jp.fraction, None, jp)
                return CartesianPlanResult(False, REASON_TIMING, f'timing: {res.message}',
                                           jp.fraction, None, jp)
            plans.append(res.plan)
        if not plans:
            return CartesianPlanResult(False, jp.reason, jp.message, jp.fraction, None, jp)
        plan = _concatenate(plans)
        note = ''
        if entry is not None:
            note = (f'moving start: entry blend along the current tool velocity '
                    f'({sd_start:.3g} m/s) into the path')
        return CartesianPlanResult(jp.success, jp.reason, jp.message, jp.fraction, plan, jp,
                                   note)

    def sample_run(self, run, q_start, branch, max_step_m, field_name='waypoints'):
        """
        Sample one run (module docstring, the step rule): (JointPath or None, failure).

        failure is None, or (s_last_good, s_fail, reason, message) with the path achieved so
        far as a JointPath up to s_last_good (None when nothing was).
        """
        length = run.length
        h0 = min(max_step_m, DEFAULT_MAX_STEP_M) if max_step_m > 0.0 else DEFAULT_MAX_STEP_M
        s = np.linspace(0.0, length, max(2, int(math.ceil(length / h0)) + 1))
        tol = DEVIATION_TOL_M
        while True:
            (p, dp, ddp, dr, ddr), q, ok, reason = self._points(run, s, branch, q_start)
            ok[0] = True                    # the start state is where it is
            q[0] = q_start
            if not ok.all():
                i = int(np.argmin(ok))
                found = self._first_failure(run, float(s[i - 1]), float(s[i]), branch,
                                            q[i - 1])
                if found is not None:
                    s_good, s_fail, why, _ = found
                    message = self._explain(run, s_fail, why, branch, field_name)
                    part, s_cut = None, s_good
                    if why == REASON_SINGULAR:
                        # the achieved part ends where the arm is still well away from the
                        # axis (at the crossing itself no speed is possible)
                        rho = self.d2 * np.cos(q[:i, 1]) - self.L * np.cos(q[:i, 2])
                        far = np.flatnonzero(np.abs(rho) >= PARTIAL_AXIS_MARGIN_M)
                        s_cut = float(s[far[-1]]) if far.size else 0.0
                    if s_cut > 0.0:
                        part, _ = self.sample_run(_cut(run, s_cut), q_start, branch,
                                                  max_step_m, field_name)
                    return part, (s_good, s_fail, why, message)
                # the jump was resolved by the dense points: sample finer there
                s = np.sort(np.concatenate((s, np.linspace(s[i - 1], s[i], 9)[1:-1])))
                continue
            dq, ddq = self._derivatives(q, dp, ddp, dr, ddr)
            dev = self._chord_deviation(run, s, q)
            # local step from the chord bound: ||J_p|| h^2 / 8 |q''| <= tol / 2
            rho = self.d2 * np.cos(q[:, 1]) - self.L * np.cos(q[:, 2])
            norm_j = np.sqrt(rho * rho + self.d2 ** 2 + self.L ** 2)
            curv = norm_j * np.linalg.norm(ddq[:, :3], axis=1)
            with np.errstate(divide='ignore'):
                h_ok = np.sqrt(8.0 * 0.5 * tol / curv)
            h_int = np.minimum(h_ok[1:], h_ok[:-1])
            ds = np.diff(s)
            n_sub = np.maximum(1, np.ceil(ds / h_int)).astype(np.int64)
            n_sub[dev > tol] = np.maximum(n_sub[dev > tol], 2)
            if np.all(n_sub == 1):
                return JointPath(s, q, dq, ddq, p, dp, ddp), None
            total = int(n_sub.sum()) + 1
            if total > MAX_SAMPLES:
                i = int(np.argmax(n_sub))
                s_fail = float(s[i])
                pf = p[i]
                return None, (0.0, s_fail, REASON_SINGULAR, (
                    f'{field_name}[{run.span_index(s_fail)}]: at s = {s_fail:.4f} m, tool '
                    f'point ({pf[0]:.4f}, {pf[1]:.4f}, {pf[2]:.4f}) m: the path passes too '
                    f'close to a singularity (rho = {rho[i]:.3g} m): more than {MAX_SAMPLES} '
                    f'samples needed to stay within {tol * 1e3:g} mm'))
            s = _subdivide(s, n_sub)


def _subdivide(s, n_sub):
    """Insert n_sub - 1 evenly spaced points into each interval of s."""
    n_sub = np.asarray(n_sub, dtype=np.int64)
    i = np.repeat(np.arange(n_sub.size), n_sub)            # the interval of each new point
    k = np.arange(i.size) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub) + 1   # 1 .. n_i
    out = s[i] + (k / n_sub[i]) * (s[i + 1] - s[i])
    out[np.cumsum(n_sub) - 1] = s[1:]                      # the interval ends exactly
    return np.concatenate((s[:1], out))


def _cut(run, s_end):
    """Return the run up to s_end (the spans before it, the last one shortened)."""
    out = TaskRun()
    for sp in run.spans:
        if sp.s0 >= s_end:
            break
        u1 = min(sp.u1, sp.u0 + (s_end - sp.s0))
        r_end = _hermite5(sp.roll, sp.length, np.array([u1 - sp.u0]))
        out.spans.append(_Span(sp.piece, sp.u0, u1, sp.s0,
                               (sp.roll[0], float(r_end[0][0]), sp.roll[2],
                                float(r_end[1][0]))))
    return out


def random_lin_segments(planner: CartesianPlanner, rng: np.random.Generator, n: int,
                        margin_rad: float = 0.05, axis_margin_m: float = 0.05,
                        torque_share: float = 0.8,
                        scan_points: int = 200) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return n random LIN moves inside the workspace by a margin (for tests and benchmarks).

    (q_start (n, 4), T_goal (n, 4, 4)): both ends drawn uniformly in the joint box, every
    point of the segment (scan_points of them) on the start's shoulder branch at least
    margin_rad inside each joint window and the parallelogram range, and at least
    axis_margin_m from the base axis (rho = 0), and where the motors hold the arm at rest
    with at most torque_share of the torque the timing may use (the arm's static workspace:
    beyond it no speed profile exists); the goal orientation is the goal configuration's.
    """
    hold = torque_share * torque_limits(planner.robot)
    desc = planner.desc
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS]) + margin_rad
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS]) - margin_rad
    pmin, pmax = desc.parallelogram_range
    u = np.linspace(0.0, 1.0, scan_points)
    starts, goals = [], []
    while len(starts) < n:
        q = rng.uniform(lo, hi, size=(2, 4))
        psi = q[:, 1] - q[:, 2]
        if np.any(psi < pmin + margin_rad) or np.any(psi > pmax - margin_rad):
            continue
        T = planner.robot.fk(q)
        rho = planner.d2 * np.cos(q[:, 1]) - planner.L * np.cos(q[:, 2])
        if rho[0] * rho[1] <= 0.0:
            continue
        pts = T[0, :3, 3] + u[:, None] * (T[1, :3, 3] - T[0, :3, 3])
        if np.min(np.hypot(pts[:, 0], pts[:, 1])) < axis_margin_m:
            continue
        qs, ok, _ = planner._branch_q(pts, 1.0 if rho[0] > 0 else -1.0)
        if not ok.all() or np.any(qs[:, :3] < lo[:3]) or np.any(qs[:, :3] > hi[:3]):
            continue
        ps = qs[:, 1] - qs[:, 2]
        if np.any(ps < pmin + margin_rad) or np.any(ps > pmax - margin_rad):
            continue
        qs[:, 3] = 0.0
        zero = np.zeros_like(qs)
        if np.any(np.abs(planner.robot.motor_torques(qs, zero, zero, include_friction=False))
                  > hold):
            continue
        starts.append(q[0])
        goals.append(T[1])
    return np.array(starts), np.array(goals)
