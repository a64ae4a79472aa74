"""
Motor check by motion law (thesis §4.7.1 and its perspective "the most demanding trajectories").

For each law of motion_laws.py and each move (the §4.7 move of dynamics_report.py and the
sizing's worst-move set, dynamic.demanding_moves), two durations:

* ``T_kin``: the shortest synchronised duration within the joint velocity and acceleration
  limits (motion_laws.shortest_duration);
* ``T_mot``: the shortest duration, the law's shape kept (time scaling), for which motors 1,
  2, 5 stay within their peak torque (design.drives) at every sample: bisection on T (the
  inertial torques fall like 1/T^2, the velocity terms like 1/T^2, friction is bounded); None
  when gravity alone exceeds the rating on the path (no duration helps).

Per law: peak and RMS torque per motor (the worst over the moves), the durations, and the
same-duration comparison that isolates the law's shape: every law on the quintic's T_kin,
where the peak acceleration of each law is C_a / C_a(quintic) times the quintic's, and the
peak torque above gravity follows that factor.
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .motors import CHECKED_MOTORS, rms
from ..description import MOTOR_JOINTS
from ..motion_laws import LawPlan, LAWS, shortest_duration

IDX = [MOTOR_JOINTS.index(j) for j in CHECKED_MOTORS]


@dataclass(frozen=True)
class LawMove:
    """One law on one move at one duration: peaks and RMS of motors 1, 2, 5."""

    duration_s: float
    velocity_factor: float         # of the plan's law (the trapezoid's depends on the move)
    acceleration_factor: float
    peak_nm: np.ndarray            # (3,) max |tau| per checked motor
    rms_nm: np.ndarray             # (3,)
    inertial_peak_nm: np.ndarray   # (3,) max |tau - tau at rest (gravity + nothing else)|


@dataclass(frozen=True)
class LawRow:
    law: str
    velocity_factor: float
    acceleration_factor: float
    kinematic: List[LawMove]              # per move, at T_kin
    motor: List[Optional[LawMove]]        # per move, at T_mot (None: gravity exceeds)
    same_duration: List[LawMove]          # per move, at the quintic's T_kin


def _run(robot, plan: LawPlan, n) -> LawMove:
    t = np.linspace(0.0, plan.duration_s, n)
    q, qd, qdd = plan.sample_arrays(t)
    tau = robot.motor_torques(q, qd, qdd)[:, IDX]
    rest = robot.motor_torques(q, np.zeros_like(qd), np.zeros_like(qdd),
                               include_friction=False)[:, IDX]
    return LawMove(plan.duration_s, plan.law.velocity_factor, plan.law.acceleration_factor,
                   np.abs(tau).max(axis=0),
                   np.array([rms(tau[:, k], t) for k in range(len(IDX))]),
                   np.abs(tau - rest).max(axis=0))


def motor_duration(robot, plan: LawPlan, n, rating, t_hi=None, rel_tol=1e-4) -> Optional[float]:
    """Shortest duration of the plan's shape with every checked motor within `rating`."""
    def ok(T):
        return bool(np.all(_run(robot, LawPlan(plan.q_start, plan.q_goal, T, plan.law),
                                n).peak_nm <= rating))
    hi = t_hi or plan.duration_s
    for _ in range(12):
        if ok(hi):
            break
        hi *= 2.0
    else:
        return None
    lo = hi / 2.0
    while ok(lo) and lo > 1e-3:
        hi, lo = lo, lo / 2.0
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            hi = mid
        else:
            lo = mid
    return hi


def compare_laws(robot, moves: Sequence[Tuple[str, Sequence[float], Sequence[float]]],
                 n_samples=201, laws=LAWS) -> Dict[str, LawRow]:
    """Return per law its LawRow over the moves (name, q_start, q_goal)."""
    desc = robot.description
    vmax = np.array([desc.limits[j].velocity for j in MOTOR_JOINTS])
    amax = np.array([desc.limits[j].acceleration for j in MOTOR_JOINTS])
    rating = np.asarray(robot.dynamics.peak_torque, dtype=float)[IDX]
    quintic_t = [shortest_duration('quintic', np.subtract(b, a), vmax, amax)[0]
                 for _, a, b in moves]
    rest_ok = []
    for _, a, b in moves:
        path = LawPlan(a, b, 1.0, shortest_duration('quintic', np.subtract(b, a), vmax,
                                                    amax)[1])
        q, _, _ = path.sample_arrays(np.linspace(0.0, 1.0, n_samples))
        g = robot.motor_torques(q, np.zeros_like(q), np.zeros_like(q),
                                include_friction=False)[:, IDX]
        rest_ok.append(bool(np.all(np.abs(g).max(axis=0) < rating)))
    out = {}
    for name in laws:
        kin, mot, same = [], [], []
        for (_, a, b), tq, feasible in zip(moves, quintic_t, rest_ok):
            T, m = shortest_duration(name, np.subtract(b, a), vmax, amax)
            plan = LawPlan(a, b, T, m)
            kin.append(_run(robot, plan, n_samples))
            same.append(_run(robot, LawPlan(a, b, tq, m), n_samples))
            t_m = motor_duration(robot, plan, n_samples, rating) if feasible else None
            mot.append(None if t_m is None else _run(robot, LawPlan(a, b, t_m, m), n_samples))
        m0 = shortest_duration(name, [1.0], [1.0], [1.0])[1]
        out[name] = LawRow(name, m0.velocity_factor, m0.acceleration_factor, kin, mot, same)
    return out


