"""
Inverse geometric model of the parallelogram arm: analytic, all branches (thesis 2.22–2.39).

Derivation (checked in test_ik.py; the thesis's Paul-method forms are compared in
docs/seed-errata.md). The tool point lies on the roll axis z4, at L = d4 + tool_z from the elbow
O3, so it depends on (theta1, theta2, theta5) only:

    p = Rz(theta1) (rho, 0, z),  rho = d2 cos t2 - L cos t5,  z = -d2 sin t2 + L sin t5.

* theta1 = atan2(py, px) ("front", rho = +sqrt(px^2 + py^2)) or theta1 + pi ("back", rho < 0).
* In the arm plane, with u = (rho, -z): u = e^{i t2} (d2 - L e^{-i psi}), psi = t2 - t5 the
  parallelogram angle, so |p|^2 = d2^2 + L^2 - 2 d2 L cos(psi): psi = +-acos(...). The "open"
  branch has psi in (0, pi); the mirrored elbow has psi' = -psi, a crossed parallelogram, which
  is never a solution (psi must lie in [min_angle, max_angle] inside (0, pi), and psi' + 2 pi k
  never does). Then t2 = atan2(-z, rho) - atan2(L sin psi, d2 - L cos psi), t5 = t2 - psi.
* Orientation: R_0_4 = Rz(t1) B(t5) Rz(t4) with B(t5) = [[-s5, 0, -c5], [0, -1, 0],
  [-c5, 0, s5]]. Only the roll t4 is left once the position is fixed; the closest reachable
  orientation maximises trace(Rz(t4)^T N), N = (Rz(t1) B)^T R_target_4:
  t4 = atan2(N10 - N01, N00 + N11) (a geodesic least-squares fit). The angle left over is the
  tilt of N's z axis, atan2(sqrt(N02^2 + N12^2), N22): writing N = Rz(a) Ry(b) Rz(c) (ZYZ),
  N00 + N11 = (1 + cos b) cos(a + c), N10 - N01 = (1 + cos b) sin(a + c), so t4 = a + c and
  Rz(t4)^T N = Rz(-c) Ry(b) Rz(c), a rotation by b = acos(N22) (no rotation about z moves z4
  closer to the target's z axis than b, so b is the minimum; test_ik.py
  test_closest_orientation_is_optimal checks it against a brute-force search over the roll).
* Each branch angle is mapped into its joint-limit window by adding 2 pi k, for every k that
  fits (joint4 spans 540 deg, so it may give two solutions; joint5 lives around -pi).

Failures are data: an :class:`IkResult` with ``success=False`` and a ``reason`` from
:data:`REASONS`. Only a wrong shape raises (programmer error).

The scalar solver works on Python floats read from T at once (one ``struct`` unpack; small numpy
operations cost about 1 us each); the solution arrays and the branch records are built on first
access. The batch solver works on component arrays, in blocks of BATCH_BLOCK poses.
"""

from dataclasses import dataclass
import math
from operator import itemgetter
import struct
from typing import Callable, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from .description import ANGLE_BOUND_RAD, config_number, ConfigError, MOTOR_JOINTS, \
    RobotDescription
from .geometry import bad_value_message, Geometry, passive_angles
from .limits import (feasible_polygon, format_outside, LIMIT_TOL_RAD, REASON_INVALID_INPUT,
                     REASON_JOINT_LIMITS, REASON_OK, REASON_PARALLELOGRAM)

# --- reason vocabulary (IkResult.reason, IkBranch.status; stable strings for the ROS service)
# REASON_OK, REASON_JOINT_LIMITS (a motor angle outside its limits in every 2 pi k),
# REASON_PARALLELOGRAM and REASON_INVALID_INPUT (also: not a rotation, bad bottom row) are the
# limits module's
REASON_OUT_OF_REACH = 'out_of_reach'          # |p| outside [|d2 - L|, d2 + L]
REASON_SINGULAR = 'singular'                  # the only geometric solution is a flat loop
REASON_ORIENTATION = 'orientation_unreachable'  # residual above the caller's tolerance
REASONS = (REASON_OK, REASON_OUT_OF_REACH, REASON_JOINT_LIMITS, REASON_PARALLELOGRAM,
           REASON_SINGULAR, REASON_INVALID_INPUT, REASON_ORIENTATION)

TWO_PI = 2.0 * math.pi
REACH_TOL_M = 1e-12        # |p| this close to the reach bounds is clamped onto them
AXIS_TOL_M = 1e-12         # wrist this close to z0: shoulder singularity, theta1 undetermined
ELBOW_SINGULAR_TOL = 1e-9  # |sin psi| below this: flat loop (elbow singularity)
ROTATION_TOL = 1e-6        # |R^T R - I| and |det R - 1| accepted for a target rotation
DEFAULT_WEIGHTS = (1.0, 1.0, 1.0, 1.0)  # seed distance: sum w_i (q_i - seed_i)^2
BATCH_BLOCK = 16384        # poses per vectorized block (temporaries stay in cache)
ROLL_FREE_TOL = 1e-12      # |(N00 + N11, N10 - N01)| below this: every roll equally close
_SEED_BOUND_SQ = ANGLE_BOUND_RAD * ANGLE_BOUND_RAD   # sum of the seed's squares (one test)
# the orientation tolerance of ik() by default: config/parabot.yaml ik.orientation_tolerance_rad,
# this value when a description has no `ik:` section (the ik_node's default too)
DEFAULT_ORIENTATION_TOLERANCE_RAD = 1e-5
# orientation_tolerance=LOOSE: the closest reachable orientation counts as success, whatever
# its residual (reported in orientation_error); the explicit opt-out of the strict default
LOOSE = math.inf

_F64 = np.dtype(np.float64)
_UNPACK_4X4 = struct.Struct('=16d').unpack   # a native float64 (4, 4) array as 16 floats
_ITEM0, _ITEM1, _ITEM2 = itemgetter(0), itemgetter(1), itemgetter(2)


class IkBranch:
    """One geometric branch and what became of it (``message`` is built on first access)."""

    __slots__ = ('shoulder', 'elbow', 'status', 'q', 'n_solutions', '_explain')

    def __init__(self, shoulder: str, elbow: str, status: str, q: Tuple[float, ...],
                 n_solutions: int,
                 explain: Optional[Callable[['IkBranch'], str]] = None) -> None:
        self.shoulder = shoulder      # 'front' (theta1 = atan2(py, px)) or 'back' (+ pi)
        self.elbow = elbow            # 'open' (psi > 0) or 'crossed' (psi < 0: never valid)
        self.status = status          # REASON_OK if it gave at least one solution, else reason
        self.q = q                    # motor angles before 2 pi windowing (joint1, 2, 5, 4);
        #                               joint4 is NaN when the branch failed before the roll
        self.n_solutions = n_solutions
        self._explain = explain

    @property
    def message(self) -> str:
        """Human-readable reason naming the joint and the value ('' for a valid branch)."""
        if self.status == REASON_OK or self._explain is None:
            return ''
        return self._explain(self)

    @property
    def passive(self) -> Tuple[float, float, float]:
        """
        Return (theta3, theta6, theta7) of the passive joints for this branch's q.

        Loop closure, thesis 2.8; computed on access.
        """
        return passive_angles(self.q[1], self.q[2])

    def __repr__(self):
        return (f'IkBranch(shoulder={self.shoulder!r}, elbow={self.elbow!r}, '
                f'status={self.status!r}, q={self.q!r}, n_solutions={self.n_solutions})')


