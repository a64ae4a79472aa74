"""
Geometry of the parallelogram arm: MDH transforms, loop closure, direct geometric model.

Thesis chapter 2.2–2.5. Frames follow Khalil–Kleinfinger (thesis eq. 2.3):
``^{a(j)}T_j = Rot(x, alpha_j) Trans(x, d_j) Rot(z, theta_j) Trans(z, r_j)``.

Motor vector ``q`` is ordered (joint1, joint2, joint5, joint4). The tree vector ``theta`` holds
theta1..theta7 (index 0..6). Loop closure (thesis 2.8, checked in test_geometry.py):
``theta3 = pi/2 - theta2 + theta5``, ``theta6 = theta2 - theta5``,
``theta7 = pi - theta2 + theta5``.
"""

import math
from typing import Dict, Optional, Tuple, Union

import numpy as np
from numpy.typing import ArrayLike

from .description import ANGLE_BOUND_RAD, ConfigError, MAGNITUDE_BOUND, MOTOR_JOINTS, \
    RobotDescription

HALF_PI = 0.5 * math.pi
# type hints: a scalar (float, numpy scalar) for one configuration, an array for a batch
FloatOrArray = Union[float, np.ndarray]
# poses by frame: ints 0..7 and the strings '7c', 'tool' (see Geometry.frames_from_angles)
Frames = Dict[Union[int, str], np.ndarray]
# Load-time checks (Geometry.__init__): configurations spread over every joint's range (none
# special: no zero angle, no aligned bodies), and the tolerance on the loop closure (m, rad).
CHECK_Q = np.array([[0.3, -1.2, -3.0, 0.5], [-2.0, -0.4, -2.2, -3.0],
                    [1.1, -2.7, -4.2, 2.0], [2.9, 0.8, 1.9, -1.0], [-0.7, 2.3, 0.6, 1.3]])
CLOSURE_TOL = 1e-9
# What the closed-form fk (and the analytic ik) assume of the main chain: (alpha, d,
# theta_offset, r) per row, None where the value is free (the lengths d2, d4).
CLOSED_FORM_TABLE = {'joint1': (0.0, 0.0, 0.0, 0.0), 'joint2': (-HALF_PI, 0.0, 0.0, 0.0),
                     'joint3': (0.0, None, 0.0, 0.0), 'joint4': (-HALF_PI, 0.0, 0.0, None)}
MDH_FIELDS = ('alpha', 'd', 'theta_offset', 'r')


