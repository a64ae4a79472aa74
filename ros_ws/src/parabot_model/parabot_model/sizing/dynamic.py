"""
Dynamic loads: demanding trajectories, and each body's beam loads from the dynamic model.

Trajectories (thesis §4.7 and its perspectives): synchronised quintic moves (thesis 4.45,
r = 10 s^3 - 15 s^4 + 6 s^5) between the vertices of the joint2/joint5 region (joint box cut
by the parallelogram range, limits.feasible_polygon: convex, so every straight move stays
inside), each with
the duration at which the governing joint just reaches its velocity or acceleration limit:
peak rd = 15 D / (8 t_f), peak rdd = 10 D / (sqrt(3) t_f^2) (thesis 4.46–4.47, verified in
test_sizing_dynamic.py). Each move once with joints 1 and 4 still, once sweeping their range.

Beam loads of a body at one state: the joint reactions of the dynamic model
(``robot.joint_reactions``: on body j by its antecedent at O_j, frame j; joint 7: on body 3 by
body 6 at O7), minus those on its children, plus the d'Alembert load of its tube
``mu (g - a(s))`` (a(s) affine along a rigid body, from a second difference of the positions
along the motion) and of body 3's point masses at the wrist. What the line-mass model leaves
out (the tubes' cross-section rotary inertia) shows up as the beam's equilibrium residual.
"""

from dataclasses import dataclass
from typing import Dict, List

import numpy as np

from .beam import BatchBeam
from .loads import ArmDesign
from ..description import MOTOR_JOINTS
from ..limits import feasible_polygon
from ..trajectory import quintic_duration_for, quintic_time_law


@dataclass(frozen=True)
class Move:
    name: str
    t_s: np.ndarray
    q: np.ndarray       # (N, 4) motor order
    qd: np.ndarray
    qdd: np.ndarray


def quintic_duration(displacement, velocity_limits, acceleration_limits):
    """Shortest t_f for which no joint exceeds its velocity or acceleration limit."""
    return quintic_duration_for(displacement, velocity_limits, acceleration_limits)


def quintic_move(name, q0, q1, desc, n_samples):
    q0, q1 = np.asarray(q0, dtype=float), np.asarray(q1, dtype=float)
    D = q1 - q0
    vmax = [desc.limits[j].velocity for j in MOTOR_JOINTS]
    amax = [desc.limits[j].acceleration for j in MOTOR_JOINTS]
    tf = quintic_duration(D, vmax, amax)
    t = np.linspace(0.0, tf, n_samples)
    r, rd, rdd = quintic_time_law(t, tf)
    return Move(name, t, q0 + np.outer(r, D), np.outer(rd, D), np.outer(rdd, D))


def demanding_moves(desc, n_samples) -> List[Move]:
    verts = feasible_polygon(desc)
    l1, l4 = desc.limits['joint1'], desc.limits['joint4']
    moves = []
    for i, a in enumerate(verts):
        for k, b in enumerate(verts):
            if i == k:
                continue
            moves.append(quintic_move(f'V{i}->V{k}', (0.0, a[0], a[1], 0.0),
                                      (0.0, b[0], b[1], 0.0), desc, n_samples))
            moves.append(quintic_move(f'V{i}->V{k}+sweep', (l1.lower, a[0], a[1], l4.lower),
                                      (l1.upper, b[0], b[1], l4.upper), desc, n_samples))
    return moves


def _tube_ends(frames, design: ArmDesign):
    """Base-frame tube end points (start, end) and the joint axis, per body; (N, 3) each."""
    o = {j: frames[j][:, :3, 3] for j in (2, 3, 4, 5, 6)}
    y3 = frames[3][:, :3, 1]
    ends = {
        'body2': (o[2], o[3]),
        'body3': (o[3] - design.d3_m * y3, o[3] + design.d4_m * y3),
        'body5': (o[5], o[6]),
        'body6': (o[6], frames['7c'][:, :3, 3]),
    }
    return ends, frames[2][:, :3, 2]


