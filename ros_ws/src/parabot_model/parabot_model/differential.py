"""
Differential kinematics: analytic Jacobian, inverse kinematic model, singularities.

Thesis 2.41–2.64 and Annex B, re-derived (checked against finite differences of fk in
test_differential.py). Motor coordinates q = (theta1, theta2, theta5, theta4). With
p = Rz(t1) (rho, 0, z), rho = d2 c2 - L c5, z = -d2 s2 + L s5 (L = d4 + tool_z) and
R_0_4 = Rz(t1) B(t5) Rz(t4), the twist of the tool point in the base frame is J qd with columns

    joint1: v = z0 x p = (-s1 rho, c1 rho, 0),          w = z0 = (0, 0, 1)
    joint2: v = Rz(t1) (-d2 s2, 0, -d2 c2),             w = 0   (the parallelogram keeps the
                                                                 forearm's orientation)
    joint5: v = Rz(t1) (L s5, 0, L c5),                 w = y1 = (-s1, c1, 0)   (= z5)
    joint4: v = 0 (tool point on the roll axis),        w = z4 = Rz(t1) (-c5, 0, s5)

Singularities (thesis 2.64 corrected, see docs/seed-errata.md): the 3x3 position block has
``det J_p = d2 L rho sin(psi)``, psi = t2 - t5, so position control is lost on
 * the shoulder singularity rho = 0 (tool point on the base axis z0), and
 * the elbow singularity sin(psi) = 0 (upper arm and forearm aligned = flat parallelogram,
   thesis cos(theta3) = 0), excluded by the parallelogram range.
The full 6x4 J has rank 4 except when rho = 0 and cos(t5) = 0 together (roll axis z4 on z0);
``det(J J^T)`` of a 6x4 matrix is identically 0.
"""

import math
from typing import Dict, Optional, Union

import numpy as np
from numpy.typing import ArrayLike

from .description import MAGNITUDE_BOUND
from .geometry import as_motor_array, check_values, FloatOrArray, Geometry

FRAMES = ('base', 'frame2')
# damping='auto' of ik_velocity (variable damping, Maciejewski & Klein / Chiaverini): with
# sigma the smallest singular value of the Jacobian rows in use,
#   lambda = AUTO_DAMPING_MAX * sqrt(1 - (sigma / AUTO_DAMPING_SIGMA)^2) if sigma < SIGMA else 0,
# so the pseudo-inverse is used unchanged away from singularities and lambda grows smoothly to
# AUTO_DAMPING_MAX on one; each singular direction then needs at most |twist| / (2 lambda).
# Units of J: m/rad (linear rows), 1 (angular rows). Over the joint limits sigma of the full
# 6x4 J stays >= 0.24 (never damped); the 3x4 position rows have sigma = |rho| near the base
# axis (shoulder singularity), damped below 0.04 m, i.e. a tenth of d2.
AUTO_DAMPING_SIGMA = 0.04
AUTO_DAMPING_MAX = 0.04


def _trig(q):
    return (np.cos(q[..., 0]), np.sin(q[..., 0]), np.cos(q[..., 1]), np.sin(q[..., 1]),
            np.cos(q[..., 2]), np.sin(q[..., 2]))