def mdh_matrix(alpha: float, d: float, theta: ArrayLike, r: float) -> np.ndarray:
    """Homogeneous transform of one MDH row; `theta` may be an array (batch on leading axes)."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0] = ct
    T[..., 0, 1] = -st
    T[..., 0, 3] = d
    T[..., 1, 0] = ca * st
    T[..., 1, 1] = ca * ct
    T[..., 1, 2] = -sa
    T[..., 1, 3] = -r * sa
    T[..., 2, 0] = sa * st
    T[..., 2, 1] = sa * ct
    T[..., 2, 2] = ca
    T[..., 2, 3] = r * ca
    T[..., 3, 3] = 1.0
    return T


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (URDF / REP-103 fixed-axis roll-pitch-yaw)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def rpy_from_matrix(R: ArrayLike,
                    yaw_if_singular: float = 0.0) -> Tuple[float, float, float]:
    """
    Return (roll, pitch, yaw) with R = Rz(yaw) Ry(pitch) Rx(roll).

    Thesis 2.17: phi = yaw, beta = pitch, psi = roll; columns s, n, a. Thesis 2.19a–2.21:
    yaw = atan2(sy, sx), pitch = atan2(-sz, cos(yaw) sx + sin(yaw) sy),
    roll = atan2(sin(yaw) ax - cos(yaw) ay, -sin(yaw) nx + cos(yaw) ny).
    Singular case sx = sy = 0 (pitch = +-pi/2): only yaw - roll (pitch > 0) or yaw + roll
    (pitch < 0) is defined; yaw is then set to `yaw_if_singular` and roll follows from the same
    formula. The other solution of 2.19b is (roll + pi, pi - pitch, yaw + pi).
    """
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3):
        raise ValueError(f'R: expected shape (3, 3), got {R.shape}')
    sx, sy, sz = R[0, 0], R[1, 0], R[2, 0]
    nx, ny = R[0, 1], R[1, 1]
    ax, ay = R[0, 2], R[1, 2]
    if math.hypot(sx, sy) <= 1e-12:
        yaw = float(yaw_if_singular)
    else:
        yaw = math.atan2(sy, sx)
    cy, sy_ = math.cos(yaw), math.sin(yaw)
    pitch = math.atan2(-sz, cy * sx + sy_ * sy)
    roll = math.atan2(sy_ * ax - cy * ay, -sy_ * nx + cy * ny)
    return roll, pitch, yaw


def rotation_angle(R: ArrayLike) -> FloatOrArray:
    """Angle (rad) of rotation matrices R (..., 3, 3), accurate near 0 and near pi."""
    R = np.asarray(R, dtype=float)
    sin_part = 0.5 * np.linalg.norm(np.stack([R[..., 2, 1] - R[..., 1, 2],
                                              R[..., 0, 2] - R[..., 2, 0],
                                              R[..., 1, 0] - R[..., 0, 1]], axis=-1), axis=-1)
    cos_part = 0.5 * (np.trace(R, axis1=-2, axis2=-1) - 1.0)
    return np.arctan2(sin_part, cos_part)


def polyline_distance(p: ArrayLike, points: ArrayLike) -> np.ndarray:
    """
    Return the distance (m) of each point p (n, 3) to the polyline through points (k, 3).

    The nearest of its k - 1 segments (each point's foot clamped to the segment); one segment
    for k = 2. Used to measure a tool path against programmed lines (demo, benchmarks).
    """
    p = np.atleast_2d(np.asarray(p, dtype=float))
    points = np.asarray(points, dtype=float)
    dist = np.full(p.shape[0], np.inf)
    for a, b in zip(points[:-1], points[1:]):
        d = b - a
        u = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
        dist = np.minimum(dist, np.linalg.norm(p - (a + u[:, None] * d), axis=1))
    return dist


# (bound, unit) of the model's numeric inputs by argument name (description.py derives the
# bounds); check_values and as_motor_array look them up
INPUT_RANGES = {'q': (ANGLE_BOUND_RAD, 'rad'), 'seed': (ANGLE_BOUND_RAD, 'rad'),
                'qd': (MAGNITUDE_BOUND, 'rad/s'), 'qdd': (MAGNITUDE_BOUND, 'rad/s^2'),
                'qddd': (MAGNITUDE_BOUND, 'rad/s^3'), 'tau': (MAGNITUDE_BOUND, 'N.m'),
                'twist': (MAGNITUDE_BOUND, 'm/s or rad/s'),
                'wrench': (MAGNITUDE_BOUND, 'N or N.m')}
_BOUND_OF = {k: v[0] for k, v in INPUT_RANGES.items()}


def as_motor_array(q: ArrayLike, name: str = 'q', bound: Optional[float] = None) -> np.ndarray:
    """
    Return motor-order values as a float array of shape (4,) or (N, 4), range-checked.

    Raises ValueError on a bad shape, or (see :func:`check_values`) on a NaN / inf or a value
    beyond +-bound (default: INPUT_RANGES of `name`, ANGLE_BOUND_RAD for an angle), naming
    the argument, the index, the joint and the value (``q[1] (joint2): non-finite value
    nan``, ``q[3, 0] (joint1): 2e+07 outside [-1e+06, 1e+06] rad`` for a batch).
    """
    q = np.asarray(q, dtype=float)
    if bound is None:
        bound = _BOUND_OF.get(name, ANGLE_BOUND_RAD)
    if q.ndim == 1 and q.shape[0] == 4:
        a, b, c, d = q.tolist()
        # one comparison: False for NaN / inf and whenever some |value| > bound (a sum of
        # squares <= bound^2 bounds each term; a false alarm is settled by check_values)
        if not a * a + b * b + c * c + d * d <= bound * bound:
            check_values(name, q, bound)
        return q
    if q.shape[-1:] != (4,) or q.ndim > 2:
        raise ValueError(f'{name}: expected shape (4,) or (N, 4) in motor order '
                         f'(joint1, joint2, joint5, joint4), got shape {q.shape}')
    if q.size and not np.abs(q).max() <= bound:
        check_values(name, q, bound)
    return q


def check_values(name: str, x: ArrayLike, bound: Optional[float] = None,
                 unit: Optional[str] = None) -> None:
    """
    Raise the ValueError of :func:`bad_value_message` if x has a bad entry.

    The one range check of the model's numeric inputs: NaN, inf or outside [-bound, bound]
    is refused; returns if every entry is within range.
    """
    message = bad_value_message(name, x, bound, unit)
    if message:
        raise ValueError(message)


def bad_value_message(name: str, x: ArrayLike, bound: Optional[float] = None,
                      unit: Optional[str] = None) -> str:
    """
    Return '' if every entry of x is finite and within [-bound, bound], else the reason.

    The reason is for the first bad entry of x (any shape), naming `name`, the index, the
    joint (when the last axis is in motor order) and the value:
    ``q[2] (joint5): 2000000.0 outside [-1e+06, 1e+06] rad``,
    ``qd[0, 1] (joint2): non-finite value nan``. bound and unit default to INPUT_RANGES[name].
    """
    default = INPUT_RANGES.get(name, (ANGLE_BOUND_RAD, ''))
    bound = default[0] if bound is None else bound
    unit = default[1] if unit is None else unit
    x = np.asarray(x, dtype=float)
    with np.errstate(invalid='ignore'):
        bad = np.argwhere(~(np.abs(x) <= bound))
    if not bad.size:
        return ''
    index = tuple(int(i) for i in bad[0])
    value = float(x[index])
    where = f'[{", ".join(map(str, index))}]' if index else ''
    joint = f' ({MOTOR_JOINTS[index[-1]]})' if x.ndim and x.shape[-1] == 4 else ''
    if not math.isfinite(value):
        return f'{name}{where}{joint}: non-finite value {value!r}'
    return (f'{name}{where}{joint}: {value!r} outside [{-bound:g}, {bound:g}]'
            + (f' {unit}' if unit else ''))


def passive_angles(t2: FloatOrArray,
                   t5: FloatOrArray) -> Tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
    """
    Return (theta3, theta6, theta7) from theta2 and theta5.

    Floats or arrays; thesis 2.8a–c, no checks: see Geometry.passive for the checked entry
    point.
    """
    return (HALF_PI - t2 + t5, t2 - t5, math.pi - t2 + t5)


def _wrap(a):
    """Wrap an angle difference into (-pi, pi]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def _mdh_parameters(T):
    """
    Return (alpha, d, theta, r) with mdh_matrix(alpha, d, theta, r) == T (4x4), or None.

    None when T is not of that form (R = Rx(alpha) Rz(theta) has R[0, 2] = 0).
    """
    R, p = T[:3, :3], T[:3, 3]
    if abs(R[0, 2]) > 1e-9:
        return None
    theta = math.atan2(-R[0, 1], R[0, 0])
    alpha = math.atan2(-R[1, 2], R[2, 2])
    r = -p[1] * math.sin(alpha) + p[2] * math.cos(alpha)
    if not np.allclose(mdh_matrix(alpha, p[0], theta, r), T, atol=1e-9, rtol=0.0):
        return None
    return alpha, float(p[0]), theta, r


class Geometry:
    """The fixed geometric model (built once from a description; no per-call state)."""

    def __init__(self, desc: RobotDescription) -> None:
        self.desc = desc
        self.rows = desc.mdh
        self.d2 = desc.row('joint3').d
        self.d3 = desc.row('joint6').d
        self.d4 = desc.row('joint4').r
        self.T_7_3 = mdh_matrix(*desc.loop_T_7_3[:2], desc.loop_T_7_3[2], desc.loop_T_7_3[3])
        self.T_3_7 = np.linalg.inv(self.T_7_3)
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(*desc.tool_rpy)
        T[:3, 3] = desc.tool_xyz
        self.T_4_tool = T
        self.tool_z = desc.tool_xyz[2]
        # Distance from the elbow O3 to the tool point, along the forearm.
        self.L = self.d4 + self.tool_z
        R = self.T_4_tool[:3, :3]
        self._tool_rot = None if np.allclose(R, np.eye(3), atol=0.0, rtol=0.0) else R.copy()
        self._check_loop()
        self._check_closed_form()

    # ----------------------------------------------------------------- load-time checks
    def _check_loop(self):
        """
        Raise ConfigError unless the two chains to frame 7 coincide.

        ConfigError unless frame 7 reached through the crank chain 1-5-6-7 (with the closure
        relations of :meth:`passive`) coincides with frame 7 fixed on body 3 by loop.T_7_3, to
        CLOSURE_TOL, on CHECK_Q. The message names the keys at fault.
        """
        dp, dr = self.closure_residual(CHECK_Q)
        if max(dp.max(), dr.max()) <= CLOSURE_TOL:
            return
        k = int(np.argmax(dp + dr))
        where = (f'closure residual {dp[k]:.3g} m / {dr[k]:.3g} rad at q = '
                 f'{CHECK_Q[k].tolist()!r}')
        f = self.frames(CHECK_Q)
        X = np.linalg.inv(f[7]) @ f[3]       # the 7T3 the tree gives at each configuration
        tol = CLOSURE_TOL
        desc, rows = self.desc, self.desc.row
        if np.abs(X - X[0]).max() <= tol:
            # the tree is a parallelogram; the constant loop.T_7_3 does not match it
            implied = _mdh_parameters(X[0])
            if implied is None:
                raise ConfigError(f'loop.T_7_3: does not close the loop ({where}), and the '
                                  f'tree rows need a 7T3 no single MDH row gives')
            faults = []
            for name, given, want in zip(('alpha', 'd', 'theta', 'r'), desc.loop_T_7_3,
                                         implied):
                angle = name in ('alpha', 'theta')
                if abs(_wrap(given - want) if angle else given - want) > tol:
                    note = ''
                    if name == 'd' and abs(want - rows('joint6').d) <= tol:
                        note = (', the crank mdh.joint6.d: the rear span of body 3 must equal '
                                'the crank')
                    faults.append(f'loop.T_7_3.{name} = {given!r} (the tree rows imply '
                                  f'{want:.12g}{note})')
            raise ConfigError(f'loop.T_7_3 does not close the parallelogram ({where}): '
                              + '; '.join(faults))
        j2, j3, j5, j6, j7 = (rows(f'joint{i}') for i in (2, 3, 5, 6, 7))
        faults = []
        for j in (j3, j6, j7):
            if abs(_wrap(j.alpha)) > tol:
                faults.append(f'mdh.{j.joint}.alpha = {j.alpha!r} (must be 0: the axes of the '
                              f'loop are parallel to the shoulder axis)')
        for name in MDH_FIELDS:
            a, b = getattr(j5, name), getattr(j2, name)
            if abs(_wrap(a - b) if name in ('alpha', 'theta_offset') else a - b) > tol:
                faults.append(f'mdh.joint2.{name} = {b!r} and mdh.joint5.{name} = {a!r} '
                              f'differ (the upper arm and the crank turn about one shoulder '
                              f'axis)')
        if abs(j7.d - j3.d) > tol:
            faults.append(f'mdh.joint7.d = {j7.d!r} differs from mdh.joint3.d = {j3.d!r} (the '
                          f'coupler must be as long as the upper arm)')
        if abs(_wrap(j6.theta_offset)) > tol:
            faults.append(f'mdh.joint6.theta_offset = {j6.theta_offset!r} (must be 0: theta6 = '
                          f'theta2 - theta5 keeps the coupler parallel to the upper arm)')
        if not faults:
            faults.append('check alpha, d, theta_offset and r of mdh.joint2, joint3, joint5, '
                          'joint6 and joint7')
        raise ConfigError('mdh: the rows of the loop do not form the parallelogram of the '
                          'closure relations theta3 = pi/2 - theta2 + theta5, theta6 = theta2 - '
                          f'theta5, theta7 = pi - theta2 + theta5 ({where}): '
                          + '; '.join(faults))

    def _check_closed_form(self):
        """
        Raise ConfigError unless the closed-form fk matches the generic MDH chain product.

        ConfigError unless the closed-form fk (which the analytic ik inverts) matches the
        generic MDH chain product; the message names the rows that differ from
        CLOSED_FORM_TABLE. After it the closed form is the only fk path.
        """
        if self._closed_form_matches():
            return
        err = np.abs(self._fk_batch(CHECK_Q) - self.fk_generic(CHECK_Q)).max()
        faults = []
        for joint, expected in CLOSED_FORM_TABLE.items():
            row = self.desc.row(joint)
            for name, want in zip(MDH_FIELDS, expected):
                value = getattr(row, name)
                if want is None:
                    continue
                diff = _wrap(value - want) if name in ('alpha', 'theta_offset') else value - want
                if abs(diff) > 1e-12:
                    faults.append(f'mdh.{joint}.{name} = {value!r} (the closed form needs '
                                  f'{want!r})')
        if not faults:
            faults.append('check alpha, d, theta_offset and r of mdh.joint1..joint4')
        raise ConfigError(f'mdh: the closed-form geometric model (fk, analytic ik) does not '
                          f'support this table: it differs from the MDH chain product by '
                          f'{err:.3g} on the check configurations: ' + '; '.join(faults))

    # ----------------------------------------------------------------- loop closure
    @staticmethod
    def passive(q: ArrayLike) -> Tuple[FloatOrArray, FloatOrArray, FloatOrArray]:
        """(theta3, theta6, theta7) from motor angles (thesis 2.8a–c)."""
        q = as_motor_array(q)
        return passive_angles(q[..., 1], q[..., 2])

    def joint_angles(self, q: ArrayLike) -> np.ndarray:
        """theta1..theta7 (shape (..., 7)) from motor angles (..., 4)."""
        q = as_motor_array(q)
        t3, t6, t7 = self.passive(q)
        return np.stack([q[..., 0], q[..., 1], t3, q[..., 3], q[..., 2], t6, t7], axis=-1)

    def closure_map(self) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return (theta0 (7,), G (7, 4)) with joint_angles(q) == theta0 + G @ q.

        The parallelogram's loop closure is affine in the motor angles, so G = d theta / d q
        is constant: the dynamics projects with it (Gᵀ) and a node maps motor angles and
        velocities to all seven joints with one small product. Read off joint_angles and
        checked on random configurations (ValueError if the closure were not affine).
        """
        theta0 = self.joint_angles(np.zeros(4))
        G = np.stack([self.joint_angles(e) - theta0 for e in np.eye(4)], axis=1)
        q = np.random.default_rng(0).uniform(-4.0, 4.0, size=(8, 4))
        if not np.allclose(self.joint_angles(q), theta0 + q @ G.T, atol=1e-12, rtol=0.0):
            raise ValueError('closure_map: the loop closure is not affine in q')
        return theta0, G

    # ----------------------------------------------------------------- frames
    def frames_from_angles(self, theta: ArrayLike) -> Frames:
        """
        Return the poses in the base frame of frames 1..7 of the tree, '7c' and 'tool'.

        Poses in the base frame of frames 1..7 of the tree, and of:
        ``'7c'`` frame 7 reached through the main chain (body 3 and the constant 3T7),
        ``'tool'`` the tool frame. Keys are ints 0..7 and those strings; each (..., 4, 4).
        """
        theta = np.asarray(theta, dtype=float)
        frames = {0: np.broadcast_to(np.eye(4), theta.shape[:-1] + (4, 4))}
        for row in self.rows:
            local = mdh_matrix(row.alpha, row.d, theta[..., row.index - 1] + row.theta_offset,
                               row.r)
            frames[row.index] = frames[row.antecedent] @ local
        frames['7c'] = frames[3] @ self.T_3_7
        frames['tool'] = frames[4] @ self.T_4_tool
        return frames

    def frames(self, q: ArrayLike) -> Frames:
        return self.frames_from_angles(self.joint_angles(q))

    def closure_residual(self, q: ArrayLike) -> Tuple[FloatOrArray, FloatOrArray]:
        """
        Return the position (m) and orientation (rad) mismatch of the two chains at frame 7.

        Position (m) and orientation (rad) mismatch between frame 7 reached through the
        secondary chain 1-5-6-7 and through the main chain 1-2-3 (+ constant 3T7).
        """
        f = self.frames(q)
        a, b = f[7], f['7c']
        dp = np.linalg.norm(a[..., :3, 3] - b[..., :3, 3], axis=-1)
        R = np.swapaxes(a[..., :3, :3], -1, -2) @ b[..., :3, :3]
        return dp, rotation_angle(R)

    # ----------------------------------------------------------------- direct model
    def fk_generic(self, q: ArrayLike) -> np.ndarray:
        return self.frames(q)['tool']

    def fk(self, q: ArrayLike) -> np.ndarray:
        """Tool pose in the base frame, (4, 4) or (N, 4, 4)."""
        q = as_motor_array(q)
        if q.ndim == 1:
            return self._fk_scalar(*q.tolist())
        return self._fk_batch(q)

    def _fk_scalar(self, t1, t2, t5, t4):
        c1, s1 = math.cos(t1), math.sin(t1)
        c2, s2 = math.cos(t2), math.sin(t2)
        c5, s5 = math.cos(t5), math.sin(t5)
        c4, s4 = math.cos(t4), math.sin(t4)
        # R_1_4 (see _closed_form_matches for the derivation check)
        a00, a01, a02 = -s5 * c4, s5 * s4, -c5
        a10, a11 = -s4, -c4
        rho = self.d2 * c2 - self.L * c5
        z = -self.d2 * s2 + self.L * s5
        T = np.array([
            [c1 * a00 - s1 * a10, c1 * a01 - s1 * a11, c1 * a02, c1 * rho],
            [s1 * a00 + c1 * a10, s1 * a01 + c1 * a11, s1 * a02, s1 * rho],
            [-c5 * c4, c5 * s4, s5, z],
            [0.0, 0.0, 0.0, 1.0]])
        if self._tool_rot is not None:
            T[:3, :3] = T[:3, :3] @ self._tool_rot
        return T

    def _fk_batch(self, q):
        c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        c5, s5 = np.cos(q[:, 2]), np.sin(q[:, 2])
        c4, s4 = np.cos(q[:, 3]), np.sin(q[:, 3])
        a00, a01, a02 = -s5 * c4, s5 * s4, -c5
        rho = self.d2 * c2 - self.L * c5
        T = np.empty((q.shape[0], 4, 4))
        T[:, 0, 0] = c1 * a00 + s1 * s4
        T[:, 0, 1] = c1 * a01 + s1 * c4
        T[:, 0, 2] = c1 * a02
        T[:, 0, 3] = c1 * rho
        T[:, 1, 0] = s1 * a00 - c1 * s4
        T[:, 1, 1] = s1 * a01 - c1 * c4
        T[:, 1, 2] = s1 * a02
        T[:, 1, 3] = s1 * rho
        T[:, 2, 0] = -c5 * c4
        T[:, 2, 1] = c5 * s4
        T[:, 2, 2] = s5
        T[:, 2, 3] = -self.d2 * s2 + self.L * s5
        T[:, 3, :3] = 0.0
        T[:, 3, 3] = 1.0
        if self._tool_rot is not None:
            T[:, :3, :3] = T[:, :3, :3] @ self._tool_rot
        return T

    def _closed_form_matches(self):
        """
        Return whether the closed-form fk agrees with the generic chain product.

        The closed-form fk assumes this arm's table structure: does it agree with the generic
        chain product on a few configurations?
        """
        rng = np.random.default_rng(0)
        q = rng.uniform(-math.pi, math.pi, size=(8, 4))
        ok = np.allclose(self._fk_batch(q), self.fk_generic(q), atol=1e-12, rtol=0.0)
        ok = ok and np.allclose(self._fk_scalar(*q[0]), self.fk_generic(q[0]), atol=1e-12,
                                rtol=0.0)
        return bool(ok)
