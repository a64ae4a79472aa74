"""
The closed-loop motor torques as a linear function of the dynamic parameters, and its base set.

Inverse dynamic model written as ``tau = W(q, qd, qdd) @ phi`` (Gautier & Khalil), with

* ``phi`` the standard parameters (``STANDARD_NAMES``, 72): per moving body j = 1..6 Khalil's
  10 (``M MX MY MZ XX XY XZ YY YZ ZZ`` about O_j, frame j: inertialess body 4 is the wrist
  flange plus the payload, so M4 and MX4, MY4, MZ4 are the payload's mass and first moments),
  then per motor joint (MOTOR_JOINTS order) the reflected rotor inertia ``Ia``, the Coulomb
  ``Fs`` and the viscous ``Fv`` friction;
* ``W`` (N, 4, 72) built from the same kinematic recursion as dynamics.py, independently of its
  parameter values: the forward pass (w, wd, vd of every body, dynamics.tree_newton_euler) does
  not depend on the inertial parameters; body j's Newton-Euler wrench is linear in its 10
  (thesis 3.13-3.14)::

      F_j = M vd + wd x MS + w x (w x MS)      N_j = J wd + w x (J w) + MS x vd

  so column k of body j is the wrench of the unit parameter, carried down the tree to the root
  (f_i = A f_j, m_i = A m_j + P x A f_j, tau_i = m_i . z) and projected on the motors by G^T
  (thesis 3.99b). Rotor and friction columns: qdd_k, sign(qd_k), qd_k.

``W @ standard_vector(robot) == robot.motor_torques`` to ~1e-12 N.m (test_regressor.py).

Base parameters: the columns of W are linearly dependent (parameters that do not move anything,
or that only act in fixed combinations: Khalil's grouping rules, and more for the loop).
:func:`base_parameters` finds them numerically from W on random states: columns are taken
greedily in ``GROUPING_PRIORITY`` order (the parameters the symbolic rules keep come first,
M_j, MZ_j, YY_j - which the rules group into the antecedent - last), a column is kept when it is
not in the span of those kept (relative residual > 1e-8); the kept ones are the base set, and
each base parameter is ``beta_i = phi_i + sum_d K_id phi_d`` over the dropped columns d, with K
the exact least-squares solution of ``W_kept K = W_dropped``.
"""

from dataclasses import dataclass
from typing import Optional, Sequence, Tuple

import numpy as np
from numpy.typing import ArrayLike

from .description import MOTOR_JOINTS
from .dynamics import MOTOR_NAMES, STD_NAMES
from .geometry import as_motor_array
from .inertia import BODIES, InertialModel

DRIVE_NAMES = ('Ia', 'Fs', 'Fv')
BODY_NAMES = tuple(f'{n}{j}' for j in BODIES for n in STD_NAMES)
DRIVE_PARAMETER_NAMES = tuple(f'{kind}{n}' for n in MOTOR_NAMES for kind in DRIVE_NAMES)
STANDARD_NAMES = BODY_NAMES + DRIVE_PARAMETER_NAMES
N_STANDARD = len(STANDARD_NAMES)
UNITS = {'M': 'kg', 'MX': 'kg.m', 'MY': 'kg.m', 'MZ': 'kg.m', 'XX': 'kg.m2', 'XY': 'kg.m2',
         'XZ': 'kg.m2', 'YY': 'kg.m2', 'YZ': 'kg.m2', 'ZZ': 'kg.m2', 'Ia': 'kg.m2',
         'Fs': 'N.m', 'Fv': 'N.m.s/rad'}
RANK_TOLERANCE = 1e-8       # relative residual below which a column is in the span of others
# greedy order of the base-parameter choice: per body (last body first, as the symbolic rules
# go) the parameters the rules keep, then the drives, and the grouped-away M, MZ, YY at the end
# (so that e.g. ZZ1R = ZZ1 + ... + Ia1, as in Khalil's tables)
_KEPT = ('XX', 'XY', 'XZ', 'YZ', 'ZZ', 'MX', 'MY')
_GROUPED = ('YY', 'MZ', 'M')
GROUPING_PRIORITY = (tuple(f'{n}{j}' for j in reversed(BODIES) for n in _KEPT)
                     + DRIVE_PARAMETER_NAMES
                     + tuple(f'{n}{j}' for j in reversed(BODIES) for n in _GROUPED))


