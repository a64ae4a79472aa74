"""
Tool-point deflection from the bending (and stretching) of each body, by virtual work.

For the statically determinate loop (loads.py), the displacement of the tool point in a
direction e under the real loads is ``delta = sum_bodies int (M m / E I + N n / E A) ds``
where (M, N) are the internal loads of the real case and (m, n) those of a unit force along e
at the tool (no weights). Motors and gears are taken as rigid. Each body's share is reported
separately, bending and axial apart. Checked in test_sizing_deflection.py against the textbook
cantilever P L^3 / (3 E I) and overhanging beam P a^2 (l + a) / (3 E I).
"""

from dataclasses import dataclass
from typing import Dict

import numpy as np

from .beam import batch_internal_loads, bending_deflection_integral, sample_grid
from .loads import ArmDesign, BODIES, LoopLoads, solve_loops


@dataclass(frozen=True)
class Deflection:
    """Tool displacement (m) in the arm plane: u horizontal (away from the base), w up."""

    total_u_m: float
    total_w_m: float
    bending_m: Dict[str, np.ndarray]   # per body, (u, w) from bending
    axial_m: Dict[str, np.ndarray]     # per body, (u, w) from stretching

    @property
    def magnitude_m(self):
        return float(np.hypot(self.total_u_m, self.total_w_m))


@dataclass(frozen=True)
class Deflections:
    """Tool displacements of P poses (`tool_deflections`): arrays (P, 2) in (u, w)."""

    total_m: np.ndarray
    bending_m: Dict[str, np.ndarray]
    axial_m: Dict[str, np.ndarray]

    @property
    def magnitude_m(self):
        return np.hypot(self.total_m[:, 0], self.total_m[:, 1])

    def pose(self, i) -> Deflection:
        return Deflection(total_u_m=float(self.total_m[i, 0]),
                          total_w_m=float(self.total_m[i, 1]),
                          bending_m={b: v[i].copy() for b, v in self.bending_m.items()},
                          axial_m={b: v[i].copy() for b, v in self.axial_m.items()})


def tool_deflections(design: ArmDesign, theta2, theta5, loads: LoopLoads,
                     n_points=401) -> Deflections:
    """Tool deflection in P poses at once (theta2, theta5 arrays (P,)): see the module doc."""
    real = solve_loops(design, theta2, theta5, loads)
    T = real.points['T']
    E = design.material.youngs_modulus_pa
    n = T.shape[0]
    bending = {b: np.zeros((n, 2)) for b in BODIES}
    axial = {b: np.zeros((n, 2)) for b in BODIES}
    for k, e in enumerate((np.array([1.0, 0.0]), np.array([0.0, 1.0]))):
        unit = LoopLoads(gravity_m_s2=loads.gravity_m_s2, own_weight=False, payload_kg=0.0,
                         include_wrist_mass=False, point_forces=[('body3', T, e)])
        usol = solve_loops(design, theta2, theta5, unit)
        for b in BODIES:
            rb, ub = real.beams[b], usol.beams[b]
            grid = sample_grid(design.length_m(b), list(rb.stations_m) + list(ub.stations_m),
                               n_points)
            mb, na = bending_deflection_integral(batch_internal_loads(rb, grid),
                                                 batch_internal_loads(ub, grid),
                                                 design.sections[b], E)
            bending[b][:, k] = mb
            axial[b][:, k] = na
    total = sum(bending.values()) + sum(axial.values())
    return Deflections(total_m=total, bending_m=bending, axial_m=axial)


def tool_deflection(design: ArmDesign, theta2, theta5, loads: LoopLoads,
                    n_points=401) -> Deflection:
    """Tool deflection in one pose (`tool_deflections` with P = 1)."""
    return tool_deflections(design, [float(theta2)], [float(theta5)], loads, n_points).pose(0)
