"""
Drive-train sizing (thesis §4.7.3: "size the reducers"): the gear ratio as a design choice.

The motor's own line at the supply voltage (sizing.drive_train, the ASSUMED values marked
there): motor stall torque Tm and no-load speed w0. Through a reducer of ratio N and
efficiency eta the output can give, at output speed w,

    |tau| <= Ts (1 - |w| / W0) on the motoring side (tau w > 0),  |tau| <= Ts braking,
    Ts = eta N Tm,  W0 = w0 / N,

a higher ratio gives torque and takes speed. `robot_at_ratio` builds the robot of one ratio:
drives' gear_ratio N (the reflected rotor inertia Ia N^2 follows), peak_torque_nm = Ts (the
configured peak at the configured ratio), joint velocity limits scaled by N_cfg / N.

Cycle time against the ratio: every move of the cycle is a straight joint-space path timed by
the time-optimal planner (time_optimal.parameterize_path, its default torque margin), two ways:

1. ``peak``: the planner as configured, on the robot of ratio N (peak torque Ts, velocity
   limits); at the configured ratio this is exactly the planner's plan of the configured robot;
2. ``line``: the same plus the torque-speed line as a constraint. It is velocity-dependent:
   sigma_j tau_j <= m Ts (1 - |q'_j| sd / W0) with sigma_j = sign(q'_j) (the motoring side
   of a forward path). The planner takes rows lo <= A sdd + B sd^2 <= hi; |q'| sd is concave in
   x = sd^2, so its tangent at a reference speed sd0 bounds it from above:
   |q'| sd <= |q'| (sd0 / 2 + sd^2 / (2 sd0)). The row with that tangent is conservative for
   any sd0 > 0 and exact at sd = sd0; sd0 is the previous plan's speed (iterated, first pass
   without the line), floored at a fraction of its peak. Viscous friction Fv q' sd is bounded
   the same way; the no-load speed adds sd <= W0 / |q'_j|. `line_ratio` checks the plan
   against the exact line at every sample (1 kHz and the knots).
"""

from dataclasses import dataclass
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .config import candidate_config
from ..description import config_number, ConfigError, MOTOR_JOINTS, parse_description, \
    require
from ..robot import Robot
from ..time_optimal import parameterize_path, path_dynamics, straight_path, torque_limits

LINE_PASSES = 3             # tangent iterations of the torque-speed rows
LINE_SHARE = 0.995          # the rows ask this share of the line: the planner's smoothing
#                             between its grid points stays under the exact line (checked)
LINE_RETRIES = 3            # passes with a smaller share while the check finds an excess
SD_FLOOR = 0.05             # reference speed floor, fraction of the plan's peak sd
CHECK_RATE_HZ = 1000.0


@dataclass(frozen=True)
class DriveTrain:
    """sizing.drive_train with the configured drive: the motor line and the catalogue."""

    ratio_cfg: float
    peak_cfg_nm: np.ndarray              # (4,) design.drives peak at ratio_cfg
    efficiency: float
    motor_no_load_rad_s: float
    supply_voltage_v: float
    ratios: Tuple[float, ...]
    cycle: Tuple[Tuple[str, Tuple[float, float, float], float], ...]

    @property
    def motor_stall_nm(self) -> np.ndarray:
        """Motor-shaft stall torque: the configured output peak / (ratio x efficiency)."""
        return self.peak_cfg_nm / (self.ratio_cfg * self.efficiency)

    def stall_nm(self, ratio) -> np.ndarray:
        """Output stall torque eta N Tm (= the configured peak at the configured ratio)."""
        return self.peak_cfg_nm * (float(ratio) / self.ratio_cfg)

    def no_load_rad_s(self, ratio) -> float:
        return self.motor_no_load_rad_s / float(ratio)