def unit_of(name: str) -> str:
    """Return the unit of a standard parameter name ('MY3' -> 'kg.m')."""
    return UNITS[name.rstrip('0123456789')]


def standard_vector(model: InertialModel) -> np.ndarray:
    """Return phi (72,) in STANDARD_NAMES order from an inertial model (inertia.parse_design)."""
    phi = []
    for j in BODIES:
        b = model.bodies[j]
        J, ms = b.inertia_kg_m2, b.first_moment_kg_m
        phi += [b.mass_kg, ms[0], ms[1], ms[2], J[0, 0], J[0, 1], J[0, 2], J[1, 1], J[1, 2],
                J[2, 2]]
    for joint in MOTOR_JOINTS:
        d = model.drives[joint]
        phi += [d.reflected_inertia_kg_m2, d.coulomb_friction_nm, d.viscous_friction_nm_s_rad]
    return np.array(phi, dtype=float)


def _cross(a, b):
    """Cross product over the last axis, broadcasting."""
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
                     a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def _unit_inertias():
    """Return the 6 symmetric unit tensors of XX, XY, XZ, YY, YZ, ZZ."""
    out = []
    for a, b in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        E = np.zeros((3, 3))
        E[a, b] = E[b, a] = 1.0
        out.append(E)
    return np.array(out)


_E_INERTIA = _unit_inertias()
_E_MS = np.eye(3)


