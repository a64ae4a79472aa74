"""
Inverse and direct dynamics of the parallelogram arm (thesis chapter 3).

Reference implementation (numpy, batched over leading axis N):

1. Newton–Euler on the tree cut at joint 7 (chains 1-2-3-4 and 1-5-6), each body's quantities
   projected in its own frame (Luh et al., thesis 3.5–3.21):

   forward,  j = 1..6 with antecedent i = a(j), ``A = iR_j``, ``P = iP_j``::

       w_j   = A^T w_i + qd_j z                                  (3.5–3.6)
       wd_j  = A^T wd_i + qdd_j z + (A^T w_i) x qd_j z           (3.9)
       Vd_j  = A^T (Vd_i + wd_i x P + w_i x (w_i x P))           (3.11),   Vd_0 = -g
       F_j   = M_j Vd_j + wd_j x MS_j + w_j x (w_j x MS_j)       (3.13)
       N_j   = J_j wd_j + w_j x (J_j w_j) + MS_j x Vd_j          (3.14)

   backward, children k of j, external wrench (fe_j, me_j) *exerted by body j* on its
   environment (thesis convention)::

       f_j = F_j + sum_k A_k f_k + fe_j                          (3.17–3.18)
       m_j = N_j + sum_k (A_k m_k + P_k x A_k f_k) + me_j        (3.19)
       tau_tree_j = m_j . z_j                                    (3.21)

2. Projection on the motors ``tau_m = G^T tau_tree`` with ``G = d theta / d q`` (thesis 3.99b);
   the closure (geometry.py) is linear in q, so G is a constant 7x4 matrix: it is read off the
   geometry and its constancy checked at construction.
3. Rotor inertia ``Ia qdd`` and friction ``Fs sign(qd) + Fv qd`` at the motor joints (3.20).

Fast path: ``_dynamics_generated.py`` (written by ``codegen_dynamics.py`` from the same
recursion in sympy) gives tau = A(q) qdd + c(q, qd) + g(q) [+ J^T w] in closed form, in a
``math`` flavour for single states and a numpy flavour for batches. It is bound at
construction only if the description fits the generated zero pattern and it agrees with the
numeric recursion; otherwise ``fast_path_reason`` says why, the reference is used, and the
reason ends with the command that regenerates the closed form for this description
(``regenerate_command``: ``python -m parabot_model.codegen_dynamics <config.yaml>``).

The external wrench of the public API is the wrench the *tool exerts on the environment*
(thesis 3.1), ``[fx, fy, fz, mx, my, mz]`` in the base frame, moment about the tool point.

Joint reactions (for the sizing): the tree is closed again by the force of body 6 on body 3 at
O7, restricted to the loop plane (2 unknowns, x7/y7; the out-of-plane part of a planar
four-bar with five revolute joints is statically indeterminate and is assumed to be carried by
the tree). It is the force that makes the passive joint torques (3 and 6) vanish, i.e. the
Lagrange multipliers of thesis 3.95.
"""

from dataclasses import dataclass
import math
from pathlib import Path
import shlex
from types import ModuleType
from typing import Dict, Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .description import ANGLE_BOUND_RAD, ConfigError, MAGNITUDE_BOUND, MOTOR_JOINTS, \
    RobotDescription
from .geometry import as_motor_array, check_values, FloatOrArray, Geometry, mdh_matrix
from .inertia import BODIES, InertialModel

TREE_JOINTS = (1, 2, 3, 4, 5, 6)        # joint j moves body j; joint 7 is the cut
MOTOR_INDEX = tuple(int(j[len('joint'):]) for j in MOTOR_JOINTS)   # (1, 2, 5, 4)
MOTOR_NAMES = tuple(j[len('joint'):] for j in MOTOR_JOINTS)        # '1', '2', '5', '4'
STD_NAMES = ('M', 'MX', 'MY', 'MZ', 'XX', 'XY', 'XZ', 'YY', 'YZ', 'ZZ')
BATCH_CHUNK = 4096      # rows per chunk of the generated batch code (keeps arrays in cache)
_NDARRAY = np.ndarray
_SHAPE4 = (4,)
_array = np.array
GENERATED_PATH = Path(__file__).with_name('_dynamics_generated.py')


# ---------------------------------------------------------------------------- generated code
def parameter_values(desc: RobotDescription, model: InertialModel) -> Dict[str, float]:
    """All numeric parameters of the generated code (_dynamics_generated.py), by name."""
    p = {}
    for j in BODIES:
        b = model.bodies[j]
        J, ms = b.inertia_kg_m2, b.first_moment_kg_m
        vals = (b.mass_kg, ms[0], ms[1], ms[2], J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2],
                J[2, 2])
        for name, v in zip(STD_NAMES, vals):
            p[f'{name}{j}'] = float(v)
    for joint, n in zip(MOTOR_JOINTS, MOTOR_NAMES):
        d = model.drives[joint]
        p[f'Ia{n}'] = d.reflected_inertia_kg_m2
        p[f'Fs{n}'] = d.coulomb_friction_nm
        p[f'Fv{n}'] = d.viscous_friction_nm_s_rad
    for axis, v in zip('xyz', desc.gravity):
        p[f'g{axis}'] = float(v)
    for row in desc.mdh:
        p[f'd_{row.index}'] = row.d
        p[f'r_{row.index}'] = row.r
    for axis, v in zip('xyz', desc.tool_xyz):
        p[f'tool_{axis}'] = float(v)
    return p


