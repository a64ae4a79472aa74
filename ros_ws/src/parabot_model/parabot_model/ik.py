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


@dataclass(frozen=True)
class IkBranch:
    """One geometric branch and what became of it."""

    shoulder: str            # 'front' (theta1 = atan2(py, px)) or 'back' (theta1 + pi)
    elbow: str               # 'open' (psi > 0) or 'crossed' (psi < 0: never a solution)
    status: str              # REASON_OK if it gave at least one solution, else a reason
    message: str             # human-readable detail naming the joint and the value
    q: Tuple[float, ...]     # the branch's motor angles before 2 pi windowing (joint1, 2, 5, 4)
    n_solutions: int


@dataclass(frozen=True)
class IkResult:
    """Result of :meth:`IkSolver.solve`. ``solutions[0]`` is the best (nearest the seed among
    those with the smallest orientation residual). Errors refer to ``solutions[0]``;
    ``orientation_error`` is NaN in position-only mode; all errors are NaN on failure."""

    success: bool
    reason: str
    message: str
    solutions: Tuple[np.ndarray, ...]
    branches: Tuple[IkBranch, ...]
    position_error: float          # m
    orientation_error: float       # rad
    singularity_measure: float     # |det J_position| / (d2 L (d2 + L)), 0 on a singularity
    orientation_errors: Tuple[float, ...] = ()   # per solution, rad

    @property
    def q(self) -> Optional[np.ndarray]:
        """The best solution, or None."""
        return self.solutions[0] if self.solutions else None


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