def section_47_move():
    """Return the §4.7 move of the dynamics report (thesis's own move lost): (name, a, b)."""
    from ..dynamics_report import Q_A, Q_B
    return ('§4.7 move', Q_A, Q_B)


def worst_move_set(desc):
    """Return the sizing's worst-move set (dynamic.demanding_moves) as (name, a, b)."""
    from .dynamic import demanding_moves
    return [(m.name, m.q[0], m.q[-1]) for m in demanding_moves(desc, 2)]


def _fmt3(v):
    return ' / '.join(f'{x:.2f}' for x in v)


def law_tables(rows_47: Dict[str, LawRow], rows_set: Dict[str, LawRow]) -> List[str]:
    """Return the Markdown lines of the comparison (tables and the verdict)."""
    head = ['law', 'C_v', 'C_a', 'T_kin s', 'peak N.m j1/j2/j5 at T_kin',
            'RMS N.m at T_kin', 'T_mot s', 'RMS N.m at T_mot']
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for r in rows_47.values():
        k, m = r.kinematic[0], r.motor[0]
        lines.append(f'| {r.law} | {k.velocity_factor:.4g} | {k.acceleration_factor:.4g} | '
                     f'{k.duration_s:.3f} | {_fmt3(k.peak_nm)} | {_fmt3(k.rms_nm)} | '
                     + (f'{m.duration_s:.3f} | {_fmt3(m.rms_nm)} |' if m else
                        'none (gravity above the rating) | - |'))
    out = ['### The §4.7 move', '', *lines, '']
    n = len(next(iter(rows_set.values())).kinematic)
    lines = ['| law | sum T_kin s | peak N.m j1/j2/j5 (worst move) | RMS N.m (worst move) | '
             'moves with a T_mot | sum T_mot s over those | RMS N.m at T_mot (worst) |',
             '|---|---|---|---|---|---|---|']
    for r in rows_set.values():
        feas = [m for m in r.motor if m is not None]
        peak = np.max([k.peak_nm for k in r.kinematic], axis=0)
        rm = np.max([k.rms_nm for k in r.kinematic], axis=0)
        lines.append(f'| {r.law} | {sum(k.duration_s for k in r.kinematic):.2f} | '
                     f'{_fmt3(peak)} | {_fmt3(rm)} | {len(feas)} of {n} | '
                     + (f'{sum(m.duration_s for m in feas):.2f} | '
                        f'{_fmt3(np.max([m.rms_nm for m in feas], axis=0))} |' if feas else
                        '- | - |'))
    out += ['### The worst-move set', '', *lines, '']
    q = rows_47['quintic']
    ref_a = q.same_duration[0].acceleration_factor
    ref_i = q.same_duration[0].inertial_peak_nm
    lines = ['| law | C_a / C_a(quintic) | motion torque peak / quintic j1/j2/j5 |'
             ' total peak N.m j1/j2/j5 |', '|---|---|---|---|']
    for r in rows_47.values():
        s = r.same_duration[0]
        lines.append(f'| {r.law} | {s.acceleration_factor / ref_a:.3f} | '
                     f'{_fmt3(s.inertial_peak_nm / ref_i)} | {_fmt3(s.peak_nm)} |')
    same = max(rows_47.values(),
               key=lambda r: float(np.mean(r.same_duration[0].inertial_peak_nm / ref_i)))
    fast = max(rows_47.values(), key=lambda r: float(np.max(r.kinematic[0].peak_nm)))
    k = fast.kinematic[0]
    j = int(np.argmax(k.peak_nm))
    out += ['### Same duration: the peak-acceleration factor', '',
            f"Every law on the §4.7 path in the quintic's T_kin "
            f'({q.kinematic[0].duration_s:.3f} s): the motion part of the torque (total minus '
            'the gravity torque at rest) against the ratio of the peak-acceleration factors:',
            '', *lines, '',
            f'**At one duration the most demanding law is {same.law}** (C_a = '
            f'{same.same_duration[0].acceleration_factor:.4g}): the motion torque of every law '
            'follows its peak-acceleration factor C_a, in the same order (the velocity terms, '
            '~C_v^2, and friction make the rest). **At the shortest duration the kinematic '
            f'limits allow, the most demanding is {fast.law}** ({k.peak_nm[j]:.2f} N.m on '
            f'{CHECKED_MOTORS[j]}): every acceleration-bound law then reaches the same peak '
            'acceleration, so C_a turns into duration instead (T_kin ~ sqrt(C_a)); the '
            'trapezoid is the shortest move and holds the peak acceleration longest, up to '
            "its peak velocity, with torque steps (infinite jerk: the thesis's objection). "
            'T_mot, the shortest duration the motors allow, is set by the total torque '
            '(gravity included) where the acceleration peaks, so it does not follow C_a '
            'alone (tables above).', '']
    return out