def jacobian(geometry: Geometry, q: ArrayLike, frame: str = 'base') -> np.ndarray:
    """
    Return the 6x4 Jacobian [v; w] of the tool point, motor coordinates, projected on `frame`.

    `frame`: 'base' = base_link, 'frame2' = frame 2 of the upper arm (thesis 2.57–2.59).
    q (4,) -> (6, 4); q (N, 4) -> (N, 6, 4).
    """
    if frame not in FRAMES:
        raise ValueError(f'frame: expected one of {FRAMES}, got {frame!r}')
    q = as_motor_array(q)
    d2, L = geometry.d2, geometry.L
    if q.ndim == 1:
        t1, t2, t5, _ = q.tolist()
        c1, s1 = math.cos(t1), math.sin(t1)
        c2, s2 = math.cos(t2), math.sin(t2)
        c5, s5 = math.cos(t5), math.sin(t5)
        rho = d2 * c2 - L * c5
        J = np.array([
            [-s1 * rho, -c1 * d2 * s2, c1 * L * s5, 0.0],
            [c1 * rho, -s1 * d2 * s2, s1 * L * s5, 0.0],
            [0.0, -d2 * c2, L * c5, 0.0],
            [0.0, 0.0, -s1, -c1 * c5],
            [0.0, 0.0, c1, -s1 * c5],
            [1.0, 0.0, 0.0, s5]])
        if frame == 'frame2':
            R = rotation_0_2(t1, t2).T
            J[:3] = R @ J[:3]
            J[3:] = R @ J[3:]
        return J
    c1, s1, c2, s2, c5, s5 = _trig(q)
    rho = d2 * c2 - L * c5
    J = np.zeros((q.shape[0], 6, 4))
    J[:, 0, 0] = -s1 * rho
    J[:, 1, 0] = c1 * rho
    J[:, 5, 0] = 1.0
    J[:, 0, 1] = -c1 * d2 * s2
    J[:, 1, 1] = -s1 * d2 * s2
    J[:, 2, 1] = -d2 * c2
    J[:, 0, 2] = c1 * L * s5
    J[:, 1, 2] = s1 * L * s5
    J[:, 2, 2] = L * c5
    J[:, 3, 2] = -s1
    J[:, 4, 2] = c1
    J[:, 3, 3] = -c1 * c5
    J[:, 4, 3] = -s1 * c5
    J[:, 5, 3] = s5
    if frame == 'frame2':
        Rt = np.swapaxes(rotation_0_2(q[:, 0], q[:, 1]), -1, -2)
        J[:, :3] = Rt @ J[:, :3]
        J[:, 3:] = Rt @ J[:, 3:]
    return J


