"""
Strength checks per body (thesis §4.4–4.6, recomputed and generalised).

Allowables with the safety factor Fs (thesis §4.5: Fs = 2): normal stress sigma_e / Fs, shear
sigma_e / (sqrt(3) Fs) (von Mises in pure shear, thesis 4.16). A body passes when
- the largest normal stress |N|/A + M c / I <= sigma_e / Fs,
- the largest shear stress k V / A + torsion <= sigma_e / (sqrt(3) Fs),
- the conservative combination sqrt(sigma^2 + 3 tau^2) of both maxima <= sigma_e / Fs,
- a compressed bar does not buckle: Fs P <= P_cr (buckling.py).
``utilisation`` is the largest of these ratios (<= 1 passes); the margin is 1/utilisation - 1.

The thesis's own minimum-section method (fix the inner size, find the smallest outer size) is
`minimum_outer_size`; the thesis's figures are compared in report.py and docs/seed-errata.md.
"""

from dataclasses import dataclass
import math
from typing import Dict

import numpy as np

from .beam import batch_stresses, internal_loads, stresses, StressResult
from .buckling import buckling_utilisation, euler_critical_load_n
from .loads import ArmDesign, BODIES, LoopLoads, solve_loop, solve_loops
from .sections import make_section


@dataclass(frozen=True)
class Allowables:
    normal_pa: float
    shear_pa: float

    @classmethod
    def from_yield(cls, yield_strength_pa, safety_factor):
        return cls(normal_pa=yield_strength_pa / safety_factor,
                   shear_pa=yield_strength_pa / (math.sqrt(3.0) * safety_factor))


@dataclass(frozen=True)
class BodyCheck:
    body: str
    stress: StressResult
    normal_ratio: float
    shear_ratio: float
    combined_ratio: float
    buckling_ratio: float
    critical_load_n: float        # Euler P_cr (N) of the body as a bar (inf if not a bar)

    @property
    def utilisation(self):
        return max(self.normal_ratio, self.shear_ratio, self.combined_ratio,
                   self.buckling_ratio)

    @property
    def governing(self):
        ratios = {'normal': self.normal_ratio, 'shear': self.shear_ratio,
                  'combined': self.combined_ratio, 'buckling': self.buckling_ratio}
        return max(ratios, key=ratios.get)

    @property
    def margin(self):
        return math.inf if self.utilisation == 0.0 else 1.0 / self.utilisation - 1.0


def check_body(design: ArmDesign, body, stress: StressResult, allow: Allowables,
               safety_factor, k_factors: Dict[str, float]) -> BodyCheck:
    section = design.sections[body]
    E = design.material.youngs_modulus_pa
    L = design.length_m(body)
    k = k_factors.get(body)
    p_cr = math.inf if k is None else euler_critical_load_n(E, section.second_moment_m4, L, k)
    b_ratio = 0.0 if k is None else buckling_utilisation(stress.max_compression_n, section, L,
                                                         E, k, safety_factor)
    return BodyCheck(body=body, stress=stress, normal_ratio=stress.normal_pa / allow.normal_pa,
                     shear_ratio=stress.shear_pa / allow.shear_pa,
                     combined_ratio=stress.combined_pa / allow.normal_pa,
                     buckling_ratio=b_ratio, critical_load_n=p_cr)


def check_beams(design: ArmDesign, beams, safety_factor, k_factors) -> Dict[str, BodyCheck]:
    allow = Allowables.from_yield(design.material.yield_strength_pa, safety_factor)
    return {b: check_body(design, b, stresses(internal_loads(beams[b]), design.sections[b]),
                          allow, safety_factor, k_factors) for b in BODIES}


def check_pose(design: ArmDesign, theta2, theta5, loads: LoopLoads, safety_factor,
               k_factors) -> Dict[str, BodyCheck]:
    """Check the static strength of every body in one pose."""
    sol = solve_loop(design, theta2, theta5, loads)
    return check_beams(design, sol.beams, safety_factor, k_factors)


def batch_ratios(design: ArmDesign, body, batch, allow: Allowables, safety_factor,
                 k_factors, n_points=201):
    """
    Return the utilisation ratios of `body` under N load sets (a BatchBeam), arrays (N,).

    (ratios, (sigma max, tau max, compression)): ratios 'normal', 'shear', 'combined' and, for
    a bar with a buckling factor, 'buckling', the same criteria as check_body, vectorised over
    the load sets; the stresses those come from (batch_stresses).
    """
    sec = design.sections[body]
    sig, tau, comp = batch_stresses(batch, sec, n_points)
    ratios = {'normal': sig / allow.normal_pa, 'shear': tau / allow.shear_pa,
              'combined': np.sqrt(sig ** 2 + 3.0 * tau ** 2) / allow.normal_pa}
    k = k_factors.get(body)
    if k is not None:
        p_cr = euler_critical_load_n(design.material.youngs_modulus_pa, sec.second_moment_m4,
                                     design.length_m(body), k)
        ratios['buckling'] = safety_factor * comp / p_cr
    return ratios, (sig, tau, comp)


def pose_utilisations(design: ArmDesign, theta2, theta5, loads: LoopLoads, safety_factor,
                      k_factors, n_points=201):
    """
    Return each body's static utilisation in P poses at once (check_pose, vectorised).

    ({body: (P,)}, the LoopBatch solved).
    """
    sol = solve_loops(design, theta2, theta5, loads)
    allow = Allowables.from_yield(design.material.yield_strength_pa, safety_factor)
    out = {}
    for b in BODIES:
        ratios, _ = batch_ratios(design, b, sol.beams[b], allow, safety_factor, k_factors,
                                 n_points)
        out[b] = np.max(np.stack(list(ratios.values())), axis=0)
    return out, sol


def worst_checks(checks_list):
    """Per body, the check with the largest utilisation over a list of per-pose checks."""
    worst = {}
    for checks in checks_list:
        for b, c in checks.items():
            if b not in worst or c.utilisation > worst[b].utilisation:
                worst[b] = c
    return worst


def minimum_outer_size(design: ArmDesign, body, inner_m, theta2, theta5, loads: LoopLoads,
                       safety_factor, k_factors, criterion='separate', tol_m=1e-8):
    """
    Return the smallest outer size (m) for which `body` passes in the pose (thesis §4.5).

    The thesis's method (§4.5): with the inner size fixed, the smallest outer size (m) for
    which `body` passes in the given pose, the body's own weight following its section.
    criterion 'separate' checks sigma and tau apart as the thesis does (4.11, 4.16, 4.20,
    4.24); 'all' also applies the combined and buckling criteria.
    """
    kind = design.sections[body].kind

    def ratio(outer):
        d = design.replace(sections={**design.sections,
                                     body: make_section(kind, outer, inner_m)})
        c = check_pose(d, theta2, theta5, loads, safety_factor, k_factors)[body]
        if criterion == 'separate':
            return max(c.normal_ratio, c.shear_ratio)
        return c.utilisation

    lo, hi = inner_m * (1.0 + 1e-9) + 1e-12, max(2.0 * inner_m, inner_m + 0.01)
    while ratio(hi) > 1.0:
        hi *= 2.0
    while hi - lo > tol_m:
        mid = 0.5 * (lo + hi)
        if ratio(mid) > 1.0:
            lo = mid
        else:
            hi = mid
    return hi
