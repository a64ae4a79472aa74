"""
The thesis's §4.5–4.6 figures beside our recomputation (docs/seed-errata.md, Chapter 4).

The thesis's printed inputs and results are kept here as a fixed reference document (they are
what is being checked, not the robot's data: the robot's sections are in ``design:``). The
recomputation uses the thesis load case: 1 kg payload at the wrist and the tubes' own
weights, no wrist motor, arm at home (upper arm and coupler vertical, forearm and crank
horizontal), g = 9.81.
"""

from dataclasses import dataclass
import math

import numpy as np

from .beam import internal_loads, stresses
from .loads import ArmDesign, LoopLoads, solve_loop
from .sections import RoundTube, SquareTube
from .strength import Allowables, minimum_outer_size
from ..inertia import Material

G = 9.81            # m/s^2: the thesis's own value (its data, not the robot's gravity)
HOME = (-math.pi / 2, -math.pi)
THESIS_SECTIONS = {'body3': RoundTube(0.064, 0.060), 'body6': SquareTube(0.026, 0.020),
                   'body2': SquareTube(0.074, 0.070), 'body5': SquareTube(0.014, 0.010)}
THESIS_MATERIAL = Material('aluminium (thesis)', 2700.0, 70e9, 250e6)


def thesis_design():
    return ArmDesign(0.4, 0.2, 0.4, dict(THESIS_SECTIONS), THESIS_MATERIAL)


@dataclass(frozen=True)
class Row:
    quantity: str
    equation: str
    thesis: str
    ours: float
    unit: str
    status: str         # 'verified' or 'corrected'
    note: str