def structure_key(desc: RobotDescription) -> Tuple[tuple, tuple, tuple]:
    """
    Return what the generated code hard-codes besides the zero pattern.

    That is: the MDH alphas, theta offsets and tree, the closure (G and its constant).
    """
    geo = Geometry(desc)
    zero = geo.joint_angles(np.zeros(4))
    G = np.stack([geo.joint_angles(np.eye(4)[i]) - zero for i in range(4)], axis=1)
    rows = tuple((r.index, r.antecedent, round(r.alpha, 12), round(r.theta_offset, 12))
                 for r in desc.mdh)
    return (rows, tuple(tuple(float(x) for x in row) for row in np.round(G, 12)),
            tuple(float(x) for x in np.round(zero, 12)))


def pattern_matches(desc: RobotDescription, model: InertialModel, module: ModuleType) -> str:
    """'' if the generated module applies to this description, else the reason."""
    values = parameter_values(desc, model)
    nonzero = [n for n in module.ZERO_PARAMETERS if values.get(n, 0.0) != 0.0]
    if nonzero:
        return ('generated dynamics assume these parameters are 0: ' + ', '.join(
            f'{n} = {values[n]!r}' for n in nonzero))
    if structure_key(desc) != module.STRUCTURE:
        return 'generated dynamics were made for another MDH table or loop closure'
    return ''