def dynamic_beams(robot, design: ArmDesign, q, qd, qdd, h_s=1e-3) -> Dict[str, BatchBeam]:
    """
    Compute the beam loads of bodies 2, 3, 5, 6 at each of the N states (N, 4).

    They come as one BatchBeam per body (see the module doc); ``.beam(i)`` gives state i as
    BeamLoads.
    """
    q, qd, qdd = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, qd, qdd))
    geo = robot.geometry
    frames = geo.frames(q)
    ends, zax = _tube_ends(frames, design)
    # accelerations of the tube ends by a second difference along the motion
    f_plus = geo.frames(q + h_s * qd + 0.5 * h_s ** 2 * qdd)
    f_minus = geo.frames(q - h_s * qd + 0.5 * h_s ** 2 * qdd)
    e_plus, _ = _tube_ends(f_plus, design)
    e_minus, _ = _tube_ends(f_minus, design)
    acc = {b: tuple((e_plus[b][k] - 2.0 * ends[b][k] + e_minus[b][k]) / h_s ** 2
                    for k in (0, 1)) for b in ends}
    g = np.asarray(robot.description.gravity, dtype=float)
    react = robot.joint_reactions(q, qd, qdd)
    R = {j: frames[j][:, :3, :3] for j in (2, 3, 4, 5, 6)}
    R7 = frames['7c'][:, :3, :3]

    def base(j, vec):
        return np.einsum('nij,nj->ni', R[j], vec)

    f = {j: base(j, react.force[j]) for j in (2, 3, 4, 5, 6)}
    m = {j: base(j, react.moment[j]) for j in (2, 3, 4, 5, 6)}
    f7 = np.einsum('nij,nj->ni', R7, react.force[7])     # on body 3 by body 6, at O7
    o = {j: frames[j][:, :3, 3] for j in (2, 3, 4, 5, 6)}
    o7 = frames['7c'][:, :3, 3]
    # (point, force, moment about the point) per body, base frame
    loads = {
        'body2': [(o[2], f[2], m[2]), (o[3], -f[3], -m[3])],
        'body3': [(o[3], f[3], m[3]), (o7, f7, 0.0 * f7), (o[4], -f[4], -m[4])],
        'body5': [(o[5], f[5], m[5]), (o[6], -f[6], -m[6])],
        'body6': [(o[6], f[6], m[6]), (o7, -f7, 0.0 * f7)],
    }
    if design.wrist_mass_kg:
        wrist_f = design.wrist_mass_kg * (g[None, :] - acc['body3'][1])
        loads['body3'].append((o[4], wrist_f, 0.0 * wrist_f))
    batches = {}
    for b, (p0, p1) in ends.items():
        L = design.length_m(b)
        ex = (p1 - p0) / np.linalg.norm(p1 - p0, axis=1)[:, None]
        ez = -zax                   # the arm-plane normal of loads.py (z2 points the other way)
        ey = np.cross(ez, ex)
        Rb = np.stack([ex, ey, ez], axis=1)          # (N, 3, 3): base -> beam local
        stations, forces, moments = [], [], []
        for point, force, moment in loads[b]:
            s = np.einsum('ni,ni->n', point - p0, ex)
            stations.append(float(np.clip(np.median(s), 0.0, L)))
            forces.append(np.einsum('nij,nj->ni', Rb, force))
            moments.append(np.einsum('nij,nj->ni', Rb, moment))
        mu = design.material.density_kg_m3 * design.sections[b].area_m2
        a0, a1 = acc[b]
        batches[b] = BatchBeam(
            length_m=L, stations_m=np.array(stations), forces_n=np.stack(forces, axis=1),
            moments_nm=np.stack(moments, axis=1),
            w0_n_m=np.einsum('nij,nj->ni', Rb, mu * (g[None, :] - a0)),
            w1_n_m=np.einsum('nij,nj->ni', Rb, mu * (g[None, :] - a1)))
    return batches