def rotation_0_2(t1: FloatOrArray, t2: FloatOrArray) -> np.ndarray:
    """Return R_0_2 = Rz(t1) Rx(-pi/2) Rz(t2) (scalar floats -> (3, 3); arrays -> (N, 3, 3))."""
    if np.ndim(t1) == 0:
        c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
        return np.array([[c1 * c2, -c1 * s2, -s1],
                         [s1 * c2, -s1 * s2, c1],
                         [-s2, -c2, 0.0]])
    c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
    R = np.empty(np.shape(t1) + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = c1 * c2, -c1 * s2, -s1
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = s1 * c2, -s1 * s2, c1
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = -s2, -c2, 0.0
    return R


def position_jacobian_det(geometry: Geometry, q: ArrayLike) -> FloatOrArray:
    """Return det of the 3x3 position block (columns joint1, joint2, joint5): d2 L rho sin(psi)."""
    q = as_motor_array(q)
    t2, t5 = q[..., 1], q[..., 2]
    rho = geometry.d2 * np.cos(t2) - geometry.L * np.cos(t5)
    return geometry.d2 * geometry.L * rho * np.sin(t2 - t5)


def singularity_measure(geometry: Geometry, q: ArrayLike) -> FloatOrArray:
    """
    Distance to singularity in [0, 1): |det J_p| / (d2 L (d2 + L)) = |rho sin psi| / reach.

    0 on the shoulder (rho = 0) and elbow (sin psi = 0) singularities. Float or (N,) array.
    """
    m = np.abs(position_jacobian_det(geometry, q)) / (
        geometry.d2 * geometry.L * (geometry.d2 + geometry.L))
    return float(m) if np.ndim(m) == 0 else m


def singularity_conditions(geometry: Geometry, q: ArrayLike) -> Dict[str, FloatOrArray]:
    """
    Return the quantities whose zeros are the singularities, for motor angles q (4,).

    ``shoulder_rho_m`` (tool point distance to z0, signed), ``elbow_sin_psi`` (flat loop),
    ``wrist_cos_theta5`` (roll axis z4 vertical, parallel to z0).
    """
    q = as_motor_array(q)
    t2, t5 = q[..., 1], q[..., 2]
    return {'shoulder_rho_m': geometry.d2 * np.cos(t2) - geometry.L * np.cos(t5),
            'elbow_sin_psi': np.sin(t2 - t5),
            'wrist_cos_theta5': np.cos(t5)}


def manipulability(geometry: Geometry, q: ArrayLike) -> FloatOrArray:
    """Yoshikawa manipulability sqrt(det(J^T J)) of the full 6x4 Jacobian (mixed units)."""
    J = jacobian(geometry, q)
    return np.sqrt(np.maximum(np.linalg.det(np.swapaxes(J, -1, -2) @ J), 0.0))


def ik_velocity(geometry: Geometry, q: ArrayLike, twist: ArrayLike,
                damping: Optional[Union[float, str]] = None, frame: str = 'base') -> np.ndarray:
    """
    Return the motor velocities qd (4,) for a tool twist or a linear velocity.

    The tool twist is [v (m/s); w (rad/s)] (6,), the linear velocity v (3,) (position only),
    expressed in `frame`.

    damping None: Moore–Penrose pseudo-inverse (thesis 2.62, Annex B), the least-squares qd of
    minimum norm. damping = lambda > 0: damped least squares
    qd = (J^T J + lambda^2 I)^-1 J^T twist, bounded near singularities. damping 'auto': the
    pseudo-inverse while the smallest singular value sigma of J is >= AUTO_DAMPING_SIGMA, else
    damped least squares with lambda = auto_damping(sigma) (see AUTO_DAMPING_SIGMA).
    A 4-DOF arm cannot follow a general 6-D twist: the result is the least-squares fit (m/s and
    rad/s weighted equally).
    """
    q = as_motor_array(q)
    if q.ndim != 1:
        raise ValueError(f'q: expected shape (4,), got {q.shape}')
    twist = np.asarray(twist, dtype=float)
    if twist.shape not in ((6,), (3,)):
        raise ValueError(f'twist: expected shape (6,) [v; w] or (3,) [v], got {twist.shape}')
    check_values('twist', twist)            # (q was checked by as_motor_array)
    J = jacobian(geometry, q, frame)
    if twist.shape == (3,):
        J = J[:3]
    if damping is None:
        return np.linalg.pinv(J) @ twist
    if isinstance(damping, str):
        if damping != 'auto':
            raise ValueError(f"damping: expected a number > 0, None or 'auto', got {damping!r}")
        U, S, Vt = np.linalg.svd(J, full_matrices=False)
        lam = auto_damping(float(S[-1]))
        # sum_i sigma_i / (sigma_i^2 + lambda^2) (u_i . twist) v_i; lambda = 0 only when every
        # sigma_i >= AUTO_DAMPING_SIGMA > 0: the pseudo-inverse
        return Vt.T @ (S / (S * S + lam * lam) * (U.T @ twist))
    if isinstance(damping, bool) or not isinstance(damping, (int, float, np.floating)) \
            or not damping > 0.0 or not math.isfinite(damping):
        raise ValueError(f"damping: expected a number > 0, None or 'auto', got {damping!r}")
    damping = float(damping)
    if damping > MAGNITUDE_BOUND:           # lambda^2 would swamp J^T J (inf beyond 1e154)
        raise ValueError(f'damping: {damping!r} outside (0, {MAGNITUDE_BOUND:g}]')
    return np.linalg.solve(J.T @ J + damping * damping * np.eye(4), J.T @ twist)


def auto_damping(sigma: float) -> float:
    """
    Return lambda of damping='auto' for the smallest singular value sigma.

    See AUTO_DAMPING_SIGMA: 0 for sigma >= AUTO_DAMPING_SIGMA, rising smoothly to
    AUTO_DAMPING_MAX at sigma = 0.
    """
    if sigma >= AUTO_DAMPING_SIGMA:
        return 0.0
    x = sigma / AUTO_DAMPING_SIGMA
    return AUTO_DAMPING_MAX * math.sqrt(1.0 - x * x)