def comparison(safety_factor=2.0, k_factors=None):
    k_factors = k_factors or {'body2': 2.0, 'body6': 1.0}
    d = thesis_design()
    loads = LoopLoads(gravity_m_s2=G, own_weight=True, payload_kg=1.0,
                      include_wrist_mass=False)
    sol = solve_loop(d, *HOME, loads)
    R2 = float(sol.pin_forces_n['F23'][1])
    R1 = float(-sol.pin_forces_n['F63'][1])
    il3 = internal_loads(sol.beams['body3'], 801)
    s3 = d.sections['body3']
    A3 = s3.area_m2
    M3 = float(np.max(np.abs(il3.bending_nm[:, 1])))
    st3 = stresses(il3, s3)
    rear = il3.s_m < 0.2 - 1e-6
    front = il3.s_m > 0.2 + 1e-6
    V1 = float(np.max(np.abs(il3.shear_n[rear, 0])))
    V2 = float(np.max(np.abs(il3.shear_n[front, 0])))
    allow = Allowables.from_yield(250e6, safety_factor)
    mins = {b: minimum_outer_size(d, b, d.sections[b].inner_m, *HOME, loads, safety_factor,
                                  k_factors) for b in ('body3', 'body6', 'body2', 'body5')}
    il5 = internal_loads(sol.beams['body5'], 801)
    s5 = d.sections['body5']
    st5 = stresses(il5, s5)
    mass = {b: d.tube_mass_kg(b) for b in THESIS_SECTIONS}
    rows = [
        Row('own weight of body 3, P3', '4.5', 'formula has pi twice', mass['body3'] * G,
            'N', 'corrected', 'P3 = rho g pi (D^2 - d^2)/4 (L1 + L2): one pi, not two'),
        Row('elbow reaction R2 (compression of body 2)', '4.3', '(not printed)', R2, 'N',
            'verified', 'R2 = (P3/2 + P)(L1 + L2)/L1; moments taken about the rear end a, '
            'not b as printed'),
        Row('coupler reaction R1 (traction of body 6)', '4.4, 4.18', '(not printed)', R1,
            'N', 'verified', 'R1 = R2 - P3 - P'),
        Row('body 3 minimum outer diameter (d = 60 mm)', '4.34', '0.06002 m',
            mins['body3'], 'm', 'verified', 'a wall of 11 um: strength never governs'),
        Row('body 3 largest bending moment', '4.9', 'M1f = 4.473, M2f = 8.544 "N/m"', M3,
            'N.m', 'corrected', 'one maximum, at the elbow, equal from both sides: '
            'P L2 + q L2^2/2 = R1 L1 + q L1^2/2; unit N.m'),
        Row('body 3 bending stress (D = 64 mm)', '4.10, 4.35', '1.459e6 Pa',
            M3 * s3.outer_fibre_m / s3.second_moment_m4, 'Pa', 'corrected',
            'sigma = M (D/2) / I with the corrected M'),
        Row('allowable normal stress sigma_e/Fs', '4.35', '1.25e7 Pa', allow.normal_pa, 'Pa',
            'corrected', '250 MPa / 2 = 125 MPa'),
        Row('allowable shear sigma_e/(sqrt(3) Fs)', '4.36', '7.2169e7 Pa', allow.shear_pa,
            'Pa', 'verified', ''),
        Row('body 3 shear, rear span (mean T/S)', '4.14-4.15', 'tau1 = 1.5033 Pa', V1 / A3,
            'Pa', 'corrected', f'T1 = R1 + q L1 = {V1:.2f} N; the true maximum at the '
            f'neutral axis is {s3.shear_factor:.2f} x the mean (thin tube ~2)'),
        Row('body 3 shear, front span (mean T/S)', '4.17', 'tau2 = 43936 Pa', V2 / A3, 'Pa',
            'corrected', f'T2 = P + q L2 = {V2:.2f} N (largest at the elbow, not at x = L2)'),
        Row('body 3 largest shear stress (neutral axis)', '-', '-', st3.shear_pa, 'Pa',
            'corrected', 'k V / A with k = 4/3 (R^2 + R r + r^2)/(R^2 + r^2)'),
        Row('body 6 minimum outer side (b = 20 mm)', '4.37', '0.020005 m', mins['body6'], 'm',
            'verified', ''),
        Row('body 6 traction stress (a = 26 mm)', '4.19', '(not printed)',
            R1 / d.sections['body6'].area_m2, 'Pa', 'verified', 'sigma = R1/(a^2 - b^2)'),
        Row('body 2 minimum outer side (b = 70 mm)', '4.38', '0.070001 m', mins['body2'], 'm',
            'corrected', 'a^2 >= b^2 + (R2 + P2) Fs / sigma_e; the printed value is this '
            'without Fs (70.0011 mm)'),
        Row('body 2 compression stress (a = 74 mm)', '4.23',
            '(not printed)', (R2 + mass['body2'] * G) / d.sections['body2'].area_m2, 'Pa',
            'verified', 'sigma = (R2 + P2)/(a^2 - b^2)'),
        Row('body 5 minimum outer side (b = 10 mm)', '4.39', '0.01 m', mins['body5'], 'm',
            'corrected', '4.39 mixes a force with a moment; bending moment at the motor '
            'shaft is (R1 - P6) d3 - q d3^2/2 with c = a/2 (4.27 uses a/sqrt(2), the corner '
            'of a tube bent about its diagonal)'),
        Row('body 5 bending stress (a = 14 mm)', '4.27', '(not printed)', st5.normal_pa,
            'Pa', 'corrected', 'crank loaded by the coupler tension minus the coupler weight'),
        Row('body 5 shear (mean R1/S)', '4.32', '3.3592e5 Pa', R1 / s5.area_m2, 'Pa',
            'corrected', f'with R1; the crank actually carries R1 - P6; largest shear '
            f'{st5.shear_pa:.4g} Pa'),
        Row('mass of body 3', '§4.6', '0.631 kg', mass['body3'], 'kg', 'verified', ''),
        Row('mass of body 6', '§4.6', '0.298 kg', mass['body6'], 'kg', 'verified', ''),
        Row('mass of body 2', '§4.6', '0.622 kg', mass['body2'], 'kg', 'verified', ''),
        Row('mass of body 5', '§4.6', '0.251 kg', mass['body5'], 'kg', 'corrected',
            'rho L1 (a^2 - b^2) = 2700 x 0.2 x 9.6e-5'),
        Row('quintic peak velocity / acceleration', '4.46-4.47',
            '|tau_jmax| = 15|D|/(8 tf), 10|D|/(sqrt(3) tf^2)', 15.0 / 8.0, '-', 'corrected',
            'these are the peak joint velocity and acceleration (not torques); coefficients '
            'verified (15/8 and 10/sqrt(3) = 5.774)'),
    ]
    return rows
