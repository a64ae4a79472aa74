"""
One full sizing evaluation of a design.

Static strength over the pose grid, dynamic strength and motor torques over the demanding
trajectories, worst tool deflection, mass.

``constraints`` gathers the normalised utilisations (<= 1 passes) the optimiser uses: the
strength of each body (static and dynamic, incl. buckling), the tool deflection against
sizing.deflection_limit_m, and the peak torque of motors 1, 2, 5 against their rating.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Tuple

import numpy as np

from .beam import batch_stresses
from .buckling import euler_critical_load_n
from .config import gravity_m_s2
from .deflection import Deflection, tool_deflection
from .dynamic import dynamic_beams, Move
from .loads import ArmDesign, BODIES, LoopLoads, pose_grid, solve_loop
from .motors import motor_verdicts, MotorVerdict
from .strength import Allowables, BodyCheck, check_pose
from ..limits import feasible_polygon


@dataclass(frozen=True)
class DynamicWorst:
    body: str
    utilisation: float
    governing: str
    where: str
    normal_pa: float
    shear_pa: float
    compression_n: float


@dataclass(frozen=True)
class Evaluation:
    design: ArmDesign
    tube_mass_kg: float
    static_worst: Dict[str, Tuple[BodyCheck, Tuple[float, float]]]
    dynamic_worst: Dict[str, DynamicWorst]
    deflection_worst: Tuple[Deflection, Tuple[float, float]]
    motors: Dict[str, MotorVerdict]
    constraints: Dict[str, float]

    @property
    def feasible(self):
        return all(v <= 1.0 for v in self.constraints.values())

    @property
    def worst_constraint(self):
        name = max(self.constraints, key=self.constraints.get)
        return name, self.constraints[name]


def static_loads(design: ArmDesign, payload_kg, include_wrist_motor, gravity_m_s2):
    return LoopLoads(gravity_m_s2=gravity_m_s2, own_weight=True, payload_kg=payload_kg,
                     include_wrist_mass=include_wrist_motor)


def grid_poses(desc, n):
    """
    Return the static poses checked.

    An n x n grid of the joint2/joint5 box inside the parallelogram range, plus the region's
    vertices (the flattest loops) and the poses of that grid's q2 values with the forearm
    horizontal (q5 = -pi, largest motor-5 torque).
    """
    l2, l5 = desc.limits['joint2'], desc.limits['joint5']
    poses = pose_grid((l2.lower, l2.upper), (l5.lower, l5.upper), desc.parallelogram_range, n)
    pmin, pmax = desc.parallelogram_range
    extra = list(feasible_polygon(desc))
    if l5.lower <= -math.pi <= l5.upper:
        extra += [(t2, -math.pi) for t2 in np.linspace(l2.lower, l2.upper, n)
                  if pmin <= t2 + math.pi <= pmax]
    for p in extra:
        if all(math.dist(p, q) > 1e-9 for q in poses):
            poses.append((float(p[0]), float(p[1])))
    return poses


def pose_label(pose):
    return f'(q2, q5) = ({math.degrees(pose[0]):.0f}, {math.degrees(pose[1]):.0f}) deg'


def evaluate(robot, design: ArmDesign, payload_kg, cfg, moves: List[Move],
             pose_grid_n=None, deflection_points=201) -> Evaluation:
    desc = robot.description
    g = gravity_m_s2(desc)
    fs = cfg.safety_factor
    loads = static_loads(design, payload_kg, cfg.include_wrist_motor, g)
    poses = grid_poses(desc, pose_grid_n or cfg.pose_grid)
    static_worst = {}
    static_tau, static_names = [], []
    worst_defl = None
    for pose in poses:
        checks = check_pose(design, *pose, loads, fs, cfg.k_factors)
        for b, c in checks.items():
            if b not in static_worst or c.utilisation > static_worst[b][0].utilisation:
                static_worst[b] = (c, pose)
        sol = solve_loop(design, *pose, loads)
        static_tau.append((0.0, sol.tau2_nm, sol.tau5_nm, 0.0))
        static_names.append(pose_label(pose))
        d = tool_deflection(design, *pose, loads, n_points=deflection_points)
        if worst_defl is None or d.magnitude_m > worst_defl[0].magnitude_m:
            worst_defl = (d, pose)

    # dynamics: all moves in one batch
    q = np.concatenate([m.q for m in moves])
    qd = np.concatenate([m.qd for m in moves])
    qdd = np.concatenate([m.qdd for m in moves])
    tau = robot.motor_torques(q, qd, qdd)
    splits = np.cumsum([len(m.t_s) for m in moves])[:-1]
    taus = np.split(tau, splits)
    motors = motor_verdicts([m.name for m in moves], [m.t_s for m in moves], taus,
                            np.array(static_tau), static_names, cfg.motor.peak_torque_nm,
                            cfg.motor.continuous_torque_nm)
    where = [(m.name, t) for m in moves for t in m.t_s]
    batches = dynamic_beams(robot, design, q, qd, qdd)
    allow = Allowables.from_yield(design.material.yield_strength_pa, fs)
    E = design.material.youngs_modulus_pa
    dynamic_worst = {}
    for b in BODIES:
        sec = design.sections[b]
        sig, tau_s, comp = batch_stresses(batches[b], sec)
        ratios = {'normal': sig / allow.normal_pa, 'shear': tau_s / allow.shear_pa,
                  'combined': np.sqrt(sig ** 2 + 3 * tau_s ** 2) / allow.normal_pa}
        k = cfg.k_factors.get(b)
        if k is not None:
            p_cr = euler_critical_load_n(E, sec.second_moment_m4, design.length_m(b), k)
            ratios['buckling'] = fs * comp / p_cr
        stack = np.stack(list(ratios.values()))
        i = int(np.argmax(stack.max(axis=0)))
        gov = list(ratios)[int(np.argmax(stack[:, i]))]
        name, t = where[i]
        dynamic_worst[b] = DynamicWorst(b, float(stack[:, i].max()), gov,
                                        f'{name} at t = {t:.2f} s', float(sig[i]),
                                        float(tau_s[i]), float(comp[i]))
    constraints = {}
    for b in BODIES:
        constraints[f'static strength {b}'] = static_worst[b][0].utilisation
        constraints[f'dynamic strength {b}'] = dynamic_worst[b].utilisation
    constraints['tool deflection'] = worst_defl[0].magnitude_m / cfg.deflection_limit_m
    for j, v in motors.items():
        constraints[f'peak torque {j}'] = v.peak_nm / v.peak_rating_nm
    return Evaluation(design=design, tube_mass_kg=design.moving_tube_mass_kg,
                      static_worst=static_worst, dynamic_worst=dynamic_worst,
                      deflection_worst=worst_defl, motors=motors, constraints=constraints)