def _fail(reason, message, branches=()):
    nan = math.nan
    return IkResult(False, reason, message, (), tuple(branches), nan, nan, nan)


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
        self.home = tuple(float(v) for v in desc.home)
        self.weights = tuple(float(w) for w in weights)
        R_tool = geometry.T_4_tool[:3, :3]
        self.R_tool = None if np.array_equal(R_tool, np.eye(3)) else R_tool.copy()

    # ----------------------------------------------------------------- input checks
    def _check_pose(self, T, position_only):
        """(position, R_target_4 as 9 floats row-major or None, message)."""
        T = np.asarray(T, dtype=float)
        if position_only and T.shape == (3,):
            p = T.tolist()
            if not math.isfinite(p[0] + p[1] + p[2]):
                return None, None, f'position: not finite, got {p!r}'
            return p, None, ''
        if T.shape != (4, 4):
            raise ValueError(f'T: expected a (4, 4) homogeneous transform (or (N, 4, 4) for a '
                             f'batch, or a (3,) position with position_only), got {T.shape}')
        m = T.tolist()
        r0, r1, r2, r3 = m
        flat_sum = sum(r0) + sum(r1) + sum(r2) + sum(r3)
        if not math.isfinite(flat_sum):
            return None, None, f'T: not finite, got {m!r}'
        if r3 != [0.0, 0.0, 0.0, 1.0]:
            return None, None, f'T: bottom row must be [0, 0, 0, 1], got {r3!r}'
        p = [r0[3], r1[3], r2[3]]
        if position_only:
            return p, None, ''
        a00, a01, a02 = r0[0], r0[1], r0[2]
        a10, a11, a12 = r1[0], r1[1], r1[2]
        a20, a21, a22 = r2[0], r2[1], r2[2]
        # columns orthonormal and right-handed
        e = max(abs(a00 * a00 + a10 * a10 + a20 * a20 - 1.0),
                abs(a01 * a01 + a11 * a11 + a21 * a21 - 1.0),
                abs(a02 * a02 + a12 * a12 + a22 * a22 - 1.0),
                abs(a00 * a01 + a10 * a11 + a20 * a21),
                abs(a00 * a02 + a10 * a12 + a20 * a22),
                abs(a01 * a02 + a11 * a12 + a21 * a22))
        det = (a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20)
               + a02 * (a10 * a21 - a11 * a20))
        if e > ROTATION_TOL or abs(det - 1.0) > ROTATION_TOL:
            return None, None, (f'T: rotation part is not a rotation matrix '
                                f'(orthonormality error {e:.3g}, det {det:.6g})')
        R = (a00, a01, a02, a10, a11, a12, a20, a21, a22)
        if self.R_tool is not None:
            R = tuple((np.array(R).reshape(3, 3) @ self.R_tool.T).ravel().tolist())
        return p, R, ''

    # ----------------------------------------------------------------- scalar solve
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
            if not all(map(math.isfinite, seed)):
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
        c_psi = 1.0 if c_psi > 1.0 else (-1.0 if c_psi < -1.0 else c_psi)
        psi0 = math.acos(c_psi)
        s_psi = math.sin(psi0)
        measure = rxy * s_psi / (d2 + L)

        if rxy > AXIS_TOL_M:
            base = math.atan2(py, px)
        else:
            base = self._axis_theta1(R, seed, pz, psi0)
            measure = 0.0

        lo, hi = self.lo, self.hi
        w0, w1, w2, w3 = self.weights
        s0, s1, s2, s3 = seed
        psi_min, psi_max = self.psi_min, self.psi_max
        found = []          # (orientation residual, distance, q tuple)
        branches = []
        for shoulder, t1, rho in (('front', base, rxy), ('back', base + math.pi, -rxy)):
            phi = math.atan2(-pz, rho)
            for elbow, psi in (('open', psi0), ('crossed', -psi0)):
                t2 = phi - math.atan2(L * math.sin(psi), d2 - L * c_psi)
                t5 = t2 - psi
                t1w = _windows(t1, lo[0], hi[0])
                t2w = _windows(t2, lo[1], hi[1])
                t5w = _windows(t5, lo[2], hi[2])
                combos = [(a, b, c) for a in t1w for b in t2w for c in t5w
                          if psi_min - LIMIT_TOL_RAD <= b - c <= psi_max + LIMIT_TOL_RAD]
                if R is None:
                    t4, res = s3, math.nan
                else:
                    t4, res = self._roll(R, t1, t5, s3)
                q_raw = (t1, t2, t5, t4)
                if not combos:
                    status, message = self._why(q_raw, psi, s_psi, t1w, t2w, t5w)
                    branches.append(IkBranch(shoulder, elbow, status, message, q_raw, 0))
                    continue
                t4w = _windows(t4, lo[3], hi[3])
                if not t4w:
                    branches.append(IkBranch(
                        shoulder, elbow, REASON_JOINT_LIMITS,
                        f'joint4 = {t4!r} outside [{lo[3]!r}, {hi[3]!r}] for every 2 pi k',
                        q_raw, 0))
                    continue
                n = 0
                for a, b, c in combos:
                    base_dist = w0 * (a - s0) ** 2 + w1 * (b - s1) ** 2 + w2 * (c - s2) ** 2
                    for d in t4w:
                        found.append((res, base_dist + w3 * (d - s3) ** 2, (a, b, c, d)))
                        n += 1
                branches.append(IkBranch(shoulder, elbow, REASON_OK, '', q_raw, n))
        if not found:
            return self._no_solution(branches, psi0, s_psi)
        if R is not None:
            best_res = min(f[0] for f in found)
            found.sort(key=lambda f: (f[0] > best_res + 1e-9, f[1]))
        else:
            found.sort(key=lambda f: f[1])
        qb = found[0][2]
        pos_err = self._position_error(qb, px, py, pz)
        res0 = found[0][0]
        if orientation_tolerance is not None and R is not None and res0 > orientation_tolerance:
            return IkResult(False, REASON_ORIENTATION,
                            f'orientation: closest reachable orientation is {res0:.6g} rad '
                            f'away (tolerance {orientation_tolerance!r} rad)',
                            tuple(np.array(f[2]) for f in found), tuple(branches),
                            pos_err, res0, measure, tuple(f[0] for f in found))
        return IkResult(True, REASON_OK, '', tuple(np.array(f[2]) for f in found),
                        tuple(branches), pos_err, res0, measure, tuple(f[0] for f in found))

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

    @staticmethod
    def _roll(R, t1, t5, seed_t4):
        """Closest roll t4 and the residual angle (rad) for target rotation R (R_0_4)."""
        c1, s1 = math.cos(t1), math.sin(t1)
        c5, s5 = math.cos(t5), math.sin(t5)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        # rows of (Rz(t1) B(t5))^T
        u0x, u0y, u0z = -c1 * s5, -s1 * s5, -c5
        u1x, u1y = s1, -c1
        u2x, u2y, u2z = -c1 * c5, -s1 * c5, s5
        n00 = u0x * r00 + u0y * r10 + u0z * r20
        n01 = u0x * r01 + u0y * r11 + u0z * r21
        n02 = u0x * r02 + u0y * r12 + u0z * r22
        n10 = u1x * r00 + u1y * r10
        n11 = u1x * r01 + u1y * r11
        n12 = u1x * r02 + u1y * r12
        n20 = u2x * r00 + u2y * r10 + u2z * r20
        n21 = u2x * r01 + u2y * r11 + u2z * r21
        n22 = u2x * r02 + u2y * r12 + u2z * r22
        ys, xs = n10 - n01, n00 + n11
        t4 = math.atan2(ys, xs) if abs(ys) + abs(xs) > 1e-12 else seed_t4
        c4, s4 = math.cos(t4), math.sin(t4)
        # E = Rz(t4)^T N; residual = angle of E
        e01 = c4 * n01 + s4 * n11
        e10 = -s4 * n00 + c4 * n10
        e02 = c4 * n02 + s4 * n12
        e12 = -s4 * n02 + c4 * n12
        tr = c4 * (n00 + n11) + s4 * (n10 - n01) + n22
        sx, sy, sz = n21 - e12, e02 - n20, e10 - e01
        res = math.atan2(0.5 * math.sqrt(sx * sx + sy * sy + sz * sz), 0.5 * (tr - 1.0))
        return t4, res

    def _why(self, q_raw, psi, s_psi, t1w, t2w, t5w):
        lo, hi = self.lo, self.hi
        if s_psi < ELBOW_SINGULAR_TOL:
            return REASON_SINGULAR, (f'parallelogram angle joint2 - joint5 = {psi!r}: the loop '
                                     f'is flat (elbow singularity)')
        if psi < 0.0:
            return REASON_PARALLELOGRAM, (f'parallelogram angle joint2 - joint5 = {psi!r} < 0: '
                                          f'crossed loop')
        if not self.psi_min <= psi <= self.psi_max:
            return REASON_PARALLELOGRAM, (
                f'parallelogram angle joint2 - joint5 = {psi!r} outside '
                f'[{self.psi_min!r}, {self.psi_max!r}]')
        for i, wins in ((0, t1w), (1, t2w), (2, t5w)):
            if not wins:
                return REASON_JOINT_LIMITS, (f'{MOTOR_JOINTS[i]} = {q_raw[i]!r} outside '
                                             f'[{lo[i]!r}, {hi[i]!r}] for every 2 pi k')
        return REASON_JOINT_LIMITS, (f'joint2 = {q_raw[1]!r} and joint5 = {q_raw[2]!r}: no '
                                     f'2 pi shift of both fits their limits with the '
                                     f'parallelogram angle {psi!r}')

    def _no_solution(self, branches, psi0, s_psi):
        statuses = [b.status for b in branches if b.elbow == 'open']
        for reason in (REASON_JOINT_LIMITS, REASON_PARALLELOGRAM, REASON_SINGULAR):
            if reason in statuses:
                msg = next(b.message for b in branches
                           if b.elbow == 'open' and b.status == reason)
                return _fail(reason, msg, branches)
        return _fail(branches[0].status, branches[0].message, branches)

    def _position_error(self, q, px, py, pz):
        t1, t2, t5 = q[0], q[1], q[2]
        rho = self.d2 * math.cos(t2) - self.L * math.cos(t5)
        z = -self.d2 * math.sin(t2) + self.L * math.sin(t5)
        return math.sqrt((rho * math.cos(t1) - px) ** 2 + (rho * math.sin(t1) - py) ** 2
                         + (z - pz) ** 2)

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
        d2, L = self.d2, self.L
        with np.errstate(invalid='ignore', over='ignore'):
            valid = np.isfinite(P).all(axis=1) & np.isfinite(seed).all(axis=1)
            if T.ndim == 3:
                valid &= np.isfinite(T).all(axis=(1, 2))
                valid &= (np.abs(T[:, 3, :] - (0.0, 0.0, 0.0, 1.0)).max(axis=1) == 0.0)
            if R is not None:
                RtR = np.einsum('nki,nkj->nij', R, R)
                e = np.abs(RtR - np.eye(3)).max(axis=(1, 2))
                det = np.linalg.det(R)
                valid &= (e <= ROTATION_TOL) & (np.abs(det - 1.0) <= ROTATION_TOL)
                if self.R_tool is not None:
                    R = R @ self.R_tool.T
            px, py, pz = P[:, 0], P[:, 1], P[:, 2]
            rxy = np.hypot(px, py)
            r = np.hypot(rxy, pz)
            reach = (r <= self.r_max + REACH_TOL_M) & (r >= self.r_min - REACH_TOL_M)
            c_psi = np.clip((d2 * d2 + L * L - r * r) / (2.0 * d2 * L), -1.0, 1.0)
            psi = np.arccos(c_psi)
            s_psi = np.sin(psi)
            psi_ok = (psi >= self.psi_min - LIMIT_TOL_RAD) & (psi <= self.psi_max + LIMIT_TOL_RAD)
            measure = rxy * s_psi / (d2 + L)
            base = np.arctan2(py, px)
            on_axis = rxy <= AXIS_TOL_M
            if on_axis.any():
                for i in np.flatnonzero(on_axis & valid & reach):
                    Ri = None if R is None else tuple(R[i].ravel().tolist())
                    base[i] = self._axis_theta1(Ri, seed[i].tolist(), pz[i], psi[i])
                measure = np.where(on_axis, 0.0, measure)
            elbow = np.arctan2(L * s_psi, d2 - L * c_psi)
            best_q = np.full((N, 4), np.nan)
            best_dist = np.full(N, np.inf)
            best_rkey = np.full(N, np.inf)
            best_res = np.full(N, np.nan)
            for sign in (1.0, -1.0):
                t1 = base if sign > 0 else base + math.pi
                t2 = np.arctan2(-pz, sign * rxy) - elbow
                t5 = t2 - psi
                w1, ok1 = self._window_first(t1, 0)
                w2, ok2 = self._window_first(t2, 1)
                w5, ok5 = self._window_first(t5, 2)
                pw = w2 - w5
                ok = (ok1 & ok2 & ok5 & (pw >= self.psi_min - LIMIT_TOL_RAD)
                      & (pw <= self.psi_max + LIMIT_TOL_RAD))
                if R is None:
                    t4 = seed[:, 3].copy()
                    res = np.full(N, np.nan)
                    rkey = np.zeros(N)
                else:
                    t4, res = self._roll_batch(R, t1, t5, seed[:, 3])
                    rkey = res
                dist = (self.weights[0] * (w1 - seed[:, 0]) ** 2
                        + self.weights[1] * (w2 - seed[:, 1]) ** 2
                        + self.weights[2] * (w5 - seed[:, 2]) ** 2)
                k0 = np.ceil((self.lo[3] - LIMIT_TOL_RAD - t4) / TWO_PI)
                for j in range(self._n_windows(3)):
                    w4 = t4 + (k0 + j) * TWO_PI
                    ok4 = ok & (w4 <= self.hi[3] + LIMIT_TOL_RAD)
                    w4 = np.clip(w4, self.lo[3], self.hi[3])
                    d = dist + self.weights[3] * (w4 - seed[:, 3]) ** 2
                    # lexicographic: smallest orientation residual (to 1e-9 rad), then distance
                    better = ok4 & ((rkey < best_rkey - 1e-9)
                                    | ((rkey <= best_rkey + 1e-9) & (d < best_dist)))
                    best_dist = np.where(better, d, best_dist)
                    best_rkey = np.where(better, np.minimum(rkey, best_rkey), best_rkey)
                    best_q[better] = np.stack([w1, w2, w5, w4], axis=1)[better]
                    best_res = np.where(better, res, best_res)
            success = valid & reach & np.isfinite(best_dist)
            reason = np.full(N, REASON_OK, dtype=object)
            reason[~success] = REASON_JOINT_LIMITS
            reason[~success & ~psi_ok] = REASON_PARALLELOGRAM
            reason[~success & (s_psi < ELBOW_SINGULAR_TOL)] = REASON_SINGULAR
            reason[~reach] = REASON_OUT_OF_REACH
            reason[~valid] = REASON_INVALID_INPUT
            best_q[~success] = np.nan
            c1, s1 = np.cos(best_q[:, 0]), np.sin(best_q[:, 0])
            rho = d2 * np.cos(best_q[:, 1]) - L * np.cos(best_q[:, 2])
            z = -d2 * np.sin(best_q[:, 1]) + L * np.sin(best_q[:, 2])
            pos_err = np.sqrt((rho * c1 - px) ** 2 + (rho * s1 - py) ** 2 + (z - pz) ** 2)
            best_res[~success] = np.nan
            measure = np.where(success, measure, np.nan)
        return BatchIkResult(success, reason, best_q, pos_err, best_res, measure)

    def _n_windows(self, i):
        return int(math.floor((self.hi[i] - self.lo[i]) / TWO_PI)) + 1

    def _window_first(self, a, i):
        """First a + 2 pi k >= lower limit and whether it is <= upper (joints 1, 2, 5 have
        windows narrower than 2 pi, so that is the only candidate)."""
        if self._n_windows(i) != 1:
            raise NotImplementedError(f'{MOTOR_JOINTS[i]}: limit window wider than 2 pi is '
                                      f'not supported by the batch solver')
        lo, hi = self.lo[i], self.hi[i]
        w = a + np.ceil((lo - LIMIT_TOL_RAD - a) / TWO_PI) * TWO_PI
        return np.clip(w, lo, hi), w <= hi + LIMIT_TOL_RAD

    @staticmethod
    def _roll_batch(R, t1, t5, seed_t4):
        c1, s1 = np.cos(t1), np.sin(t1)
        c5, s5 = np.cos(t5), np.sin(t5)
        # U = Rz(t1) B(t5); N = U^T R
        U = np.empty(R.shape)
        U[:, 0, 0], U[:, 0, 1], U[:, 0, 2] = -c1 * s5, s1, -c1 * c5
        U[:, 1, 0], U[:, 1, 1], U[:, 1, 2] = -s1 * s5, -c1, -s1 * c5
        U[:, 2, 0], U[:, 2, 1], U[:, 2, 2] = -c5, 0.0, s5
        Nm = np.einsum('nki,nkj->nij', U, R)
        ys = Nm[:, 1, 0] - Nm[:, 0, 1]
        xs = Nm[:, 0, 0] + Nm[:, 1, 1]
        t4 = np.where(np.abs(ys) + np.abs(xs) > 1e-12, np.arctan2(ys, xs), seed_t4)
        c4, s4 = np.cos(t4), np.sin(t4)
        e01 = c4 * Nm[:, 0, 1] + s4 * Nm[:, 1, 1]
        e10 = -s4 * Nm[:, 0, 0] + c4 * Nm[:, 1, 0]
        e02 = c4 * Nm[:, 0, 2] + s4 * Nm[:, 1, 2]
        e12 = -s4 * Nm[:, 0, 2] + c4 * Nm[:, 1, 2]
        tr = c4 * xs + s4 * ys + Nm[:, 2, 2]
        sx, sy, sz = Nm[:, 2, 1] - e12, e02 - Nm[:, 2, 0], e10 - e01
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