def body_wrench_basis(w: np.ndarray, wd: np.ndarray, vd: np.ndarray
                      ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Return the Newton-Euler force and moment of a body per unit standard parameter.

    w, wd, vd (N, 3) in the body frame -> F, N each (N, 10, 3) in STD_NAMES order (thesis
    3.13-3.14 with one parameter at 1, the others 0).
    """
    n = w.shape[0]
    F = np.zeros((n, 10, 3))
    Nm = np.zeros((n, 10, 3))
    F[:, 0] = vd                                            # M
    for k in range(3):                                      # MX, MY, MZ
        e = np.broadcast_to(_E_MS[k], (n, 3))
        F[:, 1 + k] = _cross(wd, e) + _cross(w, _cross(w, e))
        Nm[:, 1 + k] = _cross(e, vd)
    for k, E in enumerate(_E_INERTIA):                      # XX .. ZZ
        Jw = w @ E.T
        Nm[:, 4 + k] = wd @ E.T + _cross(w, Jw)
    return F, Nm


class Regressor:
    """
    W(q, qd, qdd) of a robot's geometry (any parameter values: only its kinematics is used).

    ``matrix(q, qd, qdd)`` (N, 4, 72); ``torques(q, qd, qdd, phi)`` = W @ phi.
    """

    names = STANDARD_NAMES

    def __init__(self, robot) -> None:
        self.robot = robot
        self.dynamics = robot.dynamics
        self.geometry = robot.geometry
        self.rows = {row.index: row for row in robot.description.mdh}
        self.G = self.dynamics.G                      # (7, 4) d theta / d q

    def _ancestors(self, j):
        out = []
        while j != 0:
            out.append(j)
            j = self.rows[j].antecedent
        return out

    def matrix(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
               coulomb_zone_rad_s: float = 0.0) -> np.ndarray:
        """
        Return W (N, 4, 72) (or (4, 72) for single states), motor rows in MOTOR_JOINTS order.

        coulomb_zone_rad_s > 0: the Coulomb column is clip(qd / zone, -1, 1) instead of
        sign(qd) (to predict the torque of a measured state at rest, whose velocity is noise).
        """
        q = as_motor_array(q, 'q')
        single = q.ndim == 1
        q2 = q.reshape(-1, 4)
        n = q2.shape[0]
        qd2 = np.broadcast_to(as_motor_array(qd, 'qd').reshape(-1, 4), (n, 4))
        qdd2 = np.broadcast_to(as_motor_array(qdd, 'qdd').reshape(-1, 4), (n, 4))
        theta, A, P = self.dynamics._kinematics(q2)     # the one MDH pass of dynamics.py
        thd, thdd = qd2 @ self.G.T, qdd2 @ self.G.T
        keep = self.dynamics.tree_newton_euler(theta, thd, thdd)
        tree = np.zeros((n, 7, 10 * len(BODIES)))
        for b, j in enumerate(BODIES):
            f, m = body_wrench_basis(keep['w'][j], keep['wd'][j], keep['vd'][j])
            cols = slice(10 * b, 10 * b + 10)
            chain = self._ancestors(j)
            for step, i in enumerate(chain):
                if step:            # carry the wrench from body chain[step-1] to its antecedent
                    Ak, Pk = A[chain[step - 1]], P[chain[step - 1]]
                    f = np.einsum('nab,ncb->nca', Ak, f)
                    m = np.einsum('nab,ncb->nca', Ak, m) + _cross(Pk[:, None, :], f)
                tree[:, i - 1, cols] = m[..., 2]
        W = np.zeros((n, 4, N_STANDARD))
        W[:, :, :tree.shape[2]] = np.einsum('nic,ik->nkc', tree, self.G)
        base = tree.shape[2]
        for k in range(4):
            W[:, k, base + 3 * k] = qdd2[:, k]
            W[:, k, base + 3 * k + 1] = (np.clip(qd2[:, k] / coulomb_zone_rad_s, -1.0, 1.0)
                                         if coulomb_zone_rad_s > 0.0 else np.sign(qd2[:, k]))
            W[:, k, base + 3 * k + 2] = qd2[:, k]
        return W[0] if single else W

    def torques(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, phi: ArrayLike) -> np.ndarray:
        """Return W @ phi: the motor torques of parameters phi (72,), (4,) or (N, 4)."""
        return self.matrix(q, qd, qdd) @ np.asarray(phi, dtype=float)


# ---------------------------------------------------------------------------- base parameters
@dataclass(frozen=True)
class BaseParameters:
    """
    The identifiable combinations of the standard parameters.

    ``independent`` (r,) indices into STANDARD_NAMES of the kept columns, ``P`` (r, 72) with
    beta = P @ phi (row i: 1 at independent[i], K coefficients at the dropped columns, rounded
    to 1e-10), ``unidentifiable``: indices of the standard parameters that appear in no base
    parameter (their column of W is zero).
    """

    independent: Tuple[int, ...]
    P: np.ndarray
    unidentifiable: Tuple[int, ...]

    @property
    def count(self) -> int:
        return len(self.independent)

    @property
    def names(self) -> Tuple[str, ...]:
        """Name of each base parameter: its leading standard parameter, 'R' when regrouped."""
        out = []
        for i, k in enumerate(self.independent):
            others = np.count_nonzero(self.P[i]) > 1
            out.append(STANDARD_NAMES[k] + ('R' if others else ''))
        return tuple(out)

    def values(self, phi: ArrayLike) -> np.ndarray:
        return self.P @ np.asarray(phi, dtype=float)

    def columns(self, W: np.ndarray) -> np.ndarray:
        """Return the base regressor: the kept columns of W (..., 72) -> (..., r)."""
        return W[..., list(self.independent)]

    def expression(self, i: int) -> str:
        """beta_i in the standard parameters, e.g. 'MY3 + 0.4*M4'."""
        terms = []
        for k in np.flatnonzero(self.P[i]):
            c = float(self.P[i, k])
            name = STANDARD_NAMES[k]
            if c == 1.0:
                terms.append(f'+ {name}')
            elif c == -1.0:
                terms.append(f'- {name}')
            else:
                terms.append(f'{"+" if c > 0 else "-"} {abs(c):.10g}*{name}')
        text = ' '.join(terms)
        return text[2:] if text.startswith('+ ') else '-' + text[2:]


def random_states(robot, n: int, seed: int = 0) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return n random (q, qd, qdd) within the joint, parallelogram and rate limits."""
    rng = np.random.default_rng(seed)
    lim = [robot.description.limits[j] for j in MOTOR_JOINTS]
    lo = np.array([x.lower for x in lim])
    hi = np.array([x.upper for x in lim])
    vmax = np.array([x.velocity for x in lim])
    amax = np.array([x.acceleration for x in lim])
    q = np.empty((0, 4))
    while q.shape[0] < n:
        cand = rng.uniform(lo, hi, (2 * n, 4))
        q = np.vstack([q, cand[robot.within_limits(cand)]])
    q = q[:n]
    return q, rng.uniform(-vmax, vmax, (n, 4)), rng.uniform(-amax, amax, (n, 4))


def base_parameters(robot, n_states: int = 200, seed: int = 0,
                    priority: Optional[Sequence[str]] = None) -> BaseParameters:
    """
    Return the base parameters of the robot's geometry (see the module doc).

    W is stacked over n_states random states (random_states); the count equals its numerical
    rank (checked against numpy's matrix_rank in test_regressor.py).
    """
    reg = Regressor(robot)
    W = reg.matrix(*random_states(robot, n_states, seed)).reshape(-1, N_STANDARD)
    order = [STANDARD_NAMES.index(n) for n in (priority or GROUPING_PRIORITY)]
    norms = np.linalg.norm(W, axis=0)
    scale = norms.max()
    kept = []
    Q = np.zeros((W.shape[0], 0))
    zero = []
    for k in order:
        c = W[:, k]
        if norms[k] <= RANK_TOLERANCE * scale:
            zero.append(k)
            continue
        res = c - Q @ (Q.T @ c)
        res = res - Q @ (Q.T @ res)         # re-orthogonalise (classical Gram-Schmidt twice)
        if np.linalg.norm(res) > RANK_TOLERANCE * norms[k]:
            Q = np.column_stack([Q, res / np.linalg.norm(res)])
            kept.append(k)
    kept_sorted = sorted(kept, key=order.index)
    dropped = [k for k in range(N_STANDARD) if k not in kept_sorted and k not in zero]
    Wk = W[:, kept_sorted]
    K = np.linalg.lstsq(Wk, W[:, dropped], rcond=None)[0] if dropped else np.zeros((len(kept), 0))
    K = np.round(K, 10)
    K[np.abs(K) < 1e-10] = 0.0
    P = np.zeros((len(kept_sorted), N_STANDARD))
    for i, k in enumerate(kept_sorted):
        P[i, k] = 1.0
    P[:, dropped] = K
    unident = tuple(sorted(k for k in zero) + sorted(
        k for i, k in enumerate(dropped) if not np.any(K[:, i])))
    return BaseParameters(independent=tuple(kept_sorted), P=P, unidentifiable=unident)


def format_base_parameters(base: BaseParameters, phi: Optional[ArrayLike] = None) -> str:
    """One line per base parameter: name = expression [= value for phi]."""
    lines = [f'{base.count} base parameters (of {N_STANDARD} standard; '
             f'{len(base.unidentifiable)} standard parameters have no effect on the torques)']
    values = None if phi is None else base.values(phi)
    for i, name in enumerate(base.names):
        unit = unit_of(STANDARD_NAMES[base.independent[i]])
        val = '' if values is None else f'  = {values[i]:.6g} {unit}'
        lines.append(f'  {name:<6} = {base.expression(i)}{val}')
    return '\n'.join(lines)


def main(argv=None):
    """Print the base parameters of a robot config (default config/parabot.yaml)."""
    import sys
    from .robot import load_robot
    argv = sys.argv[1:] if argv is None else argv
    robot = load_robot(argv[0] if argv else None)
    print(format_base_parameters(base_parameters(robot), standard_vector(robot.dynamics.model)))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