def _solve_spd4(A, b):
    """
    Solve A x = b for a symmetric positive definite 4x4 A (16 floats, row-major).

    By an unrolled Cholesky factorisation on floats (no numpy small-array overhead).
    """
    a00, a01, a02, a03 = A[0], A[1], A[2], A[3]
    a11, a12, a13 = A[5], A[6], A[7]
    a22, a23, a33 = A[10], A[11], A[15]
    if a00 <= 0.0:
        raise ValueError(f'mass matrix not positive definite (A[0][0] = {a00!r})')
    l00 = math.sqrt(a00)
    l10, l20, l30 = a01 / l00, a02 / l00, a03 / l00
    d = a11 - l10 * l10
    if d <= 0.0:
        raise ValueError('mass matrix not positive definite (pivot 1)')
    l11 = math.sqrt(d)
    l21 = (a12 - l20 * l10) / l11
    l31 = (a13 - l30 * l10) / l11
    d = a22 - l20 * l20 - l21 * l21
    if d <= 0.0:
        raise ValueError('mass matrix not positive definite (pivot 2)')
    l22 = math.sqrt(d)
    l32 = (a23 - l30 * l20 - l31 * l21) / l22
    d = a33 - l30 * l30 - l31 * l31 - l32 * l32
    if d <= 0.0:
        raise ValueError('mass matrix not positive definite (pivot 3)')
    l33 = math.sqrt(d)
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    y3 = (b[3] - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    x0 = (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00
    return (x0, x1, x2, x3)


# the hot paths test a whole state with one comparison: the sum of the squares of q, qd and
# qdd (or tau) <= this bounds each |value| by the smaller bound (and fails for NaN / inf); on
# failure geometry.check_values names the entry, or finds none (a false alarm)
_STATE_BOUND_SQ = min(ANGLE_BOUND_RAD, MAGNITUDE_BOUND) ** 2


def _cross(a, b):
    """Row-wise cross product of (N, 3) arrays (faster than np.cross for small N)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=-1)


def _mv(R, v):
    """R (N,3,3) @ v (N,3)."""
    return np.einsum('nij,nj->ni', R, v)


def _mtv(R, v):
    """R^T (N,3,3) @ v (N,3)."""
    return np.einsum('nji,nj->ni', R, v)


def check_wrench(wrench: ArrayLike) -> np.ndarray:
    """
    Return the wrench as a float array (6,) or (N, 6).

    ValueError on a bad shape, a NaN / inf or a value beyond MAGNITUDE_BOUND
    (geometry.check_values).
    """
    w = np.asarray(wrench, dtype=float)
    if w.shape[-1:] != (6,) or w.ndim > 2:
        raise ValueError(f'wrench: expected shape (6,) or (N, 6) [fx, fy, fz, mx, my, mz], '
                         f'got shape {w.shape}')
    if w.size and not np.abs(w).max() <= MAGNITUDE_BOUND:
        check_values('wrench', w)
    return w


def as_wrench_array(wrench: Optional[ArrayLike], n: int) -> Optional[np.ndarray]:
    if wrench is None:
        return None
    return np.broadcast_to(check_wrench(wrench).reshape(-1, 6), (n, 6))


@dataclass(frozen=True)
class JointReactions:
    """
    Joint reactions: per joint, the force and moment ON body j BY its antecedent.

    Per joint j (keys 1..7): force and moment exerted ON body j BY its antecedent (for
    joint 7: by body 6 on body 3), at O_j, in frame j (frame 7 for joint 7). Shapes (N, 3) or
    (3,). ``tree_torque`` (N, 7) is m_j . z_j, ~0 at the passive joints 3, 6, 7 by construction.
    """

    force: Dict[int, np.ndarray]
    moment: Dict[int, np.ndarray]
    tree_torque: np.ndarray


class Dynamics:
    """Fixed dynamic model: geometry + standard parameters + drives (no per-call state)."""

    def __init__(self, desc: RobotDescription, geometry: Geometry, model: InertialModel) -> None:
        self.desc = desc
        self.geometry = geometry
        self.model = model
        self.gravity = np.array(desc.gravity, dtype=float)
        self.rows = {row.index: row for row in desc.mdh}
        self.children = {j: [k for k in TREE_JOINTS if self.rows[k].antecedent == j]
                         for j in (0,) + TREE_JOINTS}
        self.mass = {j: model.bodies[j].mass_kg for j in BODIES}
        self.ms = {j: np.asarray(model.bodies[j].first_moment_kg_m, dtype=float)
                   for j in BODIES}
        self.J = {j: np.asarray(model.bodies[j].inertia_kg_m2, dtype=float) for j in BODIES}
        self.Ia = model.reflected_inertia
        self.Fs = model.drive_vector('coulomb_friction_nm')
        self.Fv = model.drive_vector('viscous_friction_nm_s_rad')
        self.peak_torque = model.drive_vector('peak_torque_nm')
        self.G = geometry.closure_map()[1]      # d theta / d q (7, 4), constant
        self.T_4_tool = geometry.T_4_tool
        self._check_mass_matrix_regular()
        self.fast_path_reason = self._setup_fast()

    def _check_mass_matrix_regular(self, n_poses=16):
        """
        A(q) must be positive definite (forward dynamics solves with it).

        The bodies alone give only A >= 0: e.g. the payload is a point mass on the roll axis, so
        joint 4 moves no inertia but its rotor's (A44 = Ia4). Checked at fixed poses within the
        limits; a singular A names the drives with zero rotor inertia along its null direction.
        """
        lim = [self.desc.limits[j] for j in MOTOR_JOINTS]
        lo = np.array([x.lower for x in lim])
        hi = np.array([x.upper for x in lim])
        q = np.vstack([0.5 * (lo + hi), np.random.default_rng(3).uniform(lo, hi, (n_poses, 4))])
        A = self.mass_matrix_reference(q)
        lam, vec = np.linalg.eigh(A)
        bad = lam[:, 0] <= 1e-12 * lam[:, -1]
        if not bad.any():
            return
        i = int(np.argmax(bad))
        v = vec[i, :, 0]
        zero = [k for k in range(4) if self.Ia[k] == 0.0 and abs(v[k]) > 0.1]
        where = (f'the mass matrix A(q) is singular (smallest eigenvalue {lam[i, 0]:.3g} '
                 f'kg.m^2 at q = {np.round(q[i], 4).tolist()} rad, null direction '
                 f'{np.round(v, 3).tolist()} over {", ".join(MOTOR_JOINTS)}), so forward '
                 f'dynamics has no solution')
        if zero:
            keys = ', '.join(f'design.drives.{MOTOR_JOINTS[k]}.rotor_inertia_kg_m2 = '
                             f'{self.model.drives[MOTOR_JOINTS[k]].rotor_inertia_kg_m2!r}'
                             for k in zero)
            raise ConfigError(f'{keys}: {where}; the bodies this joint moves have no inertia '
                              f'about its axis: give its drive a rotor inertia > 0 (or the '
                              f'bodies an inertia, design.standard_parameters)')
        raise ConfigError(f'design: {where}')

    # ------------------------------------------------------------------ generated code
    @property
    def regenerate_command(self) -> str:
        """
        Return the shell command that writes generated code fitting this description.

        To log with ``fast_path_reason``.
        """
        src = self.desc.source
        cfg = shlex.quote(str(Path(src).resolve())) if src and not src.startswith('<') \
            else '<robot YAML>'
        return f'python -m parabot_model.codegen_dynamics {cfg}'

    def _setup_fast(self):
        """
        Bind the generated closed form, if it applies and agrees with the numeric Newton–Euler.

        Bind the generated closed form (if it applies to this description and agrees with
        the numeric Newton–Euler); returns '' or why the reference is used instead, with the
        command that regenerates the closed form for this description.
        """
        reason = self._bind_fast()
        if not reason:
            return ''
        return (f'{reason}; using the numeric Newton-Euler (a single call some 300x slower, '
                f'batches some 15x: benchmarks/bench_dynamics.py). '
                f'To regenerate the fast path for this config run `{self.regenerate_command}` '
                f'(rewrites {GENERATED_PATH}; rebuild the package if it is installed)')

    def _bind_fast(self):
        self._fast = None
        try:
            from . import _dynamics_generated as gen
        except ImportError as exc:      # pragma: no cover - the file is committed
            return f'no generated dynamics ({exc})'
        reason = pattern_matches(self.desc, self.model, gen)
        if reason:
            return reason
        p = parameter_values(self.desc, self.model)
        fast = {name: getattr(gen, f'make_{name}')(p) for name in (
            'tau_scalar', 'tau_wrench_scalar', 'mass_scalar', 'bias_scalar', 'tau_batch',
            'tau_wrench_batch', 'mass_batch', 'bias_batch')}
        self._fast = fast
        self._tau_scalar = fast['tau_scalar']
        self._tau_friction_scalar = gen.make_tau_friction_scalar(p)
        self._fs = tuple(float(x) for x in self.Fs)
        self._fv = tuple(float(x) for x in self.Fv)
        rng = np.random.default_rng(2)
        q, qd, qdd = rng.uniform(-3.0, 3.0, size=(3, 8, 4))
        w = rng.normal(size=(8, 6))
        ref = self.motor_torques_reference(q, qd, qdd, w, include_friction=False)
        got = self.motor_torques(q, qd, qdd, w, include_friction=False)
        scale = 1.0 + np.abs(ref).max()
        ref_f = self.motor_torques_reference(q[0], qd[0], qdd[0])
        got_f = self.motor_torques(q[0], qd[0], qdd[0])
        if not (np.allclose(got, ref, atol=1e-9 * scale, rtol=0.0)
                and np.allclose(got_f, ref_f, atol=1e-9 * scale, rtol=0.0)):
            self._fast = None
            return 'generated dynamics disagree with the numeric Newton-Euler'
        return ''

    @property
    def uses_generated_code(self) -> bool:
        return self._fast is not None

    def _scalar_args(self, x, name):
        """Four floats from a (4,) array/list/tuple; raises ValueError (shape, non-finite)."""
        if type(x) is np.ndarray:
            if x.shape != (4,):
                raise ValueError(f'{name}: expected shape (4,) or (N, 4) in motor order '
                                 f'(joint1, joint2, joint5, joint4), got shape {x.shape}')
            x = x.tolist()
        elif len(x) != 4:
            raise ValueError(f'{name}: expected 4 values in motor order, got {len(x)}')
        a, b, c, d = x
        if not a * a + b * b + c * c + d * d <= _STATE_BOUND_SQ:
            check_values(name, (a, b, c, d))
        return a, b, c, d

    def _batch(self, fn, n_out, *arrays):
        """Run a generated batch function over (N, k) arrays in cache-sized chunks."""
        n = arrays[0].shape[0]
        out = np.empty((n, n_out))
        for s in range(0, n, BATCH_CHUNK):
            cols = []
            for a in arrays:
                cols.extend(np.ascontiguousarray(a[s:s + BATCH_CHUNK].T))
            res = fn(*cols)
            for i in range(n_out):
                out[s:s + BATCH_CHUNK, i] = res[i]
        return out

    def _batch_inputs(self, names, arrays):
        """
        Return the arrays as (N, 4) (a wrench (N, 6)), broadcast to one N.

        Shapes and finiteness checked once each (as_motor_array for the motor vectors), errors
        naming the entry.
        """
        checked = []
        for name, a in zip(names, arrays):
            if name == 'wrench':
                a = check_wrench(a).reshape(-1, 6)
            else:
                a = as_motor_array(a, name).reshape(-1, 4)
            checked.append(a)
        n = max(a.shape[0] for a in checked)
        return [np.broadcast_to(a, (n, a.shape[1])) for a in checked]

    # ------------------------------------------------------------------ public model
    def motor_torques(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                      wrench: Optional[ArrayLike] = None,
                      include_friction: bool = True) -> np.ndarray:
        """
        Return the motor torques (motor order joint1, joint2, joint5, joint4), (4,) or (N, 4).

        G^T tau_tree + Ia qdd (+ Coulomb and viscous friction). Uses the generated closed form
        when it applies, else the numeric Newton–Euler (identical to ~1e-12).
        """
        fast = self._fast
        if fast is None:
            return self.motor_torques_reference(q, qd, qdd, wrench, include_friction)
        # hot path: three (4,) arrays of finite values, no wrench, friction on
        if wrench is None and include_friction:
            try:
                if q.shape == _SHAPE4 and qd.shape == _SHAPE4 and qdd.shape == _SHAPE4:
                    q1, q2, q5, q4 = q.tolist()
                    v1, v2, v5, v4 = qd.tolist()
                    a1, a2, a5, a4 = qdd.tolist()
                    if (q1 * q1 + q2 * q2 + q5 * q5 + q4 * q4 + v1 * v1 + v2 * v2 + v5 * v5
                            + v4 * v4 + a1 * a1 + a2 * a2 + a5 * a5 + a4 * a4
                            <= _STATE_BOUND_SQ):
                        return _array(self._tau_friction_scalar(
                            q1, q2, q5, q4, v1, v2, v5, v4, a1, a2, a5, a4))
            except (AttributeError, TypeError):
                pass        # not three (4,) numeric arrays: the checked paths below
        if (type(q) is _NDARRAY and type(qd) is _NDARRAY and type(qdd) is _NDARRAY
                and q.shape == _SHAPE4 and qd.shape == _SHAPE4 and qdd.shape == _SHAPE4):
            q1, q2, q5, q4 = q.tolist()
            v1, v2, v5, v4 = qd.tolist()
            a1, a2, a5, a4 = qdd.tolist()
            if not (q1 * q1 + q2 * q2 + q5 * q5 + q4 * q4 + v1 * v1 + v2 * v2 + v5 * v5
                    + v4 * v4 + a1 * a1 + a2 * a2 + a5 * a5 + a4 * a4 <= _STATE_BOUND_SQ):
                check_values('q', q)
                check_values('qd', qd)
                check_values('qdd', qdd)
            if wrench is None:
                t1, t2, t5, t4 = self._tau_scalar(q1, q2, q5, q4, v1, v2, v5, v4,
                                                  a1, a2, a5, a4)
            else:
                if type(wrench) is _NDARRAY and wrench.shape == (6,):
                    w = wrench.tolist()
                else:
                    w = check_wrench(wrench)
                    if w.shape != (6,):
                        return self.motor_torques(q.reshape(1, 4), qd, qdd, wrench,
                                                  include_friction)
                    w = w.tolist()
                w0, w1, w2, w3, w4, w5 = w
                if not (w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4 + w5 * w5
                        <= MAGNITUDE_BOUND * MAGNITUDE_BOUND):
                    check_values('wrench', w)
                t1, t2, t5, t4 = fast['tau_wrench_scalar'](
                    q1, q2, q5, q4, v1, v2, v5, v4, a1, a2, a5, a4, *w)
            if include_friction:
                fs1, fs2, fs5, fs4 = self._fs
                fv1, fv2, fv5, fv4 = self._fv
                t1 += fv1 * v1 + (fs1 if v1 > 0.0 else -fs1 if v1 < 0.0 else 0.0)
                t2 += fv2 * v2 + (fs2 if v2 > 0.0 else -fs2 if v2 < 0.0 else 0.0)
                t5 += fv5 * v5 + (fs5 if v5 > 0.0 else -fs5 if v5 < 0.0 else 0.0)
                t4 += fv4 * v4 + (fs4 if v4 > 0.0 else -fs4 if v4 < 0.0 else 0.0)
            return _array([t1, t2, t5, t4])
        if np.ndim(q) == 1 and np.ndim(qd) == 1 and np.ndim(qdd) == 1:
            q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
            if q.shape == qd.shape == qdd.shape == _SHAPE4:
                return self.motor_torques(q, qd, qdd, wrench, include_friction)
        if wrench is None:
            q2, qd2, qdd2 = self._batch_inputs(('q', 'qd', 'qdd'), (q, qd, qdd))
            tau = self._batch(fast['tau_batch'], 4, q2, qd2, qdd2)
        else:
            check_wrench(wrench)
            q2, qd2, qdd2, w2 = self._batch_inputs(('q', 'qd', 'qdd', 'wrench'),
                                                   (q, qd, qdd, wrench))
            tau = self._batch(fast['tau_wrench_batch'], 4, q2, qd2, qdd2, w2)
        if include_friction:
            tau += self.Fs * np.sign(qd2) + self.Fv * qd2
        return tau

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """
        Return the closed-loop inertia matrix A(q) in motor coordinates, (4,4) or (N,4,4).

        Including the reflected rotor inertias.
        """
        fast = self._fast
        if fast is None:
            return self.mass_matrix_reference(q)
        if np.ndim(q) == 1:
            return np.array(fast['mass_scalar'](*self._scalar_args(q, 'q'))).reshape(4, 4)
        (q2,) = self._batch_inputs(('q',), (q,))
        return self._batch(fast['mass_batch'], 16, q2).reshape(-1, 4, 4)

    def bias_torques(self, q: ArrayLike, qd: ArrayLike,
                     wrench: Optional[ArrayLike] = None) -> np.ndarray:
        """h(q, qd): Coriolis, centrifugal, gravity (and tool wrench) torques, no friction."""
        fast = self._fast
        if fast is None or wrench is not None:
            if wrench is not None and fast is not None:
                return self.motor_torques(q, qd, np.zeros(np.shape(q)), wrench,
                                          include_friction=False)
            return self.bias_torques_reference(q, qd, wrench)
        if np.ndim(q) == 1 and np.ndim(qd) == 1:
            return np.array(fast['bias_scalar'](*self._scalar_args(q, 'q'),
                                                *self._scalar_args(qd, 'qd')))
        q2, qd2 = self._batch_inputs(('q', 'qd'), (q, qd))
        return self._batch(fast['bias_batch'], 4, q2, qd2)

    # ------------------------------------------------------------------ core recursion
    def _kinematics(self, q):
        """Per joint j: A_j = a(j)R_j (N,3,3), P_j = a(j)P_j (N,3); plus theta (N,7)."""
        theta = self.geometry.joint_angles(q)
        A, P = {}, {}
        for j in TREE_JOINTS:
            row = self.rows[j]
            T = mdh_matrix(row.alpha, row.d, theta[:, j - 1] + row.theta_offset, row.r)
            A[j] = T[:, :3, :3]
            P[j] = T[:, :3, 3]
        return theta, A, P

    def _newton_euler(self, A, P, thd, thdd, gravity, ext, keep=None):
        """
        Tree NE.

        thd, thdd (N,7); ext: {body: (fe (N,3), me (N,3))} in frame j, moment about O_j, exerted BY
        body j. Returns f, m dicts (N,3) per body; `keep` (dict) receives the forward-pass
        quantities w, wd, vd, F, N.
        """
        n = thd.shape[0]
        zero = np.zeros((n, 3))
        w = {0: zero}
        wd = {0: zero}
        vd = {0: np.broadcast_to(-np.asarray(gravity, dtype=float), (n, 3))}
        F, N = {}, {}
        for j in TREE_JOINTS:
            i = self.rows[j].antecedent
            Aj, Pj = A[j], P[j]
            w_i_in_j = _mtv(Aj, w[i])
            qdz = np.zeros((n, 3))
            qdz[:, 2] = thd[:, j - 1]
            w[j] = w_i_in_j + qdz
            wd_j = _mtv(Aj, wd[i]) + _cross(w_i_in_j, qdz)
            wd_j[:, 2] += thdd[:, j - 1]
            wd[j] = wd_j
            vd[j] = _mtv(Aj, vd[i] + _cross(wd[i], Pj) + _cross(w[i], _cross(w[i], Pj)))
            ms, J, M = self.ms[j], self.J[j], self.mass[j]
            msb = np.broadcast_to(ms, (n, 3))
            F[j] = M * vd[j] + _cross(wd[j], msb) + _cross(w[j], _cross(w[j], msb))
            N[j] = wd[j] @ J.T + _cross(w[j], w[j] @ J.T) + _cross(msb, vd[j])
        if keep is not None:
            keep.update(w=w, wd=wd, vd=vd, F=F, N=N)
        f, m = {}, {}
        for j in reversed(TREE_JOINTS):
            fj = F[j].copy()
            mj = N[j].copy()
            for k in self.children[j]:
                fk = _mv(A[k], f[k])
                fj += fk
                mj += _mv(A[k], m[k]) + _cross(P[k], fk)
            if j in ext:
                fj += ext[j][0]
                mj += ext[j][1]
            f[j], m[j] = fj, mj
        return f, m

    def _tool_load(self, A_frames, wrench):
        """
        Convert the tool wrench to (fe4, me4) in frame 4 about O4.

        Tool wrench (base frame, about the tool point, exerted by the tool) -> (fe4, me4) in
        frame 4 about O4.
        """
        R04 = A_frames[:, :3, :3]
        p4 = A_frames[:, :3, 3]
        p_tool = p4 + _mv(R04, np.broadcast_to(self.T_4_tool[:3, 3], p4.shape))
        f = wrench[:, :3]
        m_o4 = wrench[:, 3:] + _cross(p_tool - p4, f)
        return _mtv(R04, f), _mtv(R04, m_o4)

    def _frame4(self, A, P):
        """
        Return the base pose of frame 4 from the per-joint transforms.

        Avoids recomputing frames.
        """
        R = A[1] @ A[2] @ A[3]
        p = P[1] + _mv(A[1], P[2]) + _mv(A[1] @ A[2], P[3])
        T = np.zeros(R.shape[:-2] + (4, 4))
        T[:, :3, :3] = R @ A[4]
        T[:, :3, 3] = p + _mv(R, P[4])
        T[:, 3, 3] = 1.0
        return T

    def _states(self, q, qd, qdd):
        q = as_motor_array(q, 'q')
        single = q.ndim == 1
        q2 = q.reshape(-1, 4)
        n = q2.shape[0]
        qd2 = np.broadcast_to(as_motor_array(qd, 'qd').reshape(-1, 4), (n, 4))
        qdd2 = np.broadcast_to(as_motor_array(qdd, 'qdd').reshape(-1, 4), (n, 4))
        return single, q2, qd2, qdd2

    def _tree_inputs(self, q, qd, qdd, wrench):
        """
        Return the cut tree's inputs for motor states.

        (single, q (N, 4), A, P, theta-dot and theta-ddot (N, 7) through G, the tool wrench as
        an external load on body 4).
        """
        single, q2, qd2, qdd2 = self._states(q, qd, qdd)
        _, A, P = self._kinematics(q2)
        w = as_wrench_array(wrench, q2.shape[0])
        ext = {}
        if w is not None:
            ext[4] = self._tool_load(self._frame4(A, P), w)
        return single, q2, A, P, qd2 @ self.G.T, qdd2 @ self.G.T, ext

    def tree_torques(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                     wrench: Optional[ArrayLike] = None,
                     gravity: Optional[ArrayLike] = None) -> np.ndarray:
        """Torques of the cut tree at joints 1..7 (N,7) (joint 7 is the cut: 0)."""
        single, q2, A, P, thd, thdd, ext = self._tree_inputs(q, qd, qdd, wrench)
        n = q2.shape[0]
        g = self.gravity if gravity is None else gravity
        f, m = self._newton_euler(A, P, thd, thdd, g, ext)
        tau = np.zeros((n, 7))
        for j in TREE_JOINTS:
            tau[:, j - 1] = m[j][:, 2]
        return tau[0] if single else tau

    def tree_newton_euler(self, theta: ArrayLike, thd: ArrayLike, thdd: ArrayLike,
                          gravity: Optional[ArrayLike] = None) -> Dict[str, dict]:
        """
        Run Newton–Euler on the open tree alone, on independent tree coordinates.

        The open tree alone, on independent tree coordinates theta, thd, thdd (N, 7)
        (theta7 unused): every body's w, wd, vd, F, N (forward pass, thesis 3.5–3.14) and f, m
        (backward pass, 3.17–3.19), each a dict body -> (N, 3) in the body frame; for
        cross-checks of the thesis's expanded expressions.
        """
        theta = np.atleast_2d(np.asarray(theta, dtype=float))
        A, P = {}, {}
        for j in TREE_JOINTS:
            row = self.rows[j]
            T = mdh_matrix(row.alpha, row.d, theta[:, j - 1] + row.theta_offset, row.r)
            A[j], P[j] = T[:, :3, :3], T[:, :3, 3]
        keep = {}
        g = self.gravity if gravity is None else gravity
        f, m = self._newton_euler(A, P, np.atleast_2d(thd), np.atleast_2d(thdd), g, {}, keep)
        keep.update(f=f, m=m)
        return keep

    def friction(self, qd: ArrayLike) -> np.ndarray:
        """Coulomb + viscous friction torques at the motor joints, motor order."""
        qd = as_motor_array(qd, 'qd')
        return self.Fs * np.sign(qd) + self.Fv * qd

    def motor_torques_reference(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                                wrench: Optional[ArrayLike] = None, include_friction: bool = True,
                                gravity: Optional[ArrayLike] = None) -> np.ndarray:
        """Numeric Newton–Euler: G^T tau_tree + Ia qdd (+ friction), (4,) or (N,4)."""
        single, q2, qd2, qdd2 = self._states(q, qd, qdd)
        tau = self.tree_torques(q2, qd2, qdd2, wrench, gravity) @ self.G + self.Ia * qdd2
        if include_friction:
            tau = tau + self.friction(qd2)
        return tau[0] if single else tau

    def mass_matrix_reference(self, q: ArrayLike) -> np.ndarray:
        """A(q) from the numeric Newton–Euler (columns = torques for qdd = e_i, no gravity)."""
        q = as_motor_array(q, 'q')
        single = q.ndim == 1
        q2 = q.reshape(-1, 4)
        n = q2.shape[0]
        qs = np.repeat(q2, 4, axis=0)
        qdd = np.tile(np.eye(4), (n, 1))
        cols = self.motor_torques_reference(qs, np.zeros_like(qs), qdd, include_friction=False,
                                            gravity=np.zeros(3))
        M = cols.reshape(n, 4, 4).transpose(0, 2, 1)    # column i = response to qdd = e_i
        M = 0.5 * (M + M.transpose(0, 2, 1))
        return M[0] if single else M

    def bias_torques_reference(self, q: ArrayLike, qd: ArrayLike,
                               wrench: Optional[ArrayLike] = None) -> np.ndarray:
        return self.motor_torques_reference(q, qd, np.zeros_like(np.asarray(q, dtype=float)),
                                            wrench, include_friction=False)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike,
                         wrench: Optional[ArrayLike] = None,
                         include_friction: bool = True) -> np.ndarray:
        """Return qdd = A(q)^-1 (tau - h(q, qd) - friction(qd)), (4,) or (N, 4)."""
        fast = self._fast
        if (fast is not None and wrench is None and type(q) is _NDARRAY
                and type(qd) is _NDARRAY and type(tau) is _NDARRAY and q.shape == _SHAPE4
                and qd.shape == _SHAPE4 and tau.shape == _SHAPE4):
            return self._forward_dynamics_scalar(q, qd, tau, include_friction)
        q = as_motor_array(q, 'q')
        tau = as_motor_array(tau, 'tau')
        qd = as_motor_array(qd, 'qd')
        single = q.ndim == 1 and np.ndim(qd) == 1 and tau.ndim == 1
        if not single:
            n = max(q.reshape(-1, 4).shape[0], np.reshape(qd, (-1, 4)).shape[0],
                    tau.reshape(-1, 4).shape[0])
            q = np.broadcast_to(q.reshape(-1, 4), (n, 4))
            qd = np.broadcast_to(np.reshape(qd, (-1, 4)), (n, 4))
            tau = np.broadcast_to(tau.reshape(-1, 4), (n, 4))
        rhs = tau - self.bias_torques(q, qd, wrench)
        if include_friction:
            rhs = rhs - self.friction(qd)
        M = self.mass_matrix(q)
        if M.ndim == 2:
            return np.linalg.solve(M, rhs)
        return np.linalg.solve(M, rhs.reshape(-1, 4, 1))[..., 0]

    def _forward_dynamics_scalar(self, q, qd, tau, include_friction):
        """Single state on floats: generated A and h, then a 4x4 Cholesky solve in Python."""
        fast = self._fast
        q1, q2, q5, q4 = q.tolist()
        v1, v2, v5, v4 = qd.tolist()
        t = tau.tolist()
        t1, t2, t5, t4 = t
        if not (q1 * q1 + q2 * q2 + q5 * q5 + q4 * q4 + v1 * v1 + v2 * v2 + v5 * v5 + v4 * v4
                + t1 * t1 + t2 * t2 + t5 * t5 + t4 * t4 <= _STATE_BOUND_SQ):
            check_values('q', q)
            check_values('qd', qd)
            check_values('tau', tau)
        h = fast['bias_scalar'](q1, q2, q5, q4, v1, v2, v5, v4)
        A = fast['mass_scalar'](q1, q2, q5, q4)
        b = [t[0] - h[0], t[1] - h[1], t[2] - h[2], t[3] - h[3]]
        if include_friction:
            fs, fv = self._fs, self._fv
            for i, v in enumerate((v1, v2, v5, v4)):
                b[i] -= fv[i] * v + (fs[i] if v > 0.0 else -fs[i] if v < 0.0 else 0.0)
        return _array(list(_solve_spd4(A, b)))

    # ------------------------------------------------------------------ reactions
    def joint_reactions(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                        wrench: Optional[ArrayLike] = None) -> JointReactions:
        """Joint reaction forces and moments of the closed loop (see module doc)."""
        single, q2, A, P, thd, thdd, ext = self._tree_inputs(q, qd, qdd, wrench)
        n = q2.shape[0]
        f, m = self._newton_euler(A, P, thd, thdd, self.gravity, ext)
        frames = self.geometry.frames(q2)
        # force of body 6 on body 3 at O7: F = a x7 + b y7 (base frame)
        z3, z6 = frames[3][:, :3, 2], frames[6][:, :3, 2]
        o3, o6, o7 = frames[3][:, :3, 3], frames[6][:, :3, 3], frames['7c'][:, :3, 3]
        x7, y7 = frames['7c'][:, :3, 0], frames['7c'][:, :3, 1]
        # tau_tree += J^T fe: body 3 exerts -F at O7 on "its environment" (body 6), body 6
        # exerts +F. Torque sensitivities of joint 3 and joint 6 to (a, b):
        u3 = np.cross(z3, o7 - o3)          # d tau3 / dF = -u3
        u6 = np.cross(z6, o7 - o6)          # d tau6 / dF = +u6
        B = np.stack([np.stack([-np.einsum('ni,ni->n', u3, x7),
                                -np.einsum('ni,ni->n', u3, y7)], axis=-1),
                      np.stack([np.einsum('ni,ni->n', u6, x7),
                                np.einsum('ni,ni->n', u6, y7)], axis=-1)], axis=1)
        r = -np.stack([m[3][:, 2], m[6][:, 2]], axis=-1)
        ab = np.linalg.solve(B, r[..., None])[..., 0]
        F7 = ab[:, :1] * x7 + ab[:, 1:] * y7            # base frame, on body 3 by body 6
        # apply it: in frame 3 about O3 on body 3 (fe = -F), in frame 6 about O6 on body 6
        R3, R6 = frames[3][:, :3, :3], frames[6][:, :3, :3]
        fe3 = _mtv(R3, -F7)
        me3 = _mtv(R3, np.cross(o7 - o3, -F7))
        fe6 = _mtv(R6, F7)
        me6 = _mtv(R6, np.cross(o7 - o6, F7))
        for body, (fe, me) in ((3, (fe3, me3)), (6, (fe6, me6))):
            if body in ext:
                ext[body] = (ext[body][0] + fe, ext[body][1] + me)
            else:
                ext[body] = (fe, me)
        f, m = self._newton_euler(A, P, thd, thdd, self.gravity, ext)
        R7 = frames['7c'][:, :3, :3]
        force = {j: f[j] for j in TREE_JOINTS}
        moment = {j: m[j] for j in TREE_JOINTS}
        force[7] = _mtv(R7, F7)
        moment[7] = np.zeros((n, 3))
        tree = np.zeros((n, 7))
        for j in TREE_JOINTS:
            tree[:, j - 1] = m[j][:, 2]
        if single:
            force = {k: v[0] for k, v in force.items()}
            moment = {k: v[0] for k, v in moment.items()}
            tree = tree[0]
        return JointReactions(force=force, moment=moment, tree_torque=tree)

    # ------------------------------------------------------------------ energies
    def potential_energy(self, q: ArrayLike) -> FloatOrArray:
        """Gravity potential energy (J), zero at the base origin (from body frames)."""
        frames = self.geometry.frames(as_motor_array(q).reshape(-1, 4))
        e = 0.0
        for j in BODIES:
            c = frames[j][:, :3, 3] + _mv(frames[j][:, :3, :3],
                                          np.broadcast_to(self.model.bodies[j].com_m,
                                                          (frames[j].shape[0], 3)))
            e = e - self.mass[j] * (c @ self.gravity)
        q = np.asarray(q)
        return e[0] if q.ndim == 1 else e

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> FloatOrArray:
        """0.5 qd^T A(q) qd (includes the rotors)."""
        qd = as_motor_array(qd, 'qd')
        M = self.mass_matrix(q)
        return 0.5 * np.einsum('...i,...ij,...j->...', qd, M, qd)
