"""Inverse geometric model of the parallelogram arm: analytic, all branches (thesis 2.22–2.39).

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
  t4 = atan2(N10 - N01, N00 + N11) (a geodesic least-squares fit); the angle left over is the
  orientation residual.
* Each branch angle is mapped into its joint-limit window by adding 2 pi k, for every k that
  fits (joint4 spans 540 deg, so it may give two solutions; joint5 lives around -pi).

Failures are data: an :class:`IkResult` with ``success=False`` and a ``reason`` from
:data:`REASONS`. Only a wrong shape raises (programmer error).
"""

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np

from .description import MOTOR_JOINTS, RobotDescription

# --- reason vocabulary (IkResult.reason, IkBranch.status; stable strings for the ROS service)
REASON_OK = ''
REASON_OUT_OF_REACH = 'out_of_reach'          # |p| outside [|d2 - L|, d2 + L]
REASON_JOINT_LIMITS = 'joint_limits'          # a motor angle outside its limits in every 2 pi k
REASON_PARALLELOGRAM = 'parallelogram_limit'  # psi outside [min_angle, max_angle] (or crossed)
REASON_SINGULAR = 'singular'                  # the only geometric solution is a flat loop
REASON_INVALID_INPUT = 'invalid_input'        # NaN / inf, not a rotation, bad bottom row
REASON_ORIENTATION = 'orientation_unreachable'  # residual above the caller's tolerance
REASONS = (REASON_OK, REASON_OUT_OF_REACH, REASON_JOINT_LIMITS, REASON_PARALLELOGRAM,
           REASON_SINGULAR, REASON_INVALID_INPUT, REASON_ORIENTATION)

TWO_PI = 2.0 * math.pi
LIMIT_TOL_RAD = 1e-12      # a limit hit exactly (to rounding) still counts as inside
REACH_TOL_M = 1e-12        # |p| this close to the reach bounds is clamped onto them
AXIS_TOL_M = 1e-12         # wrist this close to z0: shoulder singularity, theta1 undetermined
ELBOW_SINGULAR_TOL = 1e-9  # |sin psi| below this: flat loop (elbow singularity)
ROTATION_TOL = 1e-6        # |R^T R - I| and |det R - 1| accepted for a target rotation
DEFAULT_WEIGHTS = (1.0, 1.0, 1.0, 1.0)  # seed distance: sum w_i (q_i - seed_i)^2
BATCH_BLOCK = 16384        # poses per vectorized block (temporaries stay in cache)


class IkBranch:
    """One geometric branch and what became of it (``message`` is built on first access)."""

    __slots__ = ('shoulder', 'elbow', 'status', 'q', 'n_solutions', '_explain')

    def __init__(self, shoulder, elbow, status, q, n_solutions, explain=None):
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

    def __repr__(self):
        return (f'IkBranch(shoulder={self.shoulder!r}, elbow={self.elbow!r}, '
                f'status={self.status!r}, q={self.q!r}, n_solutions={self.n_solutions})')


class IkResult:
    """Result of :meth:`IkSolver.solve`.

    success, reason (one of REASONS), message (names the field and the value at fault);
    solutions: motor-angle arrays (joint1, joint2, joint5, joint4), best first = smallest
    orientation residual, then nearest the seed; orientation_errors: per solution (rad);
    position_error (m) and orientation_error (rad) of solutions[0] (orientation_error is NaN
    in position-only mode; both NaN on failure); singularity_measure: |det J_position| /
    (d2 L (d2 + L)), 0 on a singularity; branches: every geometric branch with its status
    (built on first access).
    """

    __slots__ = ('success', 'reason', 'message', 'solutions', 'position_error',
                 'orientation_error', 'singularity_measure', 'orientation_errors',
                 '_branch_data', '_explain', '_branches')

    def __init__(self, success, reason, message, solutions, position_error, orientation_error,
                 singularity_measure, orientation_errors=(), branch_data=(), explain=None):
        self.success = success
        self.reason = reason
        self.message = message
        self.solutions = solutions
        self.position_error = position_error
        self.orientation_error = orientation_error
        self.singularity_measure = singularity_measure
        self.orientation_errors = orientation_errors
        self._branch_data = branch_data
        self._explain = explain
        self._branches = None

    @property
    def branches(self) -> Tuple[IkBranch, ...]:
        if self._branches is None:
            self._branches = tuple(IkBranch(*b, self._explain) for b in self._branch_data)
        return self._branches

    @property
    def q(self) -> Optional[np.ndarray]:
        """The best solution, or None."""
        return self.solutions[0] if self.solutions else None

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


