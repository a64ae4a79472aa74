"""
Static loads in the arm plane: the four bodies of the parallelogram, solved as a frame.

With motors 2 and 5 locked, the loop (bodies 2, 3, 5, 6; pins at O3, at the rear end R of body
3, at the crank tip C; both motors clamping their body at O2) is statically determinate:
12 unknowns (base forces and motor moments on bodies 2 and 5, three pin forces), 12 equations
(3 per body). This generalises the thesis's §4.4 free-body diagrams (drawn at home only) to any
pose and any load, and gives each body's beam loads for the strength and deflection checks.

Arm-plane coordinates: u horizontal (the radial direction rho), w vertical up; gravity
(0, -g). Directions (config/parabot.yaml comments, verified in geometry tests):
body 2 e2 = (cos t2, -sin t2), crank body 5 e5 = (cos t5, -sin t5), forearm body 3 e3 = -e5,
coupler body 6 parallel to body 2. Points: O2 = 0, O3 = d2 e2, C = d3 e5, R = O3 + d3 e5,
wrist W = O3 + d4 e3, tool T = O3 + (d4 + tool_z) e3.

Positive joint angles turn clockwise in (u, w), so a motor torque in joint convention is minus
the counter-clockwise moment the motor applies to its body. Checked against the virtual work
of gravity (tau = dU/dq) in test_sizing_strength.py.
"""

from dataclasses import dataclass, field
import math
from typing import Dict, Sequence, Tuple

import numpy as np

from .beam import BatchBeam, BeamLoads
from ..inertia import Material

BODIES = ('body2', 'body3', 'body5', 'body6')


@dataclass(frozen=True)
class ArmDesign:
    """What the sizing needs of the arm: lengths, tube sections, material, wrist mass."""

    d2_m: float
    d3_m: float
    d4_m: float
    sections: Dict[str, object]          # body2, body3, body5, body6 -> RoundTube/SquareTube
    material: Material
    wrist_mass_kg: float = 0.0           # wrist motor (joint 4) etc. at the wrist end of body 3
    tool_z_m: float = 0.0                # tool point beyond the wrist, along the forearm

    def length_m(self, body):
        return {'body2': self.d2_m, 'body3': self.d3_m + self.d4_m, 'body5': self.d3_m,
                'body6': self.d2_m}[body]

    def tube_mass_kg(self, body):
        return self.material.density_kg_m3 * self.sections[body].area_m2 * self.length_m(body)

    @property
    def moving_tube_mass_kg(self):
        return sum(self.tube_mass_kg(b) for b in BODIES)

    def replace(self, **changes):
        fields = {'d2_m': self.d2_m, 'd3_m': self.d3_m, 'd4_m': self.d4_m,
                  'sections': dict(self.sections), 'material': self.material,
                  'wrist_mass_kg': self.wrist_mass_kg, 'tool_z_m': self.tool_z_m}
        fields.update(changes)
        return ArmDesign(**fields)


@dataclass(frozen=True)
class PlanePose:
    """Points and body directions of the loop in the arm plane for (theta2, theta5)."""

    points: Dict[str, np.ndarray]
    axes: Dict[str, np.ndarray]          # unit vector along each body, start -> end
    starts: Dict[str, np.ndarray]


def plane_pose(design: ArmDesign, theta2, theta5) -> PlanePose:
    e2 = np.array([math.cos(theta2), -math.sin(theta2)])
    e5 = np.array([math.cos(theta5), -math.sin(theta5)])
    e3 = -e5
    O2 = np.zeros(2)
    O3 = design.d2_m * e2
    C = design.d3_m * e5
    R = O3 + design.d3_m * e5
    W = O3 + design.d4_m * e3
    T = O3 + (design.d4_m + design.tool_z_m) * e3
    points = {'O2': O2, 'O3': O3, 'C': C, 'R': R, 'W': W, 'T': T}
    axes = {'body2': e2, 'body3': e3, 'body5': e5, 'body6': e2}
    starts = {'body2': O2, 'body3': R, 'body5': O2, 'body6': C}
    return PlanePose(points=points, axes=axes, starts=starts)


@dataclass
class LoopLoads:
    """
    External loads on the loop, in the arm plane (u, w).

    gravity_m_s2 (> 0, acting along -w) has no default: the robot's is
    config.gravity_m_s2(desc), the thesis's own load case thesis.G.
    """

    gravity_m_s2: float
    own_weight: bool = True
    payload_kg: float = 0.0
    include_wrist_mass: bool = True
    point_forces: list = field(default_factory=list)   # (body, point (2,), force (2,))


@dataclass(frozen=True)
class LoopSolution:
    pose: PlanePose
    pin_forces_n: Dict[str, np.ndarray]   # F23 (on 3 from 2 at O3), F63 (on 3 from 6 at R),
    #                                       F56 (on 6 from 5 at C), B2, B5 (base on 2, on 5)
    motor_moment_ccw_nm: Dict[str, float]  # on body 2 and body 5 by motors 2 and 5
    beams: Dict[str, BeamLoads]

    @property
    def tau2_nm(self):
        return -self.motor_moment_ccw_nm['body2']

    @property
    def tau5_nm(self):
        return -self.motor_moment_ccw_nm['body5']