class IkResult:
    """
    Result of :meth:`IkSolver.solve`.

    success, reason (one of REASONS), message (names the field and the value at fault);
    solutions: motor-angle arrays (joint1, joint2, joint5, joint4), best first = smallest
    orientation residual, then nearest the seed (only those within the orientation tolerance:
    the configurations that reach the pose; on 'orientation_unreachable' the closest ones, and
    with ik.LOOSE all); orientation_errors: per solution (rad);
    position_error (m) and orientation_error (rad) of solutions[0] (orientation_error is NaN
    in position-only mode; both NaN on failure); singularity_measure: |det J_position| /
    (d2 L (d2 + L)), 0 on a singularity; branches: every geometric branch with its status;
    passive: (theta3, theta6, theta7) per solution. The solution arrays and the branches are
    built on first access (then kept); passive is computed on each access.
    """

    __slots__ = ('success', 'reason', 'message', 'position_error', 'orientation_error',
                 'singularity_measure', 'orientation_errors', '_q', '_solutions',
                 '_branch_src', '_branches')

    def __init__(self, success: bool, reason: str, message: str,
                 solutions: Sequence[Sequence[float]], position_error: float,
                 orientation_error: float, singularity_measure: float,
                 orientation_errors: Sequence[float] = (), branch_src=None) -> None:
        self.success = success
        self.reason = reason
        self.message = message
        self._q = solutions           # tuples of 4 floats; arrays made on first access
        self._solutions = None
        self.position_error = position_error
        self.orientation_error = orientation_error
        self.singularity_measure = singularity_measure
        self.orientation_errors = orientation_errors
        self._branch_src = branch_src  # (solver, raw branch data) or None
        self._branches = None

    @property
    def solutions(self) -> Tuple[np.ndarray, ...]:
        s = self._solutions
        if s is None:
            q = self._q                 # tuples of 4 Python floats: float64 arrays
            if len(q) == 1:
                s = (np.array(q[0]),)
            elif len(q) == 2:
                s = (np.array(q[0]), np.array(q[1]))
            else:
                s = tuple(map(np.array, q))
            self._solutions = s
        return s

    @solutions.setter
    def solutions(self, value: Sequence[ArrayLike]) -> None:
        self._solutions = tuple(np.array(v, dtype=float) for v in value)
        self._q = self._solutions

    @property
    def branches(self) -> Tuple[IkBranch, ...]:
        b = self._branches
        if b is None:
            src = self._branch_src
            b = self._branches = () if src is None else src[0]._make_branches(src[1])
        return b

    @property
    def q(self) -> Optional[np.ndarray]:
        """Return the best solution, or None."""
        return self.solutions[0] if self._q else None

    @property
    def passive(self) -> Tuple[Tuple[float, float, float], ...]:
        """
        Return (theta3, theta6, theta7) of the passive joints for each of `solutions`.

        Same order (loop closure, thesis 2.8; computed on access, not on the solve path).
        """
        return tuple(passive_angles(float(q[1]), float(q[2])) for q in self._q)

    def __repr__(self):
        return (f'IkResult(success={self.success!r}, reason={self.reason!r}, '
                f'message={self.message!r}, solutions={self.solutions!r}, '
                f'position_error={self.position_error!r}, '
                f'orientation_error={self.orientation_error!r}, '
                f'singularity_measure={self.singularity_measure!r})')


@dataclass(frozen=True)
class BatchIkResult:
    """Result of the vectorized :meth:`IkSolver.solve_batch`: one best solution per pose."""

    success: np.ndarray              # (N,) bool
    reason: np.ndarray               # (N,) str (REASONS)
    q: np.ndarray                    # (N, 4) best solution, NaN where no solution
    position_error: np.ndarray       # (N,) m
    orientation_error: np.ndarray    # (N,) rad (NaN in position-only mode)
    singularity_measure: np.ndarray  # (N,)

    @property
    def passive(self) -> np.ndarray:
        """
        Return (N, 3): (theta3, theta6, theta7) of the passive joints for q.

        NaN where q is NaN; loop closure, thesis 2.8; computed on access.
        """
        return np.stack(passive_angles(self.q[:, 1], self.q[:, 2]), axis=-1)


def _windows(a, lo, hi):
    """
    Return all a + 2 pi k inside [lo, hi] (with LIMIT_TOL_RAD), ascending.

    a is first reduced to [-pi, pi] (math.remainder, exact), so k stays small whatever a; the
    loop runs at most (hi - lo) / 2 pi + 1 <= 3 times (description.POSITION_SPAN_MAX_RAD).
    """
    a = math.remainder(a, TWO_PI)
    k = math.ceil((lo - LIMIT_TOL_RAD - a) / TWO_PI)
    out = []
    v = a + k * TWO_PI
    while v <= hi + LIMIT_TOL_RAD:
        out.append(min(max(v, lo), hi))
        v += TWO_PI
    return out


def _roll(R, c1, s1, c5, s5, seed_t4):
    """
    Return the closest roll t4 and the residual angle (rad) for the target rotation R.

    R is R_0_4 as 9 floats, row-major; given cos/sin of t1 and t5 (see the module doc).
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    # the entries of N = (Rz(t1) B(t5))^T R that are needed: rows 0, 1 of columns 0, 1, 2
    # and N22 (x1 = (c1, s1, 0) and y1 = (-s1, c1, 0) of frame 1 against the target rows)
    m0, m1, m2 = c1 * r00 + s1 * r10, c1 * r01 + s1 * r11, c1 * r02 + s1 * r12
    n00 = -s5 * m0 - c5 * r20
    n01 = -s5 * m1 - c5 * r21
    n02 = -s5 * m2 - c5 * r22
    n12 = s1 * r02 - c1 * r12
    ys = (s1 * r00 - c1 * r10) - n01
    xs = n00 + (s1 * r01 - c1 * r11)
    if xs * xs + ys * ys > ROLL_FREE_TOL * ROLL_FREE_TOL:
        t4 = math.atan2(ys, xs)
    else:                       # every roll is equally close: keep the seed's
        t4 = seed_t4
    return t4, math.atan2(math.sqrt(n02 * n02 + n12 * n12), s5 * r22 - c5 * m2)


def _times_transpose(A, B):
    """Return A B^T for 3x3 matrices given as 9 floats row-major (both), as 9 floats."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = B
    return (a00 * b00 + a01 * b01 + a02 * b02, a00 * b10 + a01 * b11 + a02 * b12,
            a00 * b20 + a01 * b21 + a02 * b22,
            a10 * b00 + a11 * b01 + a12 * b02, a10 * b10 + a11 * b11 + a12 * b12,
            a10 * b20 + a11 * b21 + a12 * b22,
            a20 * b00 + a21 * b01 + a22 * b02, a20 * b10 + a21 * b11 + a22 * b12,
            a20 * b20 + a21 * b21 + a22 * b22)


