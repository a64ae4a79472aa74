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

from .beam import bending_deflection_integral, internal_loads, sample_grid
from .loads import ArmDesign, BODIES, LoopLoads, solve_loop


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


def tool_deflection(design: ArmDesign, theta2, theta5, loads: LoopLoads,
                    n_points=401) -> Deflection:
    real = solve_loop(design, theta2, theta5, loads)
    T = real.pose.points['T']
    E = design.material.youngs_modulus_pa
    bending = {b: np.zeros(2) for b in BODIES}
    axial = {b: np.zeros(2) for b in BODIES}
    for k, e in enumerate((np.array([1.0, 0.0]), np.array([0.0, 1.0]))):
        unit = LoopLoads(gravity_m_s2=loads.gravity_m_s2, own_weight=False, payload_kg=0.0,
                         include_wrist_mass=False, point_forces=[('body3', T, e)])
        usol = solve_loop(design, theta2, theta5, unit)
        for b in BODIES:
            grid = sample_grid(design.length_m(b), real.beams[b].stations_m
                               + usol.beams[b].stations_m, n_points)
            mb, na = bending_deflection_integral(internal_loads(real.beams[b], s_m=grid),
                                                 internal_loads(usol.beams[b], s_m=grid),
                                                 design.sections[b], E)
            bending[b][k] = mb
            axial[b][k] = na
    total = sum(bending.values()) + sum(axial.values())
    return Deflection(total_u_m=float(total[0]), total_w_m=float(total[1]),
                      bending_m=bending, axial_m=axial)