def _cross(r, f):
    return r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]


@dataclass(frozen=True)
class LoopBatch:
    """
    The loop solved in P poses at once (`solve_loops`).

    pin_forces_n: name -> (P, 2); motor_moment_ccw_nm: body -> (P,); beams: body -> BatchBeam
    (stations shared by all poses: the load points are fixed on the bodies).
    """

    points: Dict[str, np.ndarray]          # (P, 2) each
    axes: Dict[str, np.ndarray]
    starts: Dict[str, np.ndarray]
    pin_forces_n: Dict[str, np.ndarray]
    motor_moment_ccw_nm: Dict[str, np.ndarray]
    beams: Dict[str, BatchBeam]

    @property
    def tau2_nm(self):
        return -self.motor_moment_ccw_nm['body2']

    @property
    def tau5_nm(self):
        return -self.motor_moment_ccw_nm['body5']


def _plane_points(design: ArmDesign, theta2, theta5):
    """Points, axes and body starts of the loop for arrays of poses, each (P, 2)."""
    t2, t5 = np.atleast_1d(np.asarray(theta2, dtype=float)), \
        np.atleast_1d(np.asarray(theta5, dtype=float))
    e2 = np.stack([np.cos(t2), -np.sin(t2)], axis=-1)
    e5 = np.stack([np.cos(t5), -np.sin(t5)], axis=-1)
    e3 = -e5
    O2 = np.zeros_like(e2)
    O3 = design.d2_m * e2
    C = design.d3_m * e5
    R = O3 + design.d3_m * e5
    W = O3 + design.d4_m * e3
    T = O3 + (design.d4_m + design.tool_z_m) * e3
    points = {'O2': O2, 'O3': O3, 'C': C, 'R': R, 'W': W, 'T': T}
    axes = {'body2': e2, 'body3': e3, 'body5': e5, 'body6': e2}
    starts = {'body2': O2, 'body3': R, 'body5': O2, 'body6': C}
    return points, axes, starts


