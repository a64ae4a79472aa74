"""
Internal loads along a straight beam and the stresses they cause in a tube section.

Internal loads (N, V, T, M) along a straight beam from the loads applied to it, and the
stresses they cause in a tube section.

A body is a beam along its local x axis from s = 0 to s = L. Loads: point forces and moments
at stations s_i (the joint reactions, the payload) and a distributed load w(s) per metre that
varies linearly (own weight, and the d'Alembert inertia of a rigid body, which is linear in s).
All loads on a body in equilibrium sum to zero: ``BeamLoads.residual`` is what is left.

Internal loads at s are those the part beyond s exerts on the part [0, s]:
``F(s) = -(sum of loads on [0, s])``, ``M(s) = -(moments about the section point of the loads on
[0, s])``; N = F_x (tension > 0), V = (F_y, F_z), T = M_x, bending (M_y, M_z). Checked against
the cantilever PL and the simply supported beam qL^2/8 in test_sizing_strength.py.
"""

from dataclasses import dataclass, field
import math
from typing import List, Tuple

import numpy as np

BATCH_CHUNK = 512            # load sets per chunk in batch_stresses


@dataclass
class BeamLoads:
    length_m: float
    stations_m: List[float] = field(default_factory=list)
    forces_n: List[np.ndarray] = field(default_factory=list)     # each (3,), local frame
    moments_nm: List[np.ndarray] = field(default_factory=list)   # each (3,), local frame
    w0_n_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # load per metre at s = 0
    w1_n_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # load per metre at s = L

    def add_point(self, s_m, force_n=(0.0, 0.0, 0.0), moment_nm=(0.0, 0.0, 0.0)):
        if not -1e-12 <= s_m <= self.length_m + 1e-12:
            raise ValueError(f's_m: station {s_m!r} outside the beam [0, {self.length_m!r}]')
        self.stations_m.append(float(min(max(s_m, 0.0), self.length_m)))
        self.forces_n.append(np.asarray(force_n, dtype=float).reshape(3))
        self.moments_nm.append(np.asarray(moment_nm, dtype=float).reshape(3))

    def add_uniform(self, w_n_m):
        w = np.asarray(w_n_m, dtype=float).reshape(3)
        self.w0_n_m = self.w0_n_m + w
        self.w1_n_m = self.w1_n_m + w

    def add_linear(self, w0_n_m, w1_n_m):
        self.w0_n_m = self.w0_n_m + np.asarray(w0_n_m, dtype=float).reshape(3)
        self.w1_n_m = self.w1_n_m + np.asarray(w1_n_m, dtype=float).reshape(3)

    @property
    def residual(self):
        """(force, moment about s = 0) left over by all loads: zero for a body in equilibrium."""
        F, M = _cumulative(self, np.array([self.length_m]), 0.0, include_equal=True)
        # _cumulative returns moments about the section point s = L; shift to s = 0.
        shift = np.cross(np.array([self.length_m, 0.0, 0.0]), F[0])
        return F[0], M[0] + shift


@dataclass(frozen=True)
class InternalLoads:
    s_m: np.ndarray          # (n,)
    axial_n: np.ndarray      # (n,) N, tension > 0
    shear_n: np.ndarray      # (n, 2) V_y, V_z
    torsion_nm: np.ndarray   # (n,) T
    bending_nm: np.ndarray   # (n, 2) M_y, M_z


def _cumulative(beam, s, eps, include_equal):
    """Sum of forces and moments (about the section point) of the loads on [0, s]."""
    s = np.asarray(s, dtype=float)
    L = beam.length_m
    w0, w1 = beam.w0_n_m, beam.w1_n_m
    k = (w1 - w0) / L
    F = np.outer(s, w0) + np.outer(0.5 * s ** 2, k)
    # integral over [0, s] of (x - s) w(x) dx, then e_x x (that vector)
    lever = -np.outer(0.5 * s ** 2, w0) - np.outer(s ** 3 / 6.0, k)
    M = np.stack([np.zeros_like(s), -lever[:, 2], lever[:, 1]], axis=1)
    for si, fi, mi in zip(beam.stations_m, beam.forces_n, beam.moments_nm):
        on = (si <= s + eps) if include_equal else (si < s - eps)
        on = on.astype(float)
        F += np.outer(on, fi)
        r = si - s                      # lever along x: (r, 0, 0) x f = (0, -r f_z, r f_y)
        cross = np.stack([np.zeros_like(s), -r * fi[2], r * fi[1]], axis=1)
        M += on[:, None] * (mi + cross)
    return F, M