def parse_drive_train(desc, cfg) -> DriveTrain:
    raw = desc.sections['sizing']
    p = 'sizing.drive_train'
    d = require(raw, 'drive_train', 'sizing')
    model_ratios = {j: desc.sections['design']['drives'][j]['gear_ratio'] for j in MOTOR_JOINTS}
    if len(set(model_ratios.values())) != 1:
        raise ConfigError(f'design.drives: the drive study needs one gear ratio on every '
                          f'motor, got {model_ratios!r}')
    ratios = d.get('catalogue_ratios')
    if not isinstance(ratios, (list, tuple)) or not ratios:
        raise ConfigError(f'{p}.catalogue_ratios: expected a non-empty list, got {ratios!r}')
    cycle = []
    for i, c in enumerate(require(d, 'demo_cycle', p)):
        xyz = c.get('xyz')
        if not isinstance(xyz, (list, tuple)) or len(xyz) != 3:
            raise ConfigError(f'{p}.demo_cycle[{i}].xyz: expected [x, y, z], got {xyz!r}')
        cycle.append((str(require(c, 'name', f'{p}.demo_cycle[{i}]')),
                      tuple(config_number(v, f'{p}.demo_cycle[{i}].xyz') for v in xyz),
                      config_number(require(c, 'roll', f'{p}.demo_cycle[{i}]'),
                                    f'{p}.demo_cycle[{i}].roll')))
    return DriveTrain(
        ratio_cfg=float(next(iter(model_ratios.values()))),
        peak_cfg_nm=np.array([cfg.motor.peak_torque_nm[j] for j in MOTOR_JOINTS]),
        efficiency=cfg.motor.gear_efficiency,
        motor_no_load_rad_s=config_number(require(d, 'motor_no_load_speed_rad_s', p),
                                          f'{p}.motor_no_load_speed_rad_s', positive=True),
        supply_voltage_v=config_number(require(d, 'supply_voltage_v', p),
                                       f'{p}.supply_voltage_v', positive=True),
        ratios=tuple(config_number(r, f'{p}.catalogue_ratios[{i}]', positive=True)
                     for i, r in enumerate(ratios)),
        cycle=tuple(cycle))


def robot_at_ratio(raw: dict, design, drive: DriveTrain, ratio) -> Robot:
    """Return the robot of `design` with every drive at `ratio` (module doc)."""
    out = candidate_config(raw, design)
    k = float(ratio) / drive.ratio_cfg
    for j, peak in zip(MOTOR_JOINTS, drive.stall_nm(ratio)):
        d = out['design']['drives'][j]
        d['gear_ratio'] = float(ratio)
        d['peak_torque_nm'] = float(peak)
        out['limits'][j]['velocity'] = float(raw['limits'][j]['velocity']) / k
    return Robot(parse_description(out))


def demo_cycle(robot, drive: DriveTrain) -> List[Tuple[str, np.ndarray, np.ndarray]]:
    """Return the demo cycle's moves (name, q_from, q_to): home -> the poses -> home (IK)."""
    home = np.array(robot.description.home, dtype=float)
    points, names, seed = [home], ['home'], home
    for name, xyz, roll in drive.cycle:
        res = robot.ik(np.array(xyz), seed, position_only=True)
        if not res.success:
            raise ConfigError(f'sizing.drive_train.demo_cycle {name}: {res.message}')
        q = np.array(res.q, dtype=float)
        q[3] = roll
        points.append(q)
        names.append(name)
        seed = q
    points.append(home)
    names.append('home')
    return [(f'{a}->{b}', p, q) for a, b, p, q in zip(names, names[1:], points, points[1:])]


def _speed_on_grid(plan, path):
    """ds/dt of a straight-path plan at the path's grid (projection on the constant q')."""
    t = np.asarray(plan.t)
    q, qd, _ = plan.sample_arrays(t)
    u = path.dq[0]
    s = (q - path.q[0]) @ u / (u @ u)
    sd = qd @ u / (u @ u)
    return np.interp(path.s, s, sd)


def line_rows(robot, path, drive: DriveTrain, ratio, sd0, margin):
    """Return the torque-speed line as planner rows (A, B, lo, hi), tangent at sd0."""
    a, b, c, f = path_dynamics(robot, path)
    sigma = np.sign(path.dq)
    sigma[sigma == 0.0] = 1.0
    ts = margin * drive.stall_nm(ratio)[None, :]
    w0 = drive.no_load_rad_s(ratio)
    slope = ts * np.abs(path.dq) / w0 + np.abs(robot.dynamics.Fv[None, :] * path.dq)
    x0 = np.maximum(sd0, SD_FLOOR * max(float(np.max(sd0)), 1e-9))[:, None]
    A = sigma * a
    B = sigma * b + slope / (2.0 * x0)
    hi = ts - slope * x0 / 2.0 - sigma * c
    lo = np.full_like(hi, -np.inf)
    return A, B, lo, hi


def line_ratio(robot, plan, drive: DriveTrain, ratio, margin) -> float:
    """
    Return the largest tau / line over the plan's motoring samples (<= 1: it respects the line).

    Motoring: tau w > 0, where the line m Ts (1 - |w| / W0) binds; braking is bounded by the
    planner's own peak torque m Ts (its dense check).
    """
    t = np.unique(np.concatenate([np.asarray(plan.t),
                                  np.arange(0.0, plan.duration_s, 1.0 / CHECK_RATE_HZ)]))
    q, qd, qdd = plan.sample_arrays(t)
    tau = robot.motor_torques(q, qd, qdd)
    ts = margin * drive.stall_nm(ratio)
    w0 = drive.no_load_rad_s(ratio)
    motoring = tau * qd > 0.0
    bound = np.maximum(ts * (1.0 - np.abs(qd) / w0), 1e-12)
    return float(np.max(np.where(motoring, np.abs(tau) / bound, 0.0)))


