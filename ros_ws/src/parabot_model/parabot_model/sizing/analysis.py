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

from .config import gravity_m_s2
from .deflection import Deflection, tool_deflections
from .dynamic import dynamic_beams, Move
from .loads import ArmDesign, BODIES, LoopLoads, pose_grid
from .motors import motor_verdicts, MotorVerdict
from .strength import Allowables, batch_ratios, BodyCheck, check_pose, pose_utilisations
from ..limits import feasible_polygon

# Values this close are one value, and a tie goes to the smallest key (the pose (q2, q5), in
# radians) or, without keys, to the first index (time order): mirror poses such as q2 = -160
# and -20 deg with the forearm horizontal load the upper arm alike, and which of the two an
# argmax picked was decided by the last bits of the sums, which differ between machines (a
# fresh-clone run on another CPU reported the other pose of the pair).
TIE_RTOL = 1e-9


def worst_index(values, keys=None) -> int:
    """Return the index of the maximum, ties within TIE_RTOL going to the smallest key."""
    v = np.asarray(values, dtype=float)
    top = float(np.max(v))
    ties = np.flatnonzero(v >= top - TIE_RTOL * abs(top))
    if keys is None:
        return int(ties[0])
    return int(min(ties, key=lambda i: tuple(keys[i])))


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


@dataclass(frozen=True)
class StaticPart:
    """The static half of an evaluation: it needs no robot, only the design and the limits."""

    static_worst: Dict[str, Tuple[BodyCheck, Tuple[float, float]]]
    static_tau: np.ndarray
    static_names: List[str]
    deflection_worst: Tuple[Deflection, Tuple[float, float]]
    constraints: Dict[str, float]


def static_part(desc, design: ArmDesign, payload_kg, cfg, pose_grid_n=None,
                deflection_points=201) -> StaticPart:
    """Check the static strength over the pose grid and find the worst tool deflection."""
    g = gravity_m_s2(desc)
    fs = cfg.safety_factor
    loads = static_loads(design, payload_kg, cfg.include_wrist_motor, g)
    poses = grid_poses(desc, pose_grid_n or cfg.pose_grid)
    static_worst = {}
    t2 = np.array([p[0] for p in poses])
    t5 = np.array([p[1] for p in poses])
    util, sol = pose_utilisations(design, t2, t5, loads, fs, cfg.k_factors)
    checked = {}
    for b in BODIES:
        i = worst_index(util[b], poses)
        if i not in checked:
            checked[i] = check_pose(design, *poses[i], loads, fs, cfg.k_factors)
        static_worst[b] = (checked[i][b], poses[i])
    zeros = np.zeros(len(poses))
    static_tau = np.stack([zeros, sol.tau2_nm, sol.tau5_nm, zeros], axis=1)
    static_names = [pose_label(p) for p in poses]
    defl = tool_deflections(design, t2, t5, loads, n_points=deflection_points)
    i = worst_index(defl.magnitude_m, poses)
    worst_defl = (defl.pose(i), poses[i])
    constraints = {f'static strength {b}': static_worst[b][0].utilisation for b in BODIES}
    constraints['tool deflection'] = worst_defl[0].magnitude_m / cfg.deflection_limit_m
    return StaticPart(static_worst, static_tau, static_names, worst_defl, constraints)


def evaluate(robot, design: ArmDesign, payload_kg, cfg, moves: List[Move],
             pose_grid_n=None, deflection_points=201, static=None) -> Evaluation:
    """Evaluate a design in full; `static` (static_part of the same settings) is reused."""
    desc = robot.description
    fs = cfg.safety_factor
    st = static or static_part(desc, design, payload_kg, cfg, pose_grid_n, deflection_points)
    static_worst, static_tau, static_names = st.static_worst, st.static_tau, st.static_names
    worst_defl = st.deflection_worst

    # dynamics: all moves in one batch
    q = np.concatenate([m.q for m in moves])
    qd = np.concatenate([m.qd for m in moves])
    qdd = np.concatenate([m.qdd for m in moves])
    tau = robot.motor_torques(q, qd, qdd)
    splits = np.cumsum([len(m.t_s) for m in moves])[:-1]
    taus = np.split(tau, splits)
    motors = motor_verdicts([m.name for m in moves], [m.t_s for m in moves], taus,
                            static_tau, static_names, cfg.motor.peak_torque_nm,
                            cfg.motor.continuous_torque_nm)
    where = [(m.name, t) for m in moves for t in m.t_s]
    batches = dynamic_beams(robot, design, q, qd, qdd)
    allow = Allowables.from_yield(design.material.yield_strength_pa, fs)
    dynamic_worst = {}
    for b in BODIES:
        ratios, (sig, tau_s, comp) = batch_ratios(design, b, batches[b], allow, fs,
                                                  cfg.k_factors, n_points=61)
        stack = np.stack(list(ratios.values()))
        i = worst_index(stack.max(axis=0))
        gov = list(ratios)[worst_index(stack[:, i])]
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