def _windows(a, lo, hi):
    """All a + 2 pi k inside [lo, hi] (with LIMIT_TOL_RAD), ascending."""
    k = math.ceil((lo - LIMIT_TOL_RAD - a) / TWO_PI)
    out = []
    v = a + k * TWO_PI
    while v <= hi + LIMIT_TOL_RAD:
        out.append(min(max(v, lo), hi))
        v += TWO_PI
    return out


def _roll(R, c1, s1, c5, s5, seed_t4):
    """Closest roll t4 and the residual angle (rad) for the target rotation R (R_0_4 as 9
    floats, row-major), given cos/sin of t1 and t5 (see the module doc)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
    # N = (Rz(t1) B(t5))^T R
    u0x, u0y = -c1 * s5, -s1 * s5
    u2x, u2y = -c1 * c5, -s1 * c5
    n00 = u0x * r00 + u0y * r10 - c5 * r20
    n01 = u0x * r01 + u0y * r11 - c5 * r21
    n02 = u0x * r02 + u0y * r12 - c5 * r22
    n10 = s1 * r00 - c1 * r10
    n11 = s1 * r01 - c1 * r11
    n12 = s1 * r02 - c1 * r12
    n20 = u2x * r00 + u2y * r10 + s5 * r20
    n21 = u2x * r01 + u2y * r11 + s5 * r21
    n22 = u2x * r02 + u2y * r12 + s5 * r22
    ys, xs = n10 - n01, n00 + n11
    h = math.sqrt(xs * xs + ys * ys)
    if h > 1e-12:
        t4 = math.atan2(ys, xs)
        c4, s4 = xs / h, ys / h
    else:                       # every roll is equally close: keep the seed's
        t4 = seed_t4
        c4, s4 = math.cos(t4), math.sin(t4)
    # E = Rz(t4)^T N; residual = rotation angle of E (atan2 form: accurate near 0)
    e01 = c4 * n01 + s4 * n11
    e10 = -s4 * n00 + c4 * n10
    e02 = c4 * n02 + s4 * n12
    e12 = -s4 * n02 + c4 * n12
    tr = c4 * xs + s4 * ys + n22
    sx, sy, sz = n21 - e12, e02 - n20, e10 - e01
    return t4, math.atan2(0.5 * math.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))


def _fail(reason, message):
    nan = math.nan
    return IkResult(False, reason, message, (), nan, nan, nan)


class IkSolver:
    """The analytic IGM for one robot description (fixed model; no per-call state)."""

    def __init__(self, geometry, desc: RobotDescription, weights=DEFAULT_WEIGHTS):
        self.available = bool(geometry._closed_form)
        self.d2 = float(geometry.d2)
        self.L = float(geometry.L)
        self.r_max = self.d2 + self.L
        self.r_min = abs(self.d2 - self.L)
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

    # ----------------------------------------------------------------- input checks
    def _check_pose(self, T, position_only):
        """(position, R_target_4 as 9 floats row-major or None, message)."""
        if type(T) is not np.ndarray or T.dtype != np.float64:
            T = np.asarray(T, dtype=float)
        if position_only and T.shape == (3,):
            p = T.tolist()
            if not math.isfinite(p[0] + p[1] + p[2]):
                return None, None, f'position: not finite, got {p!r}'
            return p, None, ''
        if T.shape != (4, 4):
            raise ValueError(f'T: expected a (4, 4) homogeneous transform (or (N, 4, 4) for a '
                             f'batch, or a (3,) position with position_only), got {T.shape}')
        (a00, a01, a02, px, a10, a11, a12, py, a20, a21, a22, pz,
         b0, b1, b2, b3) = T.ravel().tolist()
        if not (b0 == 0.0 and b1 == 0.0 and b2 == 0.0 and b3 == 1.0):   # also for NaN
            return None, None, f'T: bottom row must be [0, 0, 0, 1], got {[b0, b1, b2, b3]!r}'
        p = [px, py, pz]
        if not math.isfinite(px + py + pz):
            return None, None, f'T: position not finite, got {p!r}'
        if position_only:
            return p, None, ''
        # columns orthonormal and right-handed; NaN / inf make det NaN / inf, so the
        # "not (... <= tol)" form rejects them as well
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
            if not all(map(math.isfinite, (a00, a01, a02, a10, a11, a12, a20, a21, a22))):
                return None, None, f'T: rotation part not finite, got {T.tolist()!r}'
            e = max(map(abs, (n0, n1, n2, o01, o02, o12)))
            return None, None, (f'T: rotation part is not a rotation matrix '
                                f'(orthonormality error {e:.3g}, det {det + 1.0:.6g})')
        R = (a00, a01, a02, a10, a11, a12, a20, a21, a22)
        if self.R_tool is not None:
            R = tuple((np.array(R).reshape(3, 3) @ self.R_tool.T).ravel().tolist())
        return p, R, ''

    # ----------------------------------------------------------------- scalar solve
    def ik(self, T, seed=None, position_only=False, orientation_tolerance=None):
        """Dispatch: T (4, 4) (or (3,) with position_only) -> solve; (N, 4, 4) or (N, 3) ->
        solve_batch."""
        nd = T.ndim if type(T) is np.ndarray else np.ndim(T)
        if nd == 3 or (nd == 2 and position_only and np.shape(T)[-1] == 3):
            return self.solve_batch(T, seed, position_only)
        return self.solve(T, seed, position_only, orientation_tolerance)

    def solve(self, T, seed=None, position_only=False, orientation_tolerance=None):
        """All solutions for a tool pose T (4x4, base_link), best first. See module doc."""
        if not self.available:
            raise NotImplementedError('analytic IK needs the parallelogram table of '
                                      'config/parabot.yaml (closed-form fk check failed)')
        if seed is None:
            seed = self.home
        else:
            seed = np.asarray(seed, dtype=float)
            if seed.shape != (4,):
                raise ValueError(f'seed: expected shape (4,) in motor order, got {seed.shape}')
            seed = seed.tolist()
            if not math.isfinite(seed[0] + seed[1] + seed[2] + seed[3]):
                return _fail(REASON_INVALID_INPUT, f'seed: not finite, got {seed!r}')
        p, R, msg = self._check_pose(T, position_only)
        if msg:
            return _fail(REASON_INVALID_INPUT, msg)
        px, py, pz = p
        d2, L = self.d2, self.L
        rxy = math.hypot(px, py)
        r = math.hypot(rxy, pz)
        if r > self.r_max + REACH_TOL_M or r < self.r_min - REACH_TOL_M:
            return _fail(REASON_OUT_OF_REACH,
                         f'position: distance {r:.6g} m from the shoulder is outside the reach '
                         f'[{self.r_min:.6g}, {self.r_max:.6g}] m')
        c_psi = (d2 * d2 + L * L - r * r) / (2.0 * d2 * L)
        if c_psi > 1.0:
            c_psi = 1.0
        elif c_psi < -1.0:
            c_psi = -1.0
        psi = math.acos(c_psi)
        s_psi = math.sin(psi)
        if rxy > AXIS_TOL_M:
            base = math.atan2(py, px)
            measure = rxy * s_psi / (d2 + L)
        else:
            base = self._axis_theta1(R, seed, pz, psi)
            measure = 0.0
        # The open elbow needs psi in range; the crossed elbow (psi' = -psi in (-pi, 0], and
        # -psi + 2 pi k never in (0, pi)) is never a solution: recorded, not windowed.
        if s_psi < ELBOW_SINGULAR_TOL:
            open_status = REASON_SINGULAR
        elif psi < self.psi_min - LIMIT_TOL_RAD or psi > self.psi_max + LIMIT_TOL_RAD:
            open_status = REASON_PARALLELOGRAM
        else:
            open_status = REASON_OK
        offset = math.atan2(L * s_psi, d2 - L * c_psi)
        nan = math.nan
        # arm plane: u = rho - i z = e^{i t2} w, w = d2 - L e^{-i psi} (|w| = r), so
        # (cos t2, sin t2) = u conj(w) / r^2 and t5 = t2 - psi; the crossed elbow has
        # t2x = t2 + 2 atan2(L sin psi, d2 - L cos psi)
        wr, wi = d2 - L * c_psi, L * s_psi
        r2 = r * r if r > 0.0 else 1.0     # r = 0 (d2 = L only): folded flat, singular
        if rxy > AXIS_TOL_M:
            c1, s1 = px / rxy, py / rxy
        else:
            c1, s1 = math.cos(base), math.sin(base)
        found = []          # (orientation residual, distance, q tuple)
        data = []           # branch records (shoulder, elbow, status, q, n)
        for shoulder, t1, rho, sg in (('front', base, rxy, 1.0),
                                      ('back', base + math.pi, -rxy, -1.0)):
            c2 = (rho * wr - pz * wi) / r2
            s2 = (-pz * wr - rho * wi) / r2
            t2 = math.atan2(s2, c2)
            t5 = t2 - psi
            if open_status:
                data.append((shoulder, 'open', open_status, (t1, t2, t5, nan), 0))
            elif self._narrow:
                # joints 1, 2, 5 have windows narrower than 2 pi: one candidate each
                lo0, lo1, lo2, lo3, hi0, hi1, hi2, hi3 = self._window_consts
                a = t1 + math.ceil((lo0 - t1) / TWO_PI) * TWO_PI
                b = t2 + math.ceil((lo1 - t2) / TWO_PI) * TWO_PI
                c = t5 + math.ceil((lo2 - t5) / TWO_PI) * TWO_PI
                if a > hi0 or b > hi1 or c > hi2 or abs(b - c - psi) > 1.0:
                    data.append((shoulder, 'open', REASON_JOINT_LIMITS, (t1, t2, t5, nan), 0))
                else:
                    sd0, sd1, sd2, sd3 = seed
                    if R is None:
                        t4, res = sd3, nan
                    else:
                        t4, res = _roll(R, sg * c1, sg * s1, c2 * c_psi + s2 * s_psi,
                                        s2 * c_psi - c2 * s_psi, sd3)
                    w0, w1, w2, w3 = self.weights
                    dist = w0 * (a - sd0) ** 2 + w1 * (b - sd1) ** 2 + w2 * (c - sd2) ** 2
                    v = t4 + math.ceil((lo3 - t4) / TWO_PI) * TWO_PI
                    n = 0
                    while v <= hi3:
                        found.append((res, dist + w3 * (v - sd3) ** 2, (a, b, c, v)))
                        n += 1
                        v += TWO_PI
                    data.append((shoulder, 'open', REASON_OK if n else REASON_JOINT_LIMITS,
                                 (t1, t2, t5, t4), n))
            else:
                n, t4 = self._expand(t1, t2, t5, psi, R, seed, found)
                data.append((shoulder, 'open', REASON_OK if n else REASON_JOINT_LIMITS,
                             (t1, t2, t5, t4), n))
            t2x = t2 + 2.0 * offset
            data.append((shoulder, 'crossed', REASON_PARALLELOGRAM, (t1, t2x, t2x + psi, nan),
                         0))
        if not found:
            res = IkResult(False, '', '', (), nan, nan, nan, (), data, self._explain)
            b = res.branches[0]
            res.reason, res.message = b.status, b.message
            return res
        if len(found) == 2:
            f0, f1 = found
            if R is not None and abs(f0[0] - f1[0]) > 1e-9:
                swap = f1[0] < f0[0]
            else:
                swap = f1[1] < f0[1]
            if swap:
                found.reverse()
        elif len(found) > 2:
            if R is not None:
                best_res = min([f[0] for f in found]) + 1e-9
                found.sort(key=lambda f: (f[0] > best_res, f[1]))
            else:
                found.sort(key=lambda f: f[1])
        res0, _, qb = found[0]
        t1, t2, t5 = qb[0], qb[1], qb[2]
        rho = d2 * math.cos(t2) - L * math.cos(t5)
        dz = -d2 * math.sin(t2) + L * math.sin(t5) - pz
        dx = rho * math.cos(t1) - px
        dy = rho * math.sin(t1) - py
        pos_err = math.sqrt(dx * dx + dy * dy + dz * dz)
        sols = tuple([np.array(f[2]) for f in found])
        errs = tuple([f[0] for f in found])
        if orientation_tolerance is not None and R is not None and res0 > orientation_tolerance:
            return IkResult(False, REASON_ORIENTATION,
                            f'orientation: closest reachable orientation is {res0:.6g} rad '
                            f'away (tolerance {orientation_tolerance!r} rad)',
                            sols, pos_err, res0, measure, errs, data, self._explain)
        return IkResult(True, REASON_OK, '', sols, pos_err, res0, measure, errs, data,
                        self._explain)

    def _expand(self, t1, t2, t5, psi, R, seed, found):
        """General windowing (joint1, joint2 or joint5 window wider than 2 pi): append every
        windowed solution of one open branch to `found`; return (number of solutions, roll t4)
        (t4 NaN when joints 1, 2, 5 already fail)."""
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
            t4, res = s3, math.nan
        else:
            t4, res = _roll(R, math.cos(t1), math.sin(t1), math.cos(t5), math.sin(t5), s3)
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

    def _axis_theta1(self, R, seed, pz, psi):
        """theta1 on the shoulder singularity (wrist on z0): any theta1 reaches the position.
        Take it from the target's roll axis z4 if that is not vertical, else from the seed."""
        if R is not None:
            zx, zy = R[2], R[5]       # third column of R_target_4
            if math.hypot(zx, zy) > 1e-9:
                # in the arm plane z4 = (-c5, 0, s5); rho = 0 gives the same t5 for both
                # shoulders: pick theta1 so that -c5 x1 points along the horizontal part
                t2 = math.atan2(-pz, 0.0) - math.atan2(self.L * math.sin(psi),
                                                       self.d2 - self.L * math.cos(psi))
                c5 = math.cos(t2 - psi)
                a = math.atan2(zy, zx)
                return a if -c5 >= 0.0 else a + math.pi
        return seed[0]

    def _explain(self, branch):
        """The message of a failed branch (built on demand)."""
        q = branch.q
        psi = q[1] - q[2]
        lo, hi = self.lo, self.hi
        if branch.status == REASON_SINGULAR:
            return (f'parallelogram angle joint2 - joint5 = {psi!r}: the loop is flat '
                    f'(elbow singularity)')
        if branch.elbow == 'crossed':
            return (f'parallelogram angle joint2 - joint5 = {psi!r} < 0: crossed loop '
                    f'(mirrored elbow)')
        if branch.status == REASON_PARALLELOGRAM:
            return (f'parallelogram angle joint2 - joint5 = {psi!r} outside '
                    f'[{self.psi_min!r}, {self.psi_max!r}]')
        for i in range(3):
            if not _windows(q[i], lo[i], hi[i]):
                return (f'{MOTOR_JOINTS[i]} = {q[i]!r} outside [{lo[i]!r}, {hi[i]!r}] '
                        f'for every 2 pi k')
        if not math.isnan(q[3]) and not _windows(q[3], lo[3], hi[3]):
            return f'joint4 = {q[3]!r} outside [{lo[3]!r}, {hi[3]!r}] for every 2 pi k'
        return (f'joint2 = {q[1]!r} and joint5 = {q[2]!r}: no 2 pi shift of both fits their '
                f'limits with the parallelogram angle {psi!r}')

    # ----------------------------------------------------------------- batch solve
    def solve_batch(self, T, seed=None, position_only=False):
        """Vectorized IK over T (N, 4, 4) (or (N, 3) positions with position_only): the best
        solution per pose (same rules as :meth:`solve`). seed: (4,) or (N, 4)."""
        if not self.available:
            raise NotImplementedError('analytic IK needs the parallelogram table')
        T = np.asarray(T, dtype=float)
        if position_only and T.ndim == 2 and T.shape[1] == 3:
            P = T
            R = None
        elif T.ndim == 3 and T.shape[1:] == (4, 4):
            P = T[:, :3, 3]
            R = None if position_only else T[:, :3, :3]
        else:
            raise ValueError(f'T: expected shape (N, 4, 4) (or (N, 3) with position_only), '
                             f'got {T.shape}')
        N = P.shape[0]
        seed = np.asarray(self.home if seed is None else seed, dtype=float)
        if seed.shape not in ((4,), (N, 4)):
            raise ValueError(f'seed: expected shape (4,) or ({N}, 4), got {seed.shape}')
        seed = np.broadcast_to(seed, (N, 4))
        if not self._narrow:
            return self._solve_batch_by_scalar(T, P, R is None, seed)
        if N <= BATCH_BLOCK:
            return self._solve_block(T, P, R, seed)
        # blocks small enough for the temporaries to stay in cache (and off mmap)
        parts = [self._solve_block(T[i:i + BATCH_BLOCK], P[i:i + BATCH_BLOCK],
                                   None if R is None else R[i:i + BATCH_BLOCK],
                                   seed[i:i + BATCH_BLOCK]) for i in range(0, N, BATCH_BLOCK)]
        return BatchIkResult(*(np.concatenate([getattr(p, f) for p in parts])
                               for f in BatchIkResult.__dataclass_fields__))

    def _solve_batch_by_scalar(self, T, P, position_only, seed):
        """Batch through the scalar solver (limit windows wider than 2 pi for joint1, joint2
        or joint5, which the vectorized path does not enumerate)."""
        N = P.shape[0]
        out = BatchIkResult(np.zeros(N, dtype=bool), np.full(N, REASON_OK, dtype=object),
                            np.full((N, 4), np.nan), np.full(N, np.nan), np.full(N, np.nan),
                            np.full(N, np.nan))
        for i in range(N):
            target = P[i] if (position_only and T.ndim == 2) else T[i]
            res = self.solve(target, seed[i], position_only)
            out.success[i], out.reason[i] = res.success, res.reason
            if res.success:
                out.q[i] = res.solutions[0]
                out.position_error[i] = res.position_error
                out.orientation_error[i] = res.orientation_error
                out.singularity_measure[i] = res.singularity_measure
        return out

    def _solve_block(self, T, P, R, seed):
        N = P.shape[0]
        d2, L = self.d2, self.L
        with np.errstate(invalid='ignore', over='ignore'):
            px = np.ascontiguousarray(P[:, 0])
            py = np.ascontiguousarray(P[:, 1])
            pz = np.ascontiguousarray(P[:, 2])
            # NaN / inf: explicit on the position and the seed; in the rotation part the
            # orthonormality test below fails for them (NaN compares False, inf gives inf)
            valid = np.isfinite(px + py + pz) & np.isfinite(seed.sum(axis=1))
            if T.ndim == 3:
                valid &= ((T[:, 3, 0] == 0.0) & (T[:, 3, 1] == 0.0) & (T[:, 3, 2] == 0.0)
                          & (T[:, 3, 3] == 1.0))
            if R is not None:
                if self.R_tool is not None:
                    R = R @ self.R_tool.T
                # the 9 components (row-major, contiguous copies), then orthonormality, det
                R = [np.ascontiguousarray(R[:, i, j]) for i in range(3) for j in range(3)]
                a00, a01, a02, a10, a11, a12, a20, a21, a22 = R
                e = np.abs(a00 * a00 + a10 * a10 + a20 * a20 - 1.0)
                for x in (np.abs(a01 * a01 + a11 * a11 + a21 * a21 - 1.0),
                          np.abs(a02 * a02 + a12 * a12 + a22 * a22 - 1.0),
                          np.abs(a00 * a01 + a10 * a11 + a20 * a21),
                          np.abs(a00 * a02 + a10 * a12 + a20 * a22),
                          np.abs(a01 * a02 + a11 * a12 + a21 * a22)):
                    np.maximum(e, x, out=e)
                det = (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
                       + a02 * (a10 * a21 - a11 * a20))
                valid &= (e <= ROTATION_TOL) & (np.abs(det - 1.0) <= ROTATION_TOL)
            rxy = np.hypot(px, py)
            r = np.hypot(rxy, pz)
            reach = (r <= self.r_max + REACH_TOL_M) & (r >= self.r_min - REACH_TOL_M)
            c_psi = np.clip((d2 * d2 + L * L - r * r) / (2.0 * d2 * L), -1.0, 1.0)
            psi = np.arccos(c_psi)
            s_psi = np.sqrt(1.0 - c_psi * c_psi)       # psi in [0, pi]
            psi_ok = (psi >= self.psi_min - LIMIT_TOL_RAD) & (psi <= self.psi_max + LIMIT_TOL_RAD)
            measure = rxy * s_psi / (d2 + L)
            base = np.arctan2(py, px)
            c1 = px / rxy
            s1 = py / rxy
            on_axis = rxy <= AXIS_TOL_M
            if on_axis.any():
                for i in np.flatnonzero(on_axis & valid & reach):
                    Ri = None if R is None else tuple(float(c[i]) for c in R)
                    base[i] = self._axis_theta1(Ri, seed[i].tolist(), pz[i], psi[i])
                c1 = np.where(on_axis, np.cos(base), c1)
                s1 = np.where(on_axis, np.sin(base), s1)
                measure = np.where(on_axis, 0.0, measure)
            # arm plane: u = rho - i z = e^{i t2} w with w = d2 - L e^{-i psi}, |w| = r
            wr = d2 - L * c_psi
            wi = L * s_psi
            r2 = r * r
            lo0, lo1, lo2, lo3, hi0, hi1, hi2, hi3 = self._window_consts
            sd0, sd1, sd2, sd3 = (np.ascontiguousarray(seed[:, i]) for i in range(4))
            wt0, wt1, wt2, wt3 = self.weights
            bq = [np.full(N, np.nan) for _ in range(4)]
            bcs = [np.full(N, np.nan) for _ in range(6)]   # c1 s1 c2 s2 c5 s5 of the best
            best_dist = np.full(N, np.inf)
            best_rkey = np.full(N, np.inf)
            best_res = np.full(N, np.nan)
            n4 = self._n_windows(3)
            for sign in (1.0, -1.0):
                rho = sign * rxy
                t1 = base if sign > 0 else base + math.pi
                # e^{i t2} = u conj(w) / r^2, u = rho - i pz
                c2 = (rho * wr - pz * wi) / r2
                s2 = (-pz * wr - rho * wi) / r2
                t2 = np.arctan2(s2, c2)
                t5 = t2 - psi
                w1 = t1 + np.ceil((lo0 - t1) / TWO_PI) * TWO_PI
                w2 = t2 + np.ceil((lo1 - t2) / TWO_PI) * TWO_PI
                w5 = t5 + np.ceil((lo2 - t5) / TWO_PI) * TWO_PI
                ok = (psi_ok & (w1 <= hi0) & (w2 <= hi1) & (w5 <= hi2)
                      & (np.abs(w2 - w5 - psi) < 1.0))
                idx = np.flatnonzero(ok)
                if idx.size == 0:
                    continue
                # the rest only on the rows where this shoulder fits joints 1, 2, 5
                w1, w2, w5 = w1[idx], w2[idx], w5[idx]
                c2, s2 = c2[idx], s2[idx]
                cp, sp = c_psi[idx], s_psi[idx]
                c5 = c2 * cp + s2 * sp                 # t5 = t2 - psi
                s5 = s2 * cp - c2 * sp
                cc1, ss1 = sign * c1[idx], sign * s1[idx]
                s3 = sd3[idx]
                if R is None:
                    t4 = s3
                    res = np.full(idx.size, np.nan)
                    rkey = np.zeros(idx.size)
                else:
                    t4, res = self._roll_batch([c[idx] for c in R], cc1, ss1, c5, s5, s3)
                    rkey = res
                dist = (wt0 * (w1 - sd0[idx]) ** 2 + wt1 * (w2 - sd1[idx]) ** 2
                        + wt2 * (w5 - sd2[idx]) ** 2)
                # best 2 pi window of joint4 for this shoulder (same residual for all)
                w4 = t4 + np.ceil((lo3 - t4) / TWO_PI) * TWO_PI
                ok4 = w4 <= hi3
                d = np.where(ok4, dist + wt3 * (w4 - s3) ** 2, np.inf)
                for _ in range(n4 - 1):
                    v = w4 + TWO_PI
                    dv = np.where(v <= hi3, dist + wt3 * (v - s3) ** 2, np.inf)
                    take = dv < d
                    w4 = np.where(take, v, w4)
                    d = np.where(take, dv, d)
                br = best_rkey[idx]
                # lexicographic: smallest orientation residual (to 1e-9 rad), then distance
                better = np.isfinite(d) & ((rkey < br - 1e-9)
                                           | ((rkey <= br + 1e-9) & (d < best_dist[idx])))
                j = idx[better]
                best_dist[j] = d[better]
                best_rkey[j] = np.minimum(rkey, br)[better]
                best_res[j] = res[better]
                for k, col in enumerate((w1, w2, w5, w4)):
                    bq[k][j] = col[better]
                for k, col in enumerate((cc1, ss1, c2, s2, c5, s5)):
                    bcs[k][j] = col[better]
            success = valid & reach & np.isfinite(best_dist)
            # reason codes (indices into REASONS), by increasing precedence
            code = np.where(success, 0, REASONS.index(REASON_JOINT_LIMITS))
            code[~success & ~psi_ok] = REASONS.index(REASON_PARALLELOGRAM)
            code[~success & (s_psi < ELBOW_SINGULAR_TOL)] = REASONS.index(REASON_SINGULAR)
            code[~reach] = REASONS.index(REASON_OUT_OF_REACH)
            code[~valid] = REASONS.index(REASON_INVALID_INPUT)
            reason = np.array(REASONS, dtype=object)[code]
            best_q = np.stack(bq, axis=1)
            best_q[~success] = np.nan
            # position residual of the solution equations (from the cosines and sines the
            # angles were computed from; the scalar solve recomputes them from the angles)
            cc1, ss1, c2, s2, c5, s5 = bcs
            rho = d2 * c2 - L * c5
            pos_err = np.sqrt((rho * cc1 - px) ** 2 + (rho * ss1 - py) ** 2
                              + (-d2 * s2 + L * s5 - pz) ** 2)
            pos_err[~success] = np.nan
            best_res[~success] = np.nan
            measure = np.where(success, measure, np.nan)
        return BatchIkResult(success, reason, best_q, pos_err, best_res, measure)

    def _n_windows(self, i):
        return int(math.floor((self.hi[i] - self.lo[i]) / TWO_PI)) + 1

    @staticmethod
    def _roll_batch(R, c1, s1, c5, s5, seed_t4):
        """Vectorized _roll from the cosines/sines of t1 and t5; R: the 9 component arrays
        of R_target_4 (row-major)."""
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        u0x, u0y = -c1 * s5, -s1 * s5
        u2x, u2y = -c1 * c5, -s1 * c5
        n00 = u0x * r00 + u0y * r10 - c5 * r20
        n01 = u0x * r01 + u0y * r11 - c5 * r21
        n02 = u0x * r02 + u0y * r12 - c5 * r22
        n10 = s1 * r00 - c1 * r10
        n11 = s1 * r01 - c1 * r11
        n12 = s1 * r02 - c1 * r12
        n20 = u2x * r00 + u2y * r10 + s5 * r20
        n21 = u2x * r01 + u2y * r11 + s5 * r21
        n22 = u2x * r02 + u2y * r12 + s5 * r22
        ys = n10 - n01
        xs = n00 + n11
        h = np.sqrt(xs * xs + ys * ys)
        t4 = np.arctan2(ys, xs)
        c4, s4 = xs / h, ys / h
        free = ~(h > 1e-12)
        if free.any():          # every roll equally close: keep the seed's
            t4[free] = seed_t4[free]
            c4[free], s4[free] = np.cos(seed_t4[free]), np.sin(seed_t4[free])
        e01 = c4 * n01 + s4 * n11
        e10 = -s4 * n00 + c4 * n10
        e02 = c4 * n02 + s4 * n12
        e12 = -s4 * n02 + c4 * n12
        tr = c4 * xs + s4 * ys + n22
        sx, sy, sz = n21 - e12, e02 - n20, e10 - e01
        res = np.arctan2(0.5 * np.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))
        return t4, res