@dataclass(frozen=True)
class MoveTime:
    name: str
    duration_s: float          # inf when the planner refuses (message says why)
    message: str
    line_ratio: float          # of the plan against the exact line (nan without a plan)


def time_move(robot, q0, q1, drive: DriveTrain, ratio, with_line: bool,
              margin: Optional[float] = None, n=None) -> Tuple[float, str, float, object]:
    """Time one straight move at `ratio`: (duration, message, line ratio, plan or None)."""
    path = straight_path(q0, q1) if n is None else straight_path(q0, q1, n=n)
    m = float(margin if margin is not None else
              torque_limits(robot)[0] / robot.dynamics.peak_torque[0])
    res = parameterize_path(robot, path)
    if not res.success:
        return math.inf, res.message, math.nan, None
    if with_line:
        w0 = drive.no_load_rad_s(ratio)
        with np.errstate(divide='ignore'):
            sd_max = np.min(np.where(np.abs(path.dq) > 0, w0 / np.abs(path.dq), np.inf), axis=1)
        share = LINE_SHARE
        for k in range(LINE_PASSES + LINE_RETRIES):
            rows = line_rows(robot, path, drive, ratio, _speed_on_grid(res.plan, path),
                             m * share)
            nxt = parameterize_path(robot, path, sd_max=sd_max, accel_rows=rows)
            if not nxt.success:
                return math.inf, nxt.message, math.nan, None
            res = nxt
            over = line_ratio(robot, res.plan, drive, ratio, m)
            if k >= LINE_PASSES - 1 and over <= 1.0:
                break
            if over > 1.0:          # the smoothing between grid points crossed the line
                share *= 0.999 / over
    return res.plan.duration_s, '', line_ratio(robot, res.plan, drive, ratio, m), res.plan


def cycle_times(robot, moves, drive: DriveTrain, ratio, with_line) -> List[MoveTime]:
    out = []
    for name, a, b in moves:
        d, msg, lr, _ = time_move(robot, a, b, drive, ratio, with_line)
        out.append(MoveTime(name, d, msg, lr))
    return out


def ratio_study(raw, design, drive: DriveTrain, move_sets: Dict[str, Sequence],
                ratios=None, progress=print) -> Dict[str, Dict[float, Dict[str, List[MoveTime]]]]:
    """Return {set: {ratio: {'peak': [...], 'line': [...]}}} over the catalogue ratios."""
    out = {k: {} for k in move_sets}
    for r in ratios or drive.ratios:
        robot = robot_at_ratio(raw, design, drive, r)
        for k, moves in move_sets.items():
            out[k][r] = {'peak': cycle_times(robot, moves, drive, r, False),
                         'line': cycle_times(robot, moves, drive, r, True)}
        progress(f'  drive study: ratio {r:g} done')
    return out


def total(times: List[MoveTime]) -> float:
    return float(sum(m.duration_s for m in times))


def best_ratio(study_set) -> Optional[float]:
    """Return the catalogue ratio of the shortest finite cycle (peak-torque planner), or None."""
    finite = {r: total(v['peak']) for r, v in study_set.items() if math.isfinite(total(v['peak']))}
    return min(finite, key=finite.get) if finite else None


def _fmt_t(x):
    return f'{x:.3f}' if math.isfinite(x) else 'inf'


def drive_tables(drive: DriveTrain, study) -> List[str]:
    lines = ['| ratio N | output stall N.m | output no-load rad/s | joint velocity limits x | '
             + ' | '.join(f'{k} cycle s (peak / line)' for k in study)
             + ' | largest tau / line, motoring samples of the line plans |',
             '|' + '---|' * (5 + len(study))]
    for r in drive.ratios:
        cells = [f'{r:g}', f'{drive.stall_nm(r)[0]:.3f}', f'{drive.no_load_rad_s(r):.3f}',
                 f'{drive.ratio_cfg / r:.3f}']
        worst = []
        for k, v in study.items():
            d = v[r]
            n_inf = sum(not math.isfinite(m.duration_s) for m in d['peak'])
            cells.append(f'{_fmt_t(total(d["peak"]))} / {_fmt_t(total(d["line"]))}'
                         + (f' ({n_inf} of {len(d["peak"])} moves refused)' if n_inf else ''))
            worst += [m.line_ratio for m in d['line'] if math.isfinite(m.line_ratio)]
        cells.append(f'{max(worst):.4f}' if worst else '-')
        lines.append('| ' + ' | '.join(cells) + ' |')
    return lines