def law_figure(rows_47: Dict[str, LawRow], path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    names = list(rows_47)
    x = np.arange(len(names))
    for k, joint in enumerate(CHECKED_MOTORS):
        axes[0].bar(x + (k - 1) * 0.25, [rows_47[n].kinematic[0].peak_nm[k] for n in names],
                    0.25, label=f'{joint} peak')
        axes[1].bar(x + (k - 1) * 0.25, [rows_47[n].kinematic[0].rms_nm[k] for n in names],
                    0.25, label=f'{joint} RMS')
    for ax, what in zip(axes, ('peak', 'RMS')):
        ax.set_xticks(x, names, fontsize=8)
        ax.set_ylabel(f'{what} torque (N.m)')
        ax.legend(fontsize=7)
    axes[0].set_title('§4.7 move at T_kin of each law', fontsize=9)
    axes[1].set_title('RMS over the move', fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build(out, config_path=None, n_samples=201, set_samples=81, progress=print):
    """Write ``<out>/motion_laws.md`` and ``motion_laws.png``; return (rows_47, rows_set)."""
    from pathlib import Path
    from ..robot import load_robot
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(config_path)
    progress('motion laws: the §4.7 move ...')
    rows_47 = compare_laws(robot, [section_47_move()], n_samples)
    progress('motion laws: the worst-move set ...')
    rows_set = compare_laws(robot, worst_move_set(robot.description), set_samples)
    _, a, b = section_47_move()
    deg = (lambda v: ', '.join(f'{math.degrees(x):.0f}' for x in v))
    lines = ['# Motor check by motion law (thesis §4.7.1)', '',
             'Generated by `python -m parabot_model.sizing.laws --out docs/sizing`. Laws: '
             '`parabot_model/motion_laws.py` (trapezoidal velocity, quintic eq. 4.45, cycloidal, '
             'sinusoidal jerk: the thesis names the last without a formula, ours is defined '
             'there). Motors 1, 2, 5 against their peak rating '
             f'({", ".join(f"{v:g}" for v in np.asarray(robot.dynamics.peak_torque)[IDX])} N.m, '
             'design.drives). T_kin: the shortest synchronised duration within the joint '
             'velocity/acceleration limits; T_mot: the shortest with every motor within its '
             "peak (the law's shape kept); none when gravity alone exceeds the rating on the "
             f'path. The §4.7 move: ({deg(a)}) -> ({deg(b)}) deg (docs/dynamics_report); the '
             f'worst-move set: the {len(worst_move_set(robot.description))} moves of the '
             f'sizing (docs/sizing/README.md); {n_samples} and {set_samples} samples per move.',
             '', *law_tables(rows_47, rows_set), '![motion laws](motion_laws.png)', '']
    (out / 'motion_laws.md').write_text('\n'.join(lines))
    law_figure(rows_47, out / 'motion_laws.png')
    progress(f'motion laws written to {out / "motion_laws.md"}')
    return rows_47, rows_set


def main(argv=None):
    import argparse
    import sys
    from ..description import ConfigError
    parser = argparse.ArgumentParser(prog='python -m parabot_model.sizing.laws',
                                     description='Motor check by motion law (thesis §4.7.1).')
    parser.add_argument('--out', default='docs/sizing', help='output folder')
    parser.add_argument('--config', default=None, help='robot YAML (default config)')
    args = parser.parse_args(argv)
    try:
        build(args.out, args.config, progress=lambda m: print(m, file=sys.stderr))
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