def sample_grid(length_m, stations_m, n_points=201):
    """Return a grid on [0, L] with each load station sampled on both sides (eps apart)."""
    eps = 1e-9 * length_m
    extra = []
    for si in stations_m:
        extra += [si - eps, si + eps]
    grid = np.linspace(0.0, length_m, n_points)
    return np.unique(np.clip(np.concatenate([grid, extra]), 0.0, length_m))


def internal_loads(beam: BeamLoads, n_points=201, s_m=None) -> InternalLoads:
    """
    Compute the internal loads on a grid of s.

    The grid of s defaults to `sample_grid` of the beam's own stations.
    """
    s = sample_grid(beam.length_m, beam.stations_m, n_points) if s_m is None \
        else np.asarray(s_m, dtype=float)
    F, M = _cumulative(beam, s, 0.0, include_equal=True)
    F, M = -F, -M
    return InternalLoads(s_m=s, axial_n=F[:, 0], shear_n=F[:, 1:], torsion_nm=M[:, 0],
                         bending_nm=M[:, 1:])


@dataclass(frozen=True)
class StressResult:
    normal_pa: float           # max |N|/A + bending at the outer fibre
    shear_pa: float            # max transverse shear (neutral axis) + torsion
    combined_pa: float         # conservative von Mises sqrt(sigma^2 + 3 tau^2), both maxima
    axial_n: float             # N at the section of largest normal stress (tension > 0)
    max_compression_n: float   # largest compressive axial force (>= 0)
    max_bending_nm: float
    max_shear_n: float
    s_at_max_m: float


def stresses(loads: InternalLoads, section) -> StressResult:
    A = section.area_m2
    sig = np.abs(loads.axial_n) / A + section.bending_stress_pa(loads.bending_nm[:, 0],
                                                                loads.bending_nm[:, 1])
    V = np.hypot(loads.shear_n[:, 0], loads.shear_n[:, 1])
    tau = section.shear_factor * V / A + section.torsion_stress_pa(loads.torsion_nm)
    i = int(np.argmax(sig))
    smax, tmax = float(sig[i]), float(np.max(tau))
    return StressResult(
        normal_pa=smax, shear_pa=tmax, combined_pa=math.sqrt(smax ** 2 + 3.0 * tmax ** 2),
        axial_n=float(loads.axial_n[i]),
        max_compression_n=float(max(0.0, -np.min(loads.axial_n))),
        max_bending_nm=float(np.max(np.hypot(loads.bending_nm[:, 0], loads.bending_nm[:, 1]))),
        max_shear_n=float(np.max(V)), s_at_max_m=float(loads.s_m[i]))


def bending_deflection_integral(loads_a: InternalLoads, loads_b: InternalLoads, section,
                                youngs_modulus_pa) -> Tuple[float, float]:
    """
    Compute the unit-load (virtual work) integrals over one beam.

    Return the (bending, axial) parts of
    ``int M_a M_b / (E I) ds + int N_a N_b / (E A) ds``. Both loads on the same grid; batches
    of loads (`batch_internal_loads`) give arrays (N,).
    """
    if loads_a.s_m.shape != loads_b.s_m.shape or not np.allclose(loads_a.s_m, loads_b.s_m):
        raise ValueError('loads_a, loads_b: internal loads must be sampled on the same grid')
    s = loads_a.s_m
    EI = youngs_modulus_pa * section.second_moment_m4
    EA = youngs_modulus_pa * section.area_m2
    mm = np.sum(loads_a.bending_nm * loads_b.bending_nm, axis=-1) / EI
    nn = loads_a.axial_n * loads_b.axial_n / EA
    bend, axial = np.trapezoid(mm, s, axis=-1), np.trapezoid(nn, s, axis=-1)
    if np.ndim(bend) == 0:
        return float(bend), float(axial)
    return bend, axial