def drive_figure(drive: DriveTrain, study, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(study), figsize=(5.5 * len(study), 4))
    for ax, (k, v) in zip(np.atleast_1d(axes), study.items()):
        r = np.array(drive.ratios)
        for key, style in (('peak', 'o-'), ('line', 's--')):
            ax.semilogx(r, [total(v[x][key]) for x in drive.ratios], style,
                        label='peak torque' if key == 'peak' else 'with the torque-speed line')
        ax.axvline(drive.ratio_cfg, color='grey', lw=0.8, ls=':')
        ax.set_xlabel('gear ratio N (catalogue)')
        ax.set_ylabel('time-optimal cycle time (s)')
        ax.set_title(f'{k} (missing points: a static pose the motors cannot hold)', fontsize=8)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build(out, config_path=None, progress=print):
    """Write ``<out>/drive_train.md`` and ``drive_train.png``; return the study."""
    from pathlib import Path
    from .config import arm_design, parse_sizing
    from .laws import worst_move_set
    from .optimise import load_raw_config
    from ..description import default_config_path, load_description
    config_path = Path(config_path or default_config_path())
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    desc = load_description(config_path)
    raw = load_raw_config(config_path)
    cfg = parse_sizing(desc)
    design, _ = arm_design(desc)
    drive = parse_drive_train(desc, cfg)
    robot = robot_at_ratio(raw, design, drive, drive.ratio_cfg)
    sets = {'demo cycle': demo_cycle(robot, drive),
            'worst-move set': [m for m in worst_move_set(desc) if '+sweep' not in m[0]]}
    study = ratio_study(raw, design, drive, sets, progress=progress)
    best = {k: best_ratio(v) for k, v in study.items()}
    line_ok = all(m.line_ratio <= 1.0 for v in study.values() for d in v.values()
                  for m in d['line'] if math.isfinite(m.line_ratio))
    tm = drive.motor_stall_nm[0]
    lines = ['# Drive-train sizing: the gear ratio (thesis §4.7.3)', '',
             'Generated by `python -m parabot_model.sizing.drive --out docs/sizing`. Code: '
             '`parabot_model/sizing/drive.py` (the model, the torque-speed line as a planner '
             'constraint and how it is linearised: module doc).', '',
             f'- motor line at {drive.supply_voltage_v:g} V: stall {tm:.4f} N.m (= the '
             f"thesis's {drive.peak_cfg_nm[0]:g} N.m at {drive.ratio_cfg:g}:1 / (ratio x "
             f'efficiency {drive.efficiency:g}), ASSUMED reading), no-load '
             f'{drive.motor_no_load_rad_s:g} rad/s at the motor (ASSUMED); catalogue ratios '
             f'{", ".join(f"{r:g}" for r in drive.ratios)} (ASSUMED)',
             '- each move: a straight joint-space path timed by '
             '`time_optimal.parameterize_path` (its default torque margin) on the robot of '
             'ratio N (output stall as peak torque, reflected rotor inertia x N^2, joint '
             'velocity limits x 65.5 / N); "line" adds the torque-speed line',
             f'- sets: the demo cycle ({len(sets["demo cycle"])} moves: home -> pick/place '
             f'poses -> home, IK as the demo), the worst-move set without the base/wrist '
             f'sweeps ({len(sets["worst-move set"])} moves between the vertices of the '
             'joint2/joint5 region)', '',
             *drive_tables(drive, study), '']
    for k, r in best.items():
        lines.append(f'- **best catalogue ratio for the {k}: '
                     + (f'{r:g}** ({_fmt_t(total(study[k][r]["peak"]))} s)' if r else
                        'none** (every ratio refused)'))
    lines += ['', 'Why the curves look like this: below the smallest ratio whose output stall '
              'torque holds the arm (gravity + Coulomb friction at the worst pose of the set) '
              'the planner refuses (no time helps); above it the cycle time grows about in '
              'proportion to N, because the moves become speed-bound: the joint velocity '
              'limits and the no-load speed both fall as 1/N while the extra torque only '
              'shortens the (already short) acceleration phases. So the best catalogue ratio '
              "is the smallest that holds the arm with the planner's margin. The line "
              'changes little: the time-optimal moves spend most of their time near the speed '
              "limit, where the planner's torque is already low (the line plan can come out "
              "a few ms shorter than the peak-only one: the planner's re-planning rounds "
              'differ); the last column checks the line plans against the exact line at every '
              'sample (1 kHz and the knots): '
              + ('<= 1 on every plan.' if line_ok else 'ABOVE 1 on some plan (see the table).'),
              '',
              '![drive train](drive_train.png)', '']
    (out / 'drive_train.md').write_text('\n'.join(lines))
    drive_figure(drive, study, out / 'drive_train.png')
    progress(f'drive-train study written to {out / "drive_train.md"}')
    return drive, study


def main(argv=None):
    import argparse
    import sys
    parser = argparse.ArgumentParser(prog='python -m parabot_model.sizing.drive',
                                     description='Drive-train sizing (thesis §4.7.3).')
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