# ----------------------------------------------------------------- limits
def limit_violation(desc: RobotDescription, q):
    """(reason, message) for motor angles q (4,): ('', '') if within the joint limits and the
    parallelogram range psi = joint2 - joint5 in [min_angle, max_angle]."""
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise ValueError(f'q: expected shape (4,) in motor order {MOTOR_JOINTS}, '
                         f'got {q.shape}')
    values = q.tolist()
    for joint, v in zip(MOTOR_JOINTS, values):
        if not math.isfinite(v):
            return REASON_INVALID_INPUT, f'{joint} = {v!r} is not finite'
    for joint, v in zip(MOTOR_JOINTS, values):
        lim = desc.limits[joint]
        if not lim.lower - LIMIT_TOL_RAD <= v <= lim.upper + LIMIT_TOL_RAD:
            return REASON_JOINT_LIMITS, (f'{joint} = {v!r} outside its limits '
                                         f'[{lim.lower!r}, {lim.upper!r}]')
    psi = values[1] - values[2]
    pmin, pmax = desc.parallelogram_range
    if not pmin - LIMIT_TOL_RAD <= psi <= pmax + LIMIT_TOL_RAD:
        return REASON_PARALLELOGRAM, (f'parallelogram angle joint2 - joint5 = {psi!r} outside '
                                      f'[{pmin!r}, {pmax!r}]')
    return REASON_OK, ''


def within_limits(desc: RobotDescription, q):
    """True if q (4,) is within limits (see limit_violation); (N, 4) -> (N,) bool."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        return limit_violation(desc, q)[0] == REASON_OK
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f'q: expected shape (4,) or (N, 4), got {q.shape}')
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS]) - LIMIT_TOL_RAD
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS]) + LIMIT_TOL_RAD
    psi = q[:, 1] - q[:, 2]
    pmin, pmax = desc.parallelogram_range
    with np.errstate(invalid='ignore'):
        return (np.all((q >= lo) & (q <= hi), axis=1) & (psi >= pmin - LIMIT_TOL_RAD)
                & (psi <= pmax + LIMIT_TOL_RAD))