def _check_tolerance(tol):
    """orientation_tolerance as a float >= 0 (inf = LOOSE), or a ValueError naming the value."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)) \
            or not float(tol) >= 0.0:
        raise ValueError(f'orientation_tolerance: expected a number >= 0 (rad), ik.LOOSE or '
                         f"None (the description's), got {tol!r}")
    return float(tol)


def orientation_tolerance_of(desc: RobotDescription) -> float:
    """
    Return the description's IK orientation tolerance (rad), ik.orientation_tolerance_rad.

    DEFAULT_ORIENTATION_TOLERANCE_RAD when the YAML has no ``ik:`` section; a ConfigError
    naming the key for a value that is not a number in [0, pi].
    """
    section = desc.sections.get('ik')
    if section is None:
        return DEFAULT_ORIENTATION_TOLERANCE_RAD
    if not isinstance(section, dict):
        raise ConfigError(f'ik: expected a mapping, got {section!r}')
    unknown = sorted(set(section) - {'orientation_tolerance_rad'})
    if unknown:
        raise ConfigError(f'ik.{unknown[0]}: unknown key (expected orientation_tolerance_rad)')
    return config_number(section.get('orientation_tolerance_rad',
                                     DEFAULT_ORIENTATION_TOLERANCE_RAD),
                         'ik.orientation_tolerance_rad', non_negative=True, bound=math.pi,
                         unit='rad')


def reach_bounds(geometry: Geometry, desc: RobotDescription) -> Tuple[float, float]:
    """
    Return the (smallest, largest) distance (m) of the tool point from the shoulder O2.

    Within the joint limits and the parallelogram range: the distance depends on psi only,
    r^2 = d2^2 + L^2 - 2 d2 L cos(psi), increasing on (0, pi), and psi = theta2 - theta5 is
    linear, so its extremes over the feasible (theta2, theta5) polygon lie at its vertices
    (limits.feasible_polygon; workspace.reach_figures samples the boundary instead and
    agrees). (nan, nan) when the limits allow no configuration.
    """
    poly = feasible_polygon(desc)
    if not len(poly):
        return math.nan, math.nan
    psi = poly[:, 0] - poly[:, 1]
    d2, L = float(geometry.d2), float(geometry.L)
    r = np.sqrt(np.maximum(d2 * d2 + L * L - 2.0 * d2 * L * np.cos(psi), 0.0))
    return float(r.min()), float(r.max())


def _fail(reason, message):
    nan = math.nan
    return IkResult(False, reason, message, (), nan, nan, nan)


class IkSolver:
    """The analytic IGM for one robot description (fixed model; no per-call state)."""

    def __init__(self, geometry: Geometry, desc: RobotDescription,
                 weights: Sequence[float] = DEFAULT_WEIGHTS) -> None:
        self.d2 = float(geometry.d2)
        self.L = float(geometry.L)
        self.r_max = self.d2 + self.L
        self.r_min = abs(self.d2 - self.L)
        # the reach within the limits, for the messages (the check above is geometric; a
        # point between these and r_min / r_max fails on the parallelogram range or a limit)
        self.reach_min_m, self.reach_max_m = reach_bounds(geometry, desc)
        self.orientation_tolerance = orientation_tolerance_of(desc)
        self.lo = tuple(desc.limits[j].lower for j in MOTOR_JOINTS)
        self.hi = tuple(desc.limits[j].upper for j in MOTOR_JOINTS)
        self.psi_min, self.psi_max = desc.parallelogram_range
        self._narrow = all(self.hi[i] - self.lo[i] < TWO_PI for i in range(3))
        # windows widened by the tolerance (a limit hit to rounding counts as inside)
        self._window_consts = (tuple(v - LIMIT_TOL_RAD for v in self.lo)
                               + tuple(v + LIMIT_TOL_RAD for v in self.hi))
        self.home = tuple(float(v) for v in desc.home)
        self.weights = tuple(float(w) for w in weights)
        R_tool = geometry.T_4_tool[:3, :3]
        self.R_tool = None if np.array_equal(R_tool, np.eye(3)) else R_tool.copy()
        d2, L = self.d2, self.L
        # everything the scalar path needs, unpacked once per call
        self._consts = (d2, L, d2 * d2 + L * L, 2.0 * d2 * L, d2 + L,
                        self.r_max + REACH_TOL_M, self.r_min - REACH_TOL_M,
                        self.psi_min - LIMIT_TOL_RAD, self.psi_max + LIMIT_TOL_RAD,
                        self._window_consts, self.weights, self._narrow,
                        None if self.R_tool is None else tuple(self.R_tool.ravel().tolist()))

    # ----------------------------------------------------------------- scalar solve
    def solve(self, T: ArrayLike, seed: Optional[ArrayLike] = None, position_only: bool = False,
              orientation_tolerance: Optional[float] = None) -> IkResult:
        """
        Return all solutions for one tool pose T, best first.

        T is 4x4, base_link; or a (3,) position with position_only. See the module doc and
        :meth:`ik`.
        """
        if np.ndim(T) > 2 or (position_only and np.ndim(T) == 2 and np.shape(T)[-1] == 3):
            raise ValueError(f'T: expected a (4, 4) homogeneous transform (or a (3,) position '
                             f'with position_only), got {np.shape(T)}; use ik() for a batch')
        return self.ik(T, seed, position_only, orientation_tolerance)

    def ik(self, T: ArrayLike, seed: Optional[ArrayLike] = None, position_only: bool = False,
           orientation_tolerance: Optional[float] = None) -> Union[IkResult, BatchIkResult]:
        """
        Solve the IK of one pose (IkResult) or of a batch of poses (:meth:`solve_batch`).

        T (4, 4) (or (3,) with position_only) -> IkResult, all solutions best first;
        (N, 4, 4) or (N, 3) -> :meth:`solve_batch`. See the module doc.
        """
        if type(T) is not np.ndarray or T.dtype is not _F64:
            T = np.asarray(T, dtype=float)
        nd = T.ndim
        if nd == 3 or (position_only and nd == 2 and T.shape[1] == 3):
            return self.solve_batch(T, seed, position_only, orientation_tolerance)
        if orientation_tolerance is None:
            orientation_tolerance = self.orientation_tolerance
        else:
            orientation_tolerance = _check_tolerance(orientation_tolerance)
        if seed is None:
            sd0, sd1, sd2, sd3 = self.home
        else:
            seed = np.asarray(seed, dtype=float)
            if seed.shape != (4,):
                raise ValueError(f'seed: expected shape (4,) in motor order, got {seed.shape}')
            sd0, sd1, sd2, sd3 = seed.tolist()
            # NaN, inf or an angle beyond ANGLE_BOUND_RAD (one comparison; check_values names
            # the entry, or finds none when only the sum of squares was large)
            if not sd0 * sd0 + sd1 * sd1 + sd2 * sd2 + sd3 * sd3 <= _SEED_BOUND_SQ:
                message = bad_value_message('seed', seed)
                if message:
                    return _fail(REASON_INVALID_INPUT, message)
        (d2, L, d2d2_LL, two_d2_L, d2_L, r_hi, r_lo, psi_lo, psi_hi, windows, weights, narrow,
         R_tool) = self._consts

        # ---- the pose, as floats: bottom row, finiteness, rotation (orthonormal, det +1)
        orient = not position_only
        shape = T.shape
        if shape == (4, 4):
            try:
                v = _UNPACK_4X4(T)            # 16 floats, row-major (C-contiguous T)
            except (ValueError, BufferError):
                v = T.ravel().tolist()
            (a00, a01, a02, px, a10, a11, a12, py, a20, a21, a22, pz, b0, b1, b2, b3) = v
            if not (b0 == 0.0 and b1 == 0.0 and b2 == 0.0 and b3 == 1.0):   # also for NaN
                return _fail(REASON_INVALID_INPUT,
                             f'T: bottom row must be [0, 0, 0, 1], got {[b0, b1, b2, b3]!r}')
            if not math.isfinite(px + py + pz):
                return _fail(REASON_INVALID_INPUT,
                             f'T: position not finite, got {[px, py, pz]!r}')
            if orient:
                # columns orthonormal and right-handed; NaN / inf make these NaN / inf, so
                # the "not (... <= tol)" form rejects them as well
                n0 = a00 * a00 + a10 * a10 + a20 * a20 - 1.0
                n1 = a01 * a01 + a11 * a11 + a21 * a21 - 1.0
                n2 = a02 * a02 + a12 * a12 + a22 * a22 - 1.0
                o01 = a00 * a01 + a10 * a11 + a20 * a21
                o02 = a00 * a02 + a10 * a12 + a20 * a22
                o12 = a01 * a02 + a11 * a12 + a21 * a22
                det = (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
                       + a02 * (a10 * a21 - a11 * a20)) - 1.0
                tol = ROTATION_TOL
                if not (-tol <= n0 <= tol and -tol <= n1 <= tol and -tol <= n2 <= tol
                        and -tol <= o01 <= tol and -tol <= o02 <= tol and -tol <= o12 <= tol
                        and -tol <= det <= tol):
                    return _fail(REASON_INVALID_INPUT,
                                 self._rotation_message(T, (n0, n1, n2, o01, o02, o12), det))
                if R_tool is not None:       # R_target_4 = R_target_tool R_4_tool^T
                    (a00, a01, a02, a10, a11, a12, a20, a21,
                     a22) = _times_transpose((a00, a01, a02, a10, a11, a12, a20, a21, a22),
                                             R_tool)
        elif position_only and shape == (3,):
            px, py, pz = p = T.tolist()
            if not math.isfinite(px + py + pz):
                return _fail(REASON_INVALID_INPUT, f'position: not finite, got {p!r}')
        else:
            raise ValueError(f'T: expected a (4, 4) homogeneous transform (or (N, 4, 4) for a '
                             f'batch, or a (3,) position with position_only), got {shape}')

        # ---- position: reach, parallelogram angle psi, theta1
        rxy = math.hypot(px, py)
        r = math.hypot(rxy, pz)
        if r > r_hi or r < r_lo:
            return _fail(REASON_OUT_OF_REACH, self._reach_message(r))
        c_psi = (d2d2_LL - r * r) / two_d2_L
        if c_psi > 1.0:
            c_psi = 1.0
        elif c_psi < -1.0:
            c_psi = -1.0
        psi = math.acos(c_psi)
        s_psi = math.sin(psi)
        if rxy > AXIS_TOL_M:
            base = math.atan2(py, px)
            measure = rxy * s_psi / d2_L
            c1, s1 = px / rxy, py / rxy
        else:
            base = self._axis_theta1((a02, a12) if orient else None, sd0, pz, psi)
            measure = 0.0
            c1, s1 = math.cos(base), math.sin(base)
        # The open elbow needs psi in range; the crossed elbow (psi' = -psi in (-pi, 0], and
        # -psi + 2 pi k never in (0, pi)) is never a solution: recorded, not windowed.
        if s_psi < ELBOW_SINGULAR_TOL:
            open_status = REASON_SINGULAR
        elif psi < psi_lo or psi > psi_hi:
            open_status = REASON_PARALLELOGRAM
        else:
            open_status = REASON_OK
        nan = math.nan
        # arm plane: u = rho - i z = e^{i t2} w, w = d2 - L e^{-i psi} (|w| = r), so
        # (cos t2, sin t2) = u conj(w) / r^2 and t5 = t2 - psi; rho = +-rxy (front, back)
        wr, wi = d2 - L * c_psi, L * s_psi
        inv_r2 = 1.0 / (r * r) if r > 0.0 else 1.0   # r = 0 (d2 = L only): folded flat
        rw, rv = rxy * wr * inv_r2, rxy * wi * inv_r2
        zw, zv = pz * wr * inv_r2, pz * wi * inv_r2
        if orient:
            # target rows against x1 = (c1, s1, 0) and y1 = (-s1, c1, 0) of the front
            # shoulder (the back one, theta1 + pi, flips both; sg below)
            m0, m1, m2 = c1 * a00 + s1 * a10, c1 * a01 + s1 * a11, c1 * a02 + s1 * a12
            k0, k1, k2 = s1 * a00 - c1 * a10, s1 * a01 - c1 * a11, s1 * a02 - c1 * a12
        lo0, lo1, lo2, lo3, hi0, hi1, hi2, hi3 = windows
        w0, w1, w2, w3 = weights
        found = []          # (orientation residual, distance, q tuple)
        per = []            # per shoulder: (t2, open-branch status, t4, n solutions)
        for sg, t1, c2, s2 in ((1.0, base, rw - zv, -zw - rv),
                               (-1.0, base + math.pi, -rw - zv, rv - zw)):
            t2 = math.atan2(s2, c2)
            if open_status:
                per.append((t2, open_status, nan, 0))
                continue
            t5 = t2 - psi
            if not narrow:
                R9 = (a00, a01, a02, a10, a11, a12, a20, a21, a22) if orient else None
                n, t4 = self._expand(t1, t2, t5, psi, R9, (sd0, sd1, sd2, sd3), found)
                per.append((t2, REASON_OK if n else REASON_JOINT_LIMITS, t4, n))
                continue
            # joints 1, 2, 5 have windows narrower than 2 pi: one candidate each
            if lo0 <= t1 <= hi0 and lo1 <= t2 <= hi1 and lo2 <= t5 <= hi2:
                a, b, c = t1, t2, t5            # all inside already (2 pi k with k = 0)
            else:
                b = t2 if lo1 <= t2 <= hi1 else t2 + math.ceil((lo1 - t2) / TWO_PI) * TWO_PI
                if b > hi1:
                    per.append((t2, REASON_JOINT_LIMITS, nan, 0))
                    continue
                a = t1 if lo0 <= t1 <= hi0 else t1 + math.ceil((lo0 - t1) / TWO_PI) * TWO_PI
                c = t5 if lo2 <= t5 <= hi2 else t5 + math.ceil((lo2 - t5) / TWO_PI) * TWO_PI
                if a > hi0 or c > hi2 or abs(b - c - psi) > 1.0:
                    per.append((t2, REASON_JOINT_LIMITS, nan, 0))
                    continue
            if orient:
                # the closest roll (module doc), N = (Rz(t1) B(t5))^T R_target_4:
                # xs = N00 + N11, ys = N10 - N01; residual = angle of N's z axis to z
                c5 = c2 * c_psi + s2 * s_psi
                s5 = s2 * c_psi - c2 * s_psi
                xs = sg * (k1 - s5 * m0) - c5 * a20
                ys = sg * (k0 + s5 * m1) + c5 * a21
                if xs * xs + ys * ys > ROLL_FREE_TOL * ROLL_FREE_TOL:
                    t4 = math.atan2(ys, xs)
                else:               # every roll is equally close: keep the seed's
                    t4 = math.remainder(sd3, TWO_PI)
                n02 = sg * s5 * m2 + c5 * a22      # -N02
                res = math.atan2(math.sqrt(n02 * n02 + k2 * k2), s5 * a22 - sg * c5 * m2)
            else:
                # the seed's roll, reduced to [-pi, pi] (exact) so that the window below is
                # O(1) and exact whatever the seed (|seed| <= ANGLE_BOUND_RAD)
                t4, res = math.remainder(sd3, TWO_PI), nan
            e0, e1, e2 = a - sd0, b - sd1, c - sd2
            dist = w0 * (e0 * e0) + w1 * (e1 * e1) + w2 * (e2 * e2)
            v = t4 + math.ceil((lo3 - t4) / TWO_PI) * TWO_PI
            n = 0
            while v <= hi3:
                e3 = v - sd3
                found.append((res, dist + w3 * (e3 * e3), (a, b, c, v)))
                n += 1
                v += TWO_PI
            per.append((t2, REASON_OK if n else REASON_JOINT_LIMITS, t4, n))
        raw = (self, (base, psi, s_psi, c_psi, per))
        if not found:
            res = IkResult(False, '', '', (), nan, nan, nan, (), raw)
            b = res.branches[0]
            res.reason, res.message = b.status, b.message
            return res

        # ---- order: smallest orientation residual (to 1e-9 rad), then nearest the seed
        nf = len(found)
        if nf == 1:
            f0 = found[0]
            sols, errs = (f0[2],), (f0[0],)
        elif nf == 2:
            f0, f1 = found
            if orient and abs(f0[0] - f1[0]) > 1e-9:
                swap = f1[0] < f0[0]
            else:
                swap = f1[1] < f0[1]
            if swap:
                f0, f1 = f1, f0
            sols, errs = (f0[2], f1[2]), (f0[0], f1[0])
        else:
            if orient:
                best_res = min(map(_ITEM0, found)) + 1e-9
                found.sort(key=lambda f: (f[0] > best_res, f[1]))
            else:
                found.sort(key=_ITEM1)
            f0 = found[0]
            sols = tuple(map(_ITEM2, found))
            errs = tuple(map(_ITEM0, found))
        # position residual recomputed from the returned angles (closed-form fk)
        res0 = f0[0]
        t1, t2, t5, _ = f0[2]
        rho = d2 * math.cos(t2) - L * math.cos(t5)
        dz = -d2 * math.sin(t2) + L * math.sin(t5) - pz
        dx = rho * math.cos(t1) - px
        dy = rho * math.sin(t1) - py
        pos_err = math.sqrt(dx * dx + dy * dy + dz * dz)
        if orient:
            if res0 > orientation_tolerance:
                # the closest branches stay listed (closest orientation first)
                return IkResult(False, REASON_ORIENTATION,
                                f'orientation: closest reachable orientation is {res0:.4g} '
                                f'rad away (tolerance {orientation_tolerance:.3g} rad)',
                                sols, pos_err, res0, measure, errs, raw)
            if max(errs) > orientation_tolerance:
                # with a tolerance, a solution is one that reaches the pose: the other
                # branches (another orientation of the tool) are left out
                kept = [i for i, e in enumerate(errs) if e <= orientation_tolerance]
                sols = tuple(sols[i] for i in kept)
                errs = tuple(errs[i] for i in kept)
        return IkResult(True, REASON_OK, '', sols, pos_err, res0, measure, errs, raw)

    def _reach_message(self, r):
        """Return the out-of-reach message: the distance and the reach within the limits."""
        return (f'position: distance {r:.4g} m from the shoulder is outside the reach '
                f'[{self.reach_min_m:.3f}, {self.reach_max_m:.3f}] m (within the joint limits '
                f'and the parallelogram range; {self.r_max:.4g} m with the arm stretched '
                f'flat)')

    @staticmethod
    def _rotation_message(T, errors, det):
        """Why the rotation part of T was rejected (not finite, or not a rotation)."""
        if not np.isfinite(T[:3, :3]).all():
            return f'T: rotation part not finite, got {T.tolist()!r}'
        e = max(map(abs, errors))
        return (f'T: rotation part is not a rotation matrix '
                f'(orthonormality error {e:.3g}, det {det + 1.0:.6g})')

    def _make_branches(self, raw):
        """
        Return the four IkBranch records.

        Front open, front crossed, back open, back crossed.
        """
        base, psi, s_psi, c_psi, per = raw
        # the crossed elbow has t2x = t2 + 2 atan2(L sin psi, d2 - L cos psi)
        offset2 = 2.0 * math.atan2(self.L * s_psi, self.d2 - self.L * c_psi)
        explain = self._explain
        out = []
        for shoulder, t1, (t2, status, t4, n) in zip(('front', 'back'),
                                                     (base, base + math.pi), per):
            out.append(IkBranch(shoulder, 'open', status, (t1, t2, t2 - psi, t4), n, explain))
            t2x = t2 + offset2
            out.append(IkBranch(shoulder, 'crossed', REASON_PARALLELOGRAM,
                                (t1, t2x, t2x + psi, math.nan), 0, explain))
        return tuple(out)

    def _expand(self, t1, t2, t5, psi, R, seed, found):
        """
        Append every windowed solution of one open branch to `found`.

        General windowing (joint1, joint2 or joint5 window wider than 2 pi): append every
        windowed solution of one open branch to `found`; return (number of solutions, roll t4)
        (t4 NaN when joints 1, 2, 5 already fail).
        """
        lo0, lo1, lo2, lo3 = self.lo
        hi0, hi1, hi2, hi3 = self.hi
        tol = LIMIT_TOL_RAD
        combos = [(a, b, c) for a in _windows(t1, lo0, hi0)
                  for b in _windows(t2, lo1, hi1) for c in _windows(t5, lo2, hi2)
                  if abs(b - c - psi) < 1.0]
        if not combos:
            return 0, math.nan
        s0, s1, s2, s3 = seed
        if R is None:
            t4, res = math.remainder(s3, TWO_PI), math.nan
        else:
            t4, res = _roll(R, math.cos(t1), math.sin(t1), math.cos(t5), math.sin(t5),
                            math.remainder(s3, TWO_PI))
        d = t4 + math.ceil((lo3 - tol - t4) / TWO_PI) * TWO_PI
        if d > hi3 + tol:
            return 0, t4
        w0, w1, w2, w3 = self.weights
        n = 0
        for a, b, c in combos:
            a = lo0 if a < lo0 else (hi0 if a > hi0 else a)
            b = lo1 if b < lo1 else (hi1 if b > hi1 else b)
            c = lo2 if c < lo2 else (hi2 if c > hi2 else c)
            dist = w0 * (a - s0) ** 2 + w1 * (b - s1) ** 2 + w2 * (c - s2) ** 2
            v = d
            while v <= hi3 + tol:
                vc = lo3 if v < lo3 else (hi3 if v > hi3 else v)
                found.append((res, dist + w3 * (vc - s3) ** 2, (a, b, c, vc)))
                n += 1
                v += TWO_PI
        return n, t4

    def _axis_theta1(self, z4_xy, seed_t1, pz, psi):
        """
        theta1 on the shoulder singularity (wrist on z0): any theta1 reaches the position.

        Take it from the target's roll axis z4 (z4_xy: its x, y components in base_link, the third
        column of R_target_4; None in position-only mode) if that is not vertical, else from the
        seed.
        """
        if z4_xy is not None:
            zx, zy = z4_xy
            if math.hypot(zx, zy) > 1e-9:
                # in the arm plane z4 = (-c5, 0, s5); rho = 0 gives the same t5 for both
                # shoulders: pick theta1 so that -c5 x1 points along the horizontal part
                t2 = math.atan2(-pz, 0.0) - math.atan2(self.L * math.sin(psi),
                                                       self.d2 - self.L * math.cos(psi))
                c5 = math.cos(t2 - psi)
                a = math.atan2(zy, zx)
                return a if -c5 >= 0.0 else a + math.pi
        return math.remainder(seed_t1, TWO_PI)      # [-pi, pi]: the windows stay exact

    def _explain(self, branch):
        """Return the message of a failed branch (built on demand)."""
        q = branch.q
        psi = q[1] - q[2]
        lo, hi = self.lo, self.hi
        if branch.status == REASON_SINGULAR:
            return (f'parallelogram angle joint2 - joint5 = {psi:.6g}: the loop is flat '
                    f'(elbow singularity)')
        if branch.elbow == 'crossed':
            return (f'parallelogram angle joint2 - joint5 = {psi:.6g} < 0: crossed loop '
                    f'(mirrored elbow)')
        if branch.status == REASON_PARALLELOGRAM:
            text = format_outside(psi, self.psi_min, self.psi_max)
            return (f'parallelogram angle joint2 - joint5 = {text[0]} outside '
                    f'[{text[1]}, {text[2]}]')
        for i in range(4):
            if not (i == 3 and math.isnan(q[3])) and not _windows(q[i], lo[i], hi[i]):
                text = format_outside(q[i], lo[i], hi[i])
                return (f'{MOTOR_JOINTS[i]} = {text[0]} outside [{text[1]}, {text[2]}] '
                        f'for every 2 pi k')
        return (f'joint2 = {q[1]:.6g} and joint5 = {q[2]:.6g}: no 2 pi shift of both fits '
                f'their limits with the parallelogram angle {psi:.6g}')

    # ----------------------------------------------------------------- batch solve
    def solve_batch(self, T: ArrayLike, seed: Optional[ArrayLike] = None,
                    position_only: bool = False,
                    orientation_tolerance: Optional[float] = None) -> BatchIkResult:
        """
        Solve the IK of a batch of poses, the best solution per pose.

        Vectorized IK over T (N, 4, 4) (or (N, 3) positions with position_only): the best
        solution per pose (same rules as :meth:`solve`). seed: (4,) or (N, 4).
        orientation_tolerance (rad) as in :meth:`solve`: a pose whose closest reachable
        orientation is farther fails with REASON_ORIENTATION and, like the scalar result, keeps
        that closest solution (q, position_error, orientation_error, singularity_measure).
        """
        if orientation_tolerance is None:
            orientation_tolerance = self.orientation_tolerance
        else:
            orientation_tolerance = _check_tolerance(orientation_tolerance)
        T = np.asarray(T, dtype=float)
        if position_only and T.ndim == 2 and T.shape[1] == 3:
            P = T
        elif T.ndim == 3 and T.shape[1:] == (4, 4):
            P = None
        else:
            raise ValueError(f'T: expected shape (N, 4, 4) (or (N, 3) with position_only), '
                             f'got {T.shape}')
        N = T.shape[0]
        seed = np.asarray(self.home if seed is None else seed, dtype=float)
        if seed.shape not in ((4,), (N, 4)):
            raise ValueError(f'seed: expected shape (4,) or ({N}, 4), got {seed.shape}')
        if not self._narrow:
            return self._solve_batch_by_scalar(T, T if P is not None else T[:, :3, 3],
                                               position_only, np.broadcast_to(seed, (N, 4)),
                                               orientation_tolerance)
        out = (np.empty(N, dtype=bool), np.empty(N, dtype=np.int8), np.empty((N, 4)),
               np.empty(N), np.empty(N), np.empty(N))
        # blocks small enough for the temporaries to stay in cache; each block writes its
        # slice of the outputs
        for i in range(0, N, BATCH_BLOCK):
            j = min(i + BATCH_BLOCK, N)
            self._solve_block(T[i:j], position_only, seed if seed.ndim == 1 else seed[i:j],
                              [o[i:j] for o in out])
        success, code, q, pos_err, res, measure = out
        if not position_only:
            # the scalar rule: a solved pose whose residual exceeds the tolerance fails
            far = success & (res > orientation_tolerance)
            if far.any():
                success[far] = False
                code[far] = REASONS.index(REASON_ORIENTATION)
        return BatchIkResult(success, np.array(REASONS, dtype=object)[code], q, pos_err, res,
                             measure)

    def _solve_batch_by_scalar(self, T, P, position_only, seed, orientation_tolerance=None):
        """
        Solve a batch through the scalar solver.

        For limit windows wider than 2 pi for joint1, joint2 or joint5, which the vectorized
        path does not enumerate.
        """
        N = P.shape[0]
        out = BatchIkResult(np.zeros(N, dtype=bool), np.full(N, REASON_OK, dtype=object),
                            np.full((N, 4), np.nan), np.full(N, np.nan), np.full(N, np.nan),
                            np.full(N, np.nan))
        for i in range(N):
            target = P[i] if (position_only and T.ndim == 2) else T[i]
            res = self.ik(target, seed[i], position_only, orientation_tolerance)
            out.success[i], out.reason[i] = res.success, res.reason
            if res.success or res.reason == REASON_ORIENTATION:
                out.q[i] = res.solutions[0]
                out.position_error[i] = res.position_error
                out.orientation_error[i] = res.orientation_error
                out.singularity_measure[i] = res.singularity_measure
        return out

    def _solve_block(self, T, position_only, seed, out):
        """
        Solve one block of solve_batch.

        T (n, 4, 4) or (n, 3) positions, seed (4,) or (n, 4); writes success, reason code
        (index into REASONS), q, position error, orientation residual and singularity measure
        into the arrays of `out`.
        """
        n = T.shape[0]
        (d2, L, d2d2_LL, two_d2_L, d2_L, r_hi, r_lo, psi_lo, psi_hi, windows, weights, _,
         R_tool) = self._consts
        lo0, lo1, lo2, lo3, hi0, hi1, hi2, hi3 = windows
        wt0, wt1, wt2, wt3 = weights
        success_o, code_o, q_o, perr_o, res_o, measure_o = out
        orient = not position_only
        with np.errstate(invalid='ignore', over='ignore', divide='ignore'):
            # ---- inputs as contiguous component arrays; validity
            if T.ndim == 3:
                C = T.reshape(n, 16)
                px, py, pz = (np.ascontiguousarray(C[:, k]) for k in (3, 7, 11))
                valid = ((C[:, 12] == 0.0) & (C[:, 13] == 0.0) & (C[:, 14] == 0.0)
                         & (C[:, 15] == 1.0))
            else:
                px, py, pz = (np.ascontiguousarray(T[:, k]) for k in range(3))
                valid = np.ones(n, dtype=bool)
            valid &= np.isfinite(px + py + pz)
            # seeds: finite and within ANGLE_BOUND_RAD; the roll the seed gives (position
            # only, or every roll equally close) is reduced to (-2 pi, 2 pi) (fmod, exact)
            if seed.ndim == 1:                   # one seed for all: scalars
                sd0, sd1, sd2, sd3 = seed.tolist()
                if not sd0 * sd0 + sd1 * sd1 + sd2 * sd2 + sd3 * sd3 <= _SEED_BOUND_SQ \
                        and not (np.abs(seed) <= ANGLE_BOUND_RAD).all():
                    valid[:] = False
                    sd0 = sd1 = sd2 = sd3 = 0.0
                sr3 = math.fmod(sd3, TWO_PI)
            else:
                valid &= (np.abs(seed) <= ANGLE_BOUND_RAD).all(axis=1)
                sd0, sd1, sd2, sd3 = (np.ascontiguousarray(seed[:, k]) for k in range(4))
                sr3 = np.fmod(sd3, TWO_PI)
            if orient:
                if R_tool is not None:           # R_target_4 = R_target_tool R_4_tool^T
                    C = (T[:, :3, :3] @ self.R_tool.T).reshape(n, 9)
                    ks = range(9)
                else:
                    ks = (0, 1, 2, 4, 5, 6, 8, 9, 10)
                Rc = [np.ascontiguousarray(C[:, k]) for k in ks]
                a00, a01, a02, a10, a11, a12, a20, a21, a22 = Rc
                # orthonormal columns and det +1 (NaN / inf fail the comparisons)
                valid &= _rotation_ok(*Rc)
            # ---- position: reach, psi, theta1
            rxy = px * px
            rxy += py * py
            r2 = pz * pz
            r2 += rxy
            np.sqrt(rxy, out=rxy)
            r = np.sqrt(r2)
            reach = (r <= r_hi) & (r >= r_lo)
            c_psi = d2d2_LL - r2
            c_psi /= two_d2_L
            np.clip(c_psi, -1.0, 1.0, out=c_psi)
            psi = np.arccos(c_psi)
            s_psi = 1.0 - c_psi * c_psi
            np.sqrt(s_psi, out=s_psi)                # psi in [0, pi]
            psi_ok = (psi >= psi_lo) & (psi <= psi_hi)
            measure = rxy * s_psi
            measure /= d2_L
            base = _atan2(py, px)
            c1 = px / rxy
            s1 = py / rxy
            on_axis = rxy <= AXIS_TOL_M
            if on_axis.any():
                for i in np.flatnonzero(on_axis & valid & reach):
                    z4 = None if position_only else (float(a02[i]), float(a12[i]))
                    s0 = sd0 if seed.ndim == 1 else float(sd0[i])
                    base[i] = self._axis_theta1(z4, s0, pz[i], psi[i])
                c1[on_axis] = np.cos(base[on_axis])
                s1[on_axis] = np.sin(base[on_axis])
                measure[on_axis] = 0.0
            # arm plane: (cos t2, sin t2) = u conj(w) / r^2 with u = rho - i pz, rho = +-rxy,
            # w = d2 - L e^{-i psi}: front (rw - zv, -zw - rv), back (-rw - zv, rv - zw)
            wr = d2 - L * c_psi
            wi = L * s_psi
            np.divide(1.0, r2, out=r2)               # r2 := 1 / r^2
            wr *= r2
            wi *= r2
            rw, rv, zw, zv = rxy * wr, rxy * wi, pz * wr, pz * wi
            if orient:
                # target rows against x1, y1 of the front shoulder (the back one flips both)
                m0, m1, m2 = (c1 * a0 + s1 * a1 for a0, a1 in ((a00, a10), (a01, a11),
                                                               (a02, a12)))
                k0, k1, k2 = (s1 * a0 - c1 * a1 for a0, a1 in ((a00, a10), (a01, a11),
                                                               (a02, a12)))

            def shoulder(sg, t1, c2, s2, cp, sp, psi_s, sd, rows):
                """Joint angles, residual, distance of one shoulder on some rows."""
                s0, s1_, s2_, s3, r3 = sd          # r3: the seed roll reduced
                t2 = _atan2(s2, c2)
                t5 = t2 - psi_s
                w1 = _window(t1, lo0)
                w2 = _window(t2, lo1)
                w5 = _window(t5, lo2)
                ok = (w1 <= hi0) & (w2 <= hi1) & (w5 <= hi2)
                dw = w2 - w5
                dw -= psi_s
                ok &= np.abs(dw) < 1.0
                c5 = c2 * cp
                c5 += s2 * sp
                s5 = s2 * cp
                s5 -= c2 * sp
                if orient:
                    M0, M1, M2, K0, K1, K2, A20, A21, A22 = (
                        x if rows is None else x[rows]
                        for x in (m0, m1, m2, k0, k1, k2, a20, a21, a22))
                    if sg < 0:
                        M0, M1, M2, K0, K1 = -M0, -M1, -M2, -K0, -K1
                    xs = K1 - s5 * M0
                    xs -= c5 * A20
                    ys = K0 + s5 * M1
                    ys += c5 * A21
                    t4 = _atan2(ys, xs)
                    xs *= xs
                    ys *= ys
                    xs += ys
                    free = ~(xs > ROLL_FREE_TOL * ROLL_FREE_TOL)
                    if free.any():            # every roll equally close: keep the seed's
                        t4[free] = r3 if np.ndim(r3) == 0 else r3[free]
                    n02 = s5 * M2
                    n02 += c5 * A22
                    n02 *= n02
                    n02 += K2 * K2
                    np.sqrt(n02, out=n02)
                    n22 = s5 * A22
                    n22 -= c5 * M2
                    res = _atan2(n02, n22)
                    rkey = res
                else:
                    t4 = np.broadcast_to(r3, t2.shape).copy()
                    res = np.full(t2.shape, np.nan)
                    rkey = np.zeros(t2.shape)
                dist = _sq(w1 - s0, wt0)
                dist += _sq(w2 - s1_, wt1)
                dist += _sq(w5 - s2_, wt2)
                # best 2 pi window of joint4 (the residual is the same for all)
                w4 = _window(t4, lo3)
                d = _sq(w4 - s3, wt3)
                d += dist
                ok &= w4 <= hi3
                for _ in range(self._n_windows(3) - 1):
                    v = w4 + TWO_PI
                    dv = _sq(v - s3, wt3)
                    dv += dist
                    take = v <= hi3
                    take &= dv < d
                    take &= ok
                    w4 += take * TWO_PI         # = v where taken
                    np.copyto(d, dv, where=take)
                np.copyto(d, np.inf, where=~ok)
                return (w1, w2, w5, w4), d, rkey, res, (c2, s2, c5, s5)

            # ---- front shoulder on every row
            (qf, d_f, rkey_f, res_f, (c2, s2, c5, s5)) = shoulder(
                1.0, base, rw - zv, -zw - rv, c_psi, s_psi, psi, (sd0, sd1, sd2, sd3, sr3), None)
            d_f[~psi_ok] = np.inf
            q_best = list(qf)
            best_d, best_res = d_f, res_f
            cs_best = [c1, s1, c2, s2, c5, s5]
            # ---- back shoulder (theta1 + pi) on the rows where joints 1 and 2 may fit:
            # t in a window [lo, hi] narrower than 2 pi (mod 2 pi) iff
            # cos(t - mid) >= cos(half width); a 1e-6 margin keeps the test conservative
            c2b = -rw - zv
            s2b = rv - zw
            cand = psi_ok.copy()
            for c, s, lo, hi, sg in ((c1, s1, lo0, hi0, -1.0), (c2b, s2b, lo1, hi1, 1.0)):
                mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
                cm = c * (sg * math.cos(mid))
                cm += s * (sg * math.sin(mid))
                cand &= cm >= math.cos(half) - 1e-6
            idx = np.flatnonzero(cand)
            if idx.size:
                sdb = tuple(x if np.ndim(x) == 0 else x[idx]
                            for x in (sd0, sd1, sd2, sd3, sr3))
                tb = base[idx] + math.pi
                qb, d_b, rkey_b, res_b, csb = shoulder(
                    -1.0, tb, c2b[idx], s2b[idx], c_psi[idx], s_psi[idx], psi[idx], sdb, idx)
                # lexicographic: smallest orientation residual (to 1e-9 rad), then distance
                br = np.where(np.isfinite(best_d[idx]), rkey_f[idx], np.inf)
                better = np.isfinite(d_b) & ((rkey_b < br - 1e-9)
                                             | ((rkey_b <= br + 1e-9) & (d_b < best_d[idx])))
                j = idx[better]
                best_d[j] = d_b[better]
                best_res[j] = res_b[better]
                for k in range(4):
                    q_best[k][j] = qb[k][better]
                cs_best[0] = c1.copy()
                cs_best[1] = s1.copy()
                cs_best[0][j] = -c1[j]
                cs_best[1][j] = -s1[j]
                for k in range(4):
                    cs_best[2 + k][j] = csb[k][better]
            success = valid & reach & np.isfinite(best_d)
            # reason codes (indices into REASONS), by increasing precedence
            fail = ~success
            code = np.where(success, 0, REASONS.index(REASON_JOINT_LIMITS)).astype(np.int8)
            code[fail & ~psi_ok] = REASONS.index(REASON_PARALLELOGRAM)
            code[fail & (s_psi < ELBOW_SINGULAR_TOL)] = REASONS.index(REASON_SINGULAR)
            code[~reach] = REASONS.index(REASON_OUT_OF_REACH)
            code[~valid] = REASONS.index(REASON_INVALID_INPUT)
            # position residual of the solution equations (from the cosines and sines the
            # angles were computed from; the scalar solve recomputes them from the angles)
            cc1, ss1, c2, s2, c5, s5 = cs_best
            rho = d2 * c2
            rho -= L * c5
            ex = rho * cc1
            ex -= px
            ey = rho * ss1
            ey -= py
            ez = L * s5
            ez -= d2 * s2
            ez -= pz
            ex *= ex
            ex += ey * ey
            ex += ez * ez
            np.sqrt(ex, out=perr_o)
            success_o[...] = success
            code_o[...] = code
            for k in range(4):
                q_o[:, k] = q_best[k]
            res_o[...] = best_res
            measure_o[...] = measure
            q_o[fail] = np.nan
            perr_o[fail] = np.nan
            res_o[fail] = np.nan
            measure_o[fail] = np.nan

    def _n_windows(self, i):
        return int(math.floor((self.hi[i] - self.lo[i]) / TWO_PI)) + 1


def _atan2(y, x):
    """
    Compute np.arctan2(y, x) within 1 ulp from np.arctan.

    Same signed-zero conventions; NaN for x = y = 0. From np.arctan, which is about 3 times
    faster here.
    """
    t = y / x
    np.arctan(t, out=t)
    c = np.copysign(np.pi, y)
    c *= np.signbit(x)
    t += c
    return t


def _window(t, lo):
    """Return t + 2 pi k with the smallest k that puts it at or above lo (arrays)."""
    w = lo - t
    w /= TWO_PI
    np.ceil(w, out=w)
    w *= TWO_PI
    w += t
    return w


def _sq(x, weight):
    """Return weight * x**2, in place on the temporary x."""
    x *= x
    if weight != 1.0:
        x *= weight
    return x


def _dot3(a, b, c, x, y, z):
    out = a * x
    out += b * y
    out += c * z
    return out


def _rotation_ok(a00, a01, a02, a10, a11, a12, a20, a21, a22):
    """Columns orthonormal and det +1 within ROTATION_TOL (False for NaN / inf)."""
    tol = ROTATION_TOL
    e = _dot3(a00, a10, a20, a00, a10, a20)
    e -= 1.0
    np.abs(e, out=e)
    for x in (_dot3(a01, a11, a21, a01, a11, a21), _dot3(a02, a12, a22, a02, a12, a22)):
        x -= 1.0
        np.abs(x, out=x)
        np.maximum(e, x, out=e)
    for x in (_dot3(a00, a10, a20, a01, a11, a21), _dot3(a00, a10, a20, a02, a12, a22),
              _dot3(a01, a11, a21, a02, a12, a22)):
        np.abs(x, out=x)
        np.maximum(e, x, out=e)
    det = a11 * a22
    det -= a12 * a21
    det *= a00
    t = a10 * a22
    t -= a12 * a20
    t *= a01
    det -= t
    t = a10 * a21
    t -= a11 * a20
    t *= a02
    det += t
    det -= 1.0
    np.abs(det, out=det)
    np.maximum(e, det, out=e)
    return e <= tol