@dataclass(frozen=True)
class BatchBeam:
    """
    The same beam under N load sets (stations shared).

    Forces/moments (N, k, 3), distributed loads per metre at the two ends (N, 3), local frame.
    """

    length_m: float
    stations_m: np.ndarray
    forces_n: np.ndarray
    moments_nm: np.ndarray
    w0_n_m: np.ndarray
    w1_n_m: np.ndarray

    def part(self, rows) -> 'BatchBeam':
        """Return the load sets `rows` (a slice or index array) as a BatchBeam."""
        return BatchBeam(self.length_m, self.stations_m, self.forces_n[rows],
                         self.moments_nm[rows], self.w0_n_m[rows], self.w1_n_m[rows])

    def beam(self, i) -> BeamLoads:
        b = BeamLoads(length_m=self.length_m)
        for k, s in enumerate(self.stations_m):
            b.add_point(float(s), self.forces_n[i, k], self.moments_nm[i, k])
        b.add_linear(self.w0_n_m[i], self.w1_n_m[i])
        return b


def batch_internal_loads(batch: BatchBeam, s_m) -> InternalLoads:
    """
    Compute the internal loads of N load sets on one grid of s (same formulas as internal_loads).

    Returns InternalLoads whose arrays carry the load sets first: axial (N, n), shear (N, n, 2),
    torsion (N, n), bending (N, n, 2). Every component is a linear combination of the basis
    functions s, s^2/2, s^3/6, H(s - s_i), s H(s - s_i) of the grid (H: load i on [0, s]), so
    the whole batch is one matrix product (basis (n, b)) x (coefficients (N, b, 6)).
    """
    L = batch.length_m
    s = np.asarray(s_m, dtype=float)
    st = np.asarray(batch.stations_m, dtype=float)
    w0 = batch.w0_n_m
    k = (batch.w1_n_m - w0) / L
    f, m = batch.forces_n, batch.moments_nm          # (N, K, 3)
    on = (st[None, :] <= s[:, None]).astype(float)    # (n, K)
    basis = np.concatenate([s[:, None], (0.5 * s ** 2)[:, None], (s ** 3 / 6.0)[:, None],
                            on, on * s[:, None]], axis=1)
    nk = st.size
    coef = np.zeros((w0.shape[0], 3 + 2 * nk, 6))
    coef[:, 0, :3] = w0                                # F = s w0 + s^2/2 k + sum on f
    coef[:, 1, :3] = k
    coef[:, 3:3 + nk, :3] = f
    coef[:, 3:3 + nk, 3] = m[..., 0]                   # M_x = sum on m_x
    coef[:, 1, 4] = w0[:, 2]                           # M_y = -lever_z + sum on (m_y - r f_z)
    coef[:, 2, 4] = k[:, 2]
    coef[:, 3:3 + nk, 4] = m[..., 1] - st[None, :] * f[..., 2]
    coef[:, 3 + nk:, 4] = f[..., 2]
    coef[:, 1, 5] = -w0[:, 1]                          # M_z = lever_y + sum on (m_z + r f_y)
    coef[:, 2, 5] = -k[:, 1]
    coef[:, 3:3 + nk, 5] = m[..., 2] + st[None, :] * f[..., 1]
    coef[:, 3 + nk:, 5] = -f[..., 1]
    out = -np.matmul(basis[None, :, :], coef)          # (N, n, 6), internal = -(loads on [0, s])
    return InternalLoads(s_m=s, axial_n=out[..., 0], shear_n=out[..., 1:3],
                         torsion_nm=out[..., 3], bending_nm=out[..., 4:6])


def batch_stresses(batch: BatchBeam, section, n_points=61):
    """
    Compute the largest stresses and compression over the beam, per load set.

    Per load set: (largest normal stress, largest shear stress, largest compression N)
    over the beam, arrays (N,). Same formulas as `internal_loads` + `stresses`.
    """
    grid = sample_grid(batch.length_m, list(batch.stations_m), n_points)
    A = section.area_m2
    n = batch.forces_n.shape[0]
    sig_max, tau_max, comp = np.empty(n), np.empty(n), np.empty(n)
    for i0 in range(0, n, BATCH_CHUNK):           # chunks: the temporaries stay in cache
        part = slice(i0, min(n, i0 + BATCH_CHUNK))
        il = batch_internal_loads(batch.part(part), grid)
        N = il.axial_n
        sig = section.bending_stress_pa(il.bending_nm[..., 0], il.bending_nm[..., 1])
        sig += np.abs(N) / A
        tau = section.torsion_stress_pa(il.torsion_nm)
        tau += (section.shear_factor / A) * np.hypot(il.shear_n[..., 0], il.shear_n[..., 1])
        sig_max[part], tau_max[part] = sig.max(axis=1), tau.max(axis=1)
        comp[part] = np.maximum(0.0, -N.min(axis=1))
    return sig_max, tau_max, comp