def solve_loops(design: ArmDesign, theta2, theta5, loads: LoopLoads) -> LoopBatch:
    """
    Solve the loop statics in P poses at once (theta2, theta5 arrays (P,)).

    The 12 x 12 system of the module doc per pose, solved as one batch; each body's loads come
    as a BatchBeam. A point force of ``loads.point_forces`` may give its point as (2,) or per
    pose (P, 2).
    """
    P, axes, starts = _plane_points(design, theta2, theta5)
    n = P['O2'].shape[0]
    g = np.array([0.0, -loads.gravity_m_s2])
    known = {b: [] for b in BODIES}
    dist = {b: np.zeros(2) for b in BODIES}
    if loads.own_weight:
        for b in BODIES:
            mu = design.material.density_kg_m3 * design.sections[b].area_m2
            dist[b] = mu * g
            mid = starts[b] + 0.5 * design.length_m(b) * axes[b]
            known[b].append((mid, np.broadcast_to(mu * design.length_m(b) * g, (n, 2))))
    if loads.payload_kg:
        known['body3'].append((P['T'], np.broadcast_to(loads.payload_kg * g, (n, 2))))
    if loads.include_wrist_mass and design.wrist_mass_kg:
        known['body3'].append((P['W'], np.broadcast_to(design.wrist_mass_kg * g, (n, 2))))
    for body, point, force in loads.point_forces:
        known[body].append((np.broadcast_to(np.asarray(point, dtype=float), (n, 2)),
                            np.broadcast_to(np.asarray(force, dtype=float), (n, 2))))

    # unknowns: B2 (0,1) M2 (2) B5 (3,4) M5 (5) F23 (6,7) F63 (8,9) F56 (10,11)
    # per body: (unknown force index, sign, application point), moment unknowns, reference
    layout = {
        'body2': ([(0, 1.0, P['O2']), (6, -1.0, P['O3'])], [2], P['O2']),
        'body3': ([(6, 1.0, P['O3']), (8, 1.0, P['R'])], [], P['O3']),
        'body6': ([(8, -1.0, P['R']), (10, 1.0, P['C'])], [], P['C']),
        'body5': ([(3, 1.0, P['O2']), (10, -1.0, P['C'])], [5], P['O2']),
    }
    A = np.zeros((n, 12, 12))
    rhs = np.zeros((n, 12))
    for k, body in enumerate(('body2', 'body3', 'body6', 'body5')):
        forces, moments, ref = layout[body]
        row = 3 * k
        for idx, sign, point in forces:
            A[:, row, idx] += sign
            A[:, row + 1, idx + 1] += sign
            r = point - ref
            A[:, row + 2, idx] += sign * -r[:, 1]
            A[:, row + 2, idx + 1] += sign * r[:, 0]
        for idx in moments:
            A[:, row + 2, idx] += 1.0
        for point, force in known[body]:
            rhs[:, row:row + 2] -= force
            rhs[:, row + 2] -= _cross(point - ref, force)
    x = np.linalg.solve(A, rhs[..., None])[..., 0]
    pins = {'B2': x[:, 0:2], 'B5': x[:, 3:5], 'F23': x[:, 6:8], 'F63': x[:, 8:10],
            'F56': x[:, 10:12]}
    moments = {'body2': x[:, 2], 'body5': x[:, 5]}

    # beam loads in each body's local frame (x along the body, y = x turned +90 deg in the
    # plane, z out of the plane)
    applied = {
        'body2': [(P['O2'], pins['B2']), (P['O3'], -pins['F23'])],
        'body3': [(P['O3'], pins['F23']), (P['R'], pins['F63'])],
        'body6': [(P['R'], -pins['F63']), (P['C'], pins['F56'])],
        'body5': [(P['O2'], pins['B5']), (P['C'], -pins['F56'])],
    }
    beams = {}
    for b in BODIES:
        ex = axes[b]
        ey = np.stack([-ex[:, 1], ex[:, 0]], axis=-1)
        L = design.length_m(b)
        stations, forces, mom = [], [], []
        pts = applied[b] + known[b][(1 if loads.own_weight else 0):]
        for point, force in pts:
            s = float(np.sum((point[0] - starts[b][0]) * ex[0]))
            off = 0.0
            if s > L:                       # tool point beyond the tube: carry it to the end
                off, s = s - L, L
            if not -1e-12 <= s <= L + 1e-12:
                raise ValueError(f's_m: station {s!r} outside the beam [0, {L!r}]')
            fx, fy = np.sum(force * ex, axis=1), np.sum(force * ey, axis=1)
            stations.append(min(max(s, 0.0), L))
            forces.append(np.stack([fx, fy, np.zeros(n)], axis=-1))
            mom.append(np.stack([np.zeros(n), np.zeros(n), off * fy], axis=-1))
        if b in moments:
            stations.append(0.0)
            forces.append(np.zeros((n, 3)))
            mom.append(np.stack([np.zeros(n), np.zeros(n), moments[b]], axis=-1))
        w = dist[b]
        w_local = np.stack([ex @ w, ey @ w, np.zeros(n)], axis=-1)
        beams[b] = BatchBeam(length_m=L, stations_m=np.array(stations),
                             forces_n=np.stack(forces, axis=1), moments_nm=np.stack(mom, axis=1),
                             w0_n_m=w_local, w1_n_m=w_local)
    return LoopBatch(points=P, axes=axes, starts=starts, pin_forces_n=pins,
                     motor_moment_ccw_nm=moments, beams=beams)


def solve_loop(design: ArmDesign, theta2, theta5, loads: LoopLoads) -> LoopSolution:
    """Solve the loop statics in one pose (`solve_loops` with P = 1)."""
    batch = solve_loops(design, [float(theta2)], [float(theta5)], loads)
    pose = plane_pose(design, theta2, theta5)
    return LoopSolution(pose=pose, pin_forces_n={k: v[0] for k, v in batch.pin_forces_n.items()},
                        motor_moment_ccw_nm={k: float(v[0]) for k, v in
                                             batch.motor_moment_ccw_nm.items()},
                        beams={b: batch.beams[b].beam(0) for b in BODIES})


def potential_energy_j(design: ArmDesign, theta2, theta5, loads: LoopLoads) -> float:
    """Gravity potential of the loop (for the virtual-work check of the static torques)."""
    pose = plane_pose(design, theta2, theta5)
    g = loads.gravity_m_s2
    U = 0.0
    if loads.own_weight:
        for b in BODIES:
            mid = pose.starts[b] + 0.5 * design.length_m(b) * pose.axes[b]
            U += design.tube_mass_kg(b) * g * mid[1]
    U += loads.payload_kg * g * pose.points['T'][1]
    if loads.include_wrist_mass:
        U += design.wrist_mass_kg * g * pose.points['W'][1]
    return U


def pose_grid(limits2: Tuple[float, float], limits5: Tuple[float, float],
              psi_range: Tuple[float, float], n=13) -> Sequence[Tuple[float, float]]:
    """
    Return the poses of an n x n joint grid where the parallelogram angle is allowed.

    (theta2, theta5) on an n x n grid of the joint box, kept where the parallelogram angle
    psi = theta2 - theta5 is within its allowed range.
    """
    out = []
    for t2 in np.linspace(*limits2, n):
        for t5 in np.linspace(*limits5, n):
            if psi_range[0] - 1e-12 <= t2 - t5 <= psi_range[1] + 1e-12:
                out.append((float(t2), float(t5)))
    return out
