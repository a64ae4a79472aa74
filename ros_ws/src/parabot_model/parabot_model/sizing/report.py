"""
The sizing report: Markdown tables and PNG plots in one folder.

``python -m parabot_model.sizing --out docs/sizing [--config path] [--budget N]
[--no-optimise]`` runs: the thesis's §4.5–4.6 figures beside ours; static strength, buckling
and deflection of the configured design (worst pose of the grid); dynamic loads and motor
check over the demanding trajectories; the design optimisation; and writes
``<out>/README.md`` with ``<out>/*.png``.
"""

import math
from pathlib import Path
import sys
import time

import numpy as np

from .analysis import evaluate, grid_poses, pose_label, static_loads
from .beam import internal_loads
from .config import arm_design, candidate_config, gravity_m_s2, parse_sizing
from .deflection import tool_deflection
from .drive import parse_drive_train, robot_at_ratio
from .dynamic import demanding_moves
from .loads import BODIES, solve_loop
from .motors import acceleration_scale, CHECKED_MOTORS
from .optimise import describe_x, load_raw_config, optimise_arm
from .strength import check_pose
from .thesis import comparison, G as THESIS_G, HOME, thesis_design
from ..description import default_config_path, load_description, MOTOR_JOINTS, \
    parse_description
from ..limits import feasible_polygon
from ..robot import Robot

BODY_NAMES = {'body2': 'body 2 (upper arm)', 'body3': 'body 3 (forearm)',
              'body5': 'body 5 (crank)', 'body6': 'body 6 (coupler)'}


def _shown(path) -> str:
    """
    Return a path as the report records it.

    Relative to the working directory when inside it, else its last two parts (a committed
    report carries no machine's absolute path).
    """
    path = Path(path)
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return Path(*path.parts[-2:]).as_posix()


def _fmt(v, unit=''):
    if isinstance(v, str):
        return v
    if v == math.inf:
        return 'inf'
    if unit == 'Pa':
        return f'{v / 1e6:.4g} MPa'
    if unit == 'm' and abs(v) < 1.0:
        return f'{v * 1e3:.5g} mm'
    return f'{v:.5g} {unit}'.strip()


def _table(head, rows):
    out = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    out += ['| ' + ' | '.join(str(c) for c in r) + ' |' for r in rows]
    return '\n'.join(out)


def _plots(out, robot, design, payload, cfg, moves, ev, opt=None):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    files = {}
    # 1. motor torques along the move with the largest peak, per motor
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=False)
    for ax, joint in zip(axes, CHECKED_MOTORS):
        v = ev.motors[joint]
        name = v.peak_where.split(' at ')[0]
        mv = next((m for m in moves if m.name == name), moves[0])
        k = MOTOR_JOINTS.index(joint)
        tau = robot.motor_torques(mv.q, mv.qd, mv.qdd)[:, k]
        ax.plot(mv.t_s, tau, label=f'{joint} on {mv.name}')
        for sgn in (1, -1):
            ax.axhline(sgn * v.peak_rating_nm, color='r', ls='--', lw=0.8)
            ax.axhline(sgn * v.continuous_rating_nm, color='orange', ls=':', lw=0.8)
        ax.set_ylabel('torque (N.m)')
        ax.legend(loc='upper right', fontsize=8)
    axes[-1].set_xlabel('t (s)')
    fig.suptitle('Motor torques on the most demanding move (red: peak rating, '
                 'orange: continuous, ASSUMED)', fontsize=9)
    fig.tight_layout()
    files['torques'] = 'motor_torques.png'
    fig.savefig(out / files['torques'], dpi=110)
    plt.close(fig)
    # 2. static motor torque maps over the joint2/joint5 region
    desc = robot.description
    l2, l5 = desc.limits['joint2'], desc.limits['joint5']
    t2 = np.linspace(l2.lower, l2.upper, 41)
    t5 = np.linspace(l5.lower, l5.upper, 41)
    T2, T5 = np.meshgrid(t2, t5, indexing='ij')
    q = np.stack([np.zeros(T2.size), T2.ravel(), T5.ravel(), np.zeros(T2.size)], axis=1)
    tau = robot.motor_torques(q, np.zeros_like(q), np.zeros_like(q), include_friction=False)
    psi = T2 - T5
    mask = (psi < desc.parallelogram_range[0]) | (psi > desc.parallelogram_range[1])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, k, joint in zip(axes, (1, 2), ('joint2', 'joint5')):
        z = np.ma.array(tau[:, k].reshape(T2.shape), mask=mask)
        c = ax.contourf(np.degrees(T2), np.degrees(T5), z, 20, cmap='RdBu_r')
        ax.contour(np.degrees(T2), np.degrees(T5), np.abs(z), [9.0], colors='k')
        fig.colorbar(c, ax=ax, label=f'{joint} static torque (N.m)')
        ax.set_xlabel('q2 (deg)')
        ax.set_ylabel('q5 (deg)')
        ax.set_title(f'{joint}: gravity torque (black: |tau| = 9 N.m)', fontsize=9)
    fig.tight_layout()
    files['static_map'] = 'static_torque_map.png'
    fig.savefig(out / files['static_map'], dpi=110)
    plt.close(fig)
    # 3. deflection contributions at home (thesis case) and at the worst pose
    loads = static_loads(design, payload, cfg.include_wrist_motor,
                         gravity_m_s2(robot.description))
    d_home = tool_deflection(design, *HOME, loads)
    d_worst, pose = ev.deflection_worst
    fig, ax = plt.subplots(figsize=(8, 4))
    labels, a, b = [], [], []
    for body in BODIES:
        for kind, src in (('bending', 'bending_m'), ('axial', 'axial_m')):
            labels.append(f'{body}\n{kind}')
            a.append(1e3 * np.hypot(*getattr(d_home, src)[body]))
            b.append(1e3 * np.hypot(*getattr(d_worst, src)[body]))
    x = np.arange(len(labels))
    ax.bar(x - 0.2, a, 0.4, label='home')
    ax.bar(x + 0.2, b, 0.4, label=f'worst pose {pose_label(pose)}')
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel('tool displacement share (mm)')
    ax.axhline(cfg.deflection_limit_m * 1e3, color='r', ls='--', lw=0.8, label='limit')
    ax.legend(fontsize=8)
    fig.tight_layout()
    files['deflection'] = 'deflection.png'
    fig.savefig(out / files['deflection'], dpi=110)
    plt.close(fig)
    # 4. shear and bending-moment diagrams per body at its worst static pose (thesis Figs.
    # 4.2/4.3 and their analogues for bodies 2, 5, 6)
    files['diagrams'] = _diagrams(out, design, loads, ev, plt)
    # 5. optimisation history
    if opt is not None:
        _, res, ev_opt = opt
        h = np.array(res.history)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.semilogy(h[:, 0], h[:, 1], 'o-', label='penalised objective f')
        ax.semilogy(h[:, 0], h[:, 2], 's--', label='tube mass (kg)')
        ax.set_xlabel('evaluations')
        ax.legend()
        fig.tight_layout()
        files['history'] = 'optimisation_history.png'
        fig.savefig(out / files['history'], dpi=110)
        plt.close(fig)
        fig, ax = plt.subplots(figsize=(9, 4))
        names = list(ev.constraints)
        x = np.arange(len(names))
        ax.bar(x - 0.2, [ev.constraints[n] for n in names], 0.4, label='configured design')
        ax.bar(x + 0.2, [ev_opt.constraints.get(n, 0.0) for n in names], 0.4,
               label='structural optimum')
        ax.axhline(1.0, color='r', ls='--', lw=0.8)
        ax.set_xticks(x, [n.replace(' ', '\n', 1) for n in names], fontsize=6)
        ax.set_ylabel('utilisation (<= 1 passes)')
        ax.legend(fontsize=8)
        fig.tight_layout()
        files['constraints'] = 'constraints.png'
        fig.savefig(out / files['constraints'], dpi=110)
        plt.close(fig)
    return files


def _assumed_lines(desc, cfg):
    """Return the one table of every ASSUMED value the sizing and its companions use."""
    drives = desc.sections['design']['drives']['joint2']
    dt = desc.sections['sizing'].get('drive_train', {})
    lim = ', '.join(f'{j} {desc.limits[j].velocity:g} rad/s, {desc.limits[j].acceleration:g} '
                    f'rad/s^2, {desc.limits[j].jerk:g} rad/s^3' for j in MOTOR_JOINTS)
    rows = [
        ['joint velocity, acceleration, jerk limits (`limits:`)', lim,
         'a third of the GM9236 no-load speed (85 rpm at the output, 24 V), derated for load '
         'and safety; the thesis gives none'],
        ['shoulder motors 0.07 m off the arm plane (design.bodies.body1)', '0.07 m',
         'beside the 74 mm tube; not in the thesis'],
        ['turntable structure (design.bodies.body1)', 'massless', 'not sized in the thesis'],
        ['rotor inertia (design.drives)', f'{drives["rotor_inertia_kg_m2"]:g} kg.m^2',
         'order of magnitude of a 52 mm brushed DC armature; catalogue [25] not in the text'],
        ['Coulomb / viscous gearbox friction (design.drives)',
         f'{drives["coulomb_friction_nm"]:g} N.m / {drives["viscous_friction_nm_s_rad"]:g} '
         'N.m.s/rad', 'a few % of the 9 N.m peak; to be identified'],
        ['torque-rate limit (design.drives)',
         f'{drives.get("torque_rate_limit_nm_s", float("nan")):g} N.m/s',
         "the drive's current loop; no data sheet (time-optimal planner)"],
        ['tool deflection limit (sizing.deflection_limit_m)',
         f'{cfg.deflection_limit_m * 1e3:g} mm', 'the thesis states no precision'],
        ['motor continuous torque (sizing.motor)', f'{cfg.motor.motor_continuous_torque_nm} N.m',
         "Ametek Pittman 9233S013 sheet, the 9236's shorter sibling (conservative)"],
        ['gear efficiency (sizing.motor)', f'{cfg.motor.gear_efficiency}',
         'multi-stage spur gearbox'],
        ['motor stall torque (sizing.drive_train)',
         f'{9.0 / (cfg.motor.gear_ratio["joint2"] * cfg.motor.gear_efficiency):.4f} N.m',
         "the thesis's 9 N.m output peak read as the stall torque at the supply voltage"],
        ['supply voltage, motor no-load speed (sizing.drive_train)',
         f'{dt.get("supply_voltage_v", float("nan")):g} V, '
         f'{dt.get("motor_no_load_speed_rad_s", float("nan")):g} rad/s',
         '85 rpm at the 65.5:1 output = 5567 rpm at the motor'],
        ['catalogue gear ratios (sizing.drive_train)',
         ', '.join(f'{r:g}' for r in dt.get('catalogue_ratios', ())),
         'GM9000 family as recalled; the catalogue [25] is not in the thesis text'],
        ['yield strengths of the Table 1.1 materials (sizing.materials)',
         ', '.join(f'{m.name} {m.yield_strength_pa / 1e6:g} MPa' for m in cfg.materials[1:]),
         'handbook minima of the standards named in the config (from their tables as '
         'recalled): sourced, to be checked'],
        ['sinusoidal-jerk law (motion_laws.py)', "r'' = +-8 sin^2(2 pi s)",
         'the thesis names the law without a formula: our definition'],
    ]
    return ['### Every ASSUMED value', '',
            _table(['value', 'used', 'source or reason'], rows), '']


def _material_lines(cfg, runs):
    rows = []
    for m in cfg.materials:
        rows.append([m.name, f'{m.density_kg_m3:g}', f'{m.youngs_modulus_pa / 1e9:g}',
                     f'{m.yield_strength_pa / 1e6:g}',
                     f'{m.youngs_modulus_pa / m.density_kg_m3 / 1e6:.2f}',
                     f'{m.yield_strength_pa / m.density_kg_m3 / 1e3:.1f}'])
    picks = ', '.join(f'{k}: **{v[2].design.material.name}**' for k, v in runs.items())
    return ['Materials (thesis Table 1.1; specific stiffness E/rho and specific strength '
            'sigma_e/rho; yield strengths sourced in config/parabot.yaml):', '',
            _table(['material', 'rho kg/m^3', 'E GPa', 'sigma_e MPa', 'E/rho (MN.m/kg)',
                    'sigma_e/rho (kN.m/kg)'], rows), '',
            f'Material picked by the optimiser: {picks}. The tool deflection (stiffness) '
            'governs both optima and strength is far from binding, so the pick follows the '
            'specific stiffness E/rho of the thin catalogue tubes; at equal E/rho the lighter '
            "material wins on the catalogue's smallest walls (a steel tube cannot be made "
            'thinner than the 1 mm minimum wall, so it carries 3 times the mass of an '
            'aluminium one for the same stiffness need).', '']


def load_diagrams(design, loads, ev):
    """
    Return per body (pose, InternalLoads) at the body's worst static pose of the grid.

    Shear V_y and bending M_z in the arm plane are the analogues of thesis Figs. 4.2/4.3.
    """
    out = {}
    for b in BODIES:
        pose = ev.static_worst[b][1]
        out[b] = (pose, internal_loads(solve_loop(design, *pose, loads).beams[b], 401))
    return out


def _diagrams(out, design, loads, ev, plt):
    fig, axes = plt.subplots(2, 4, figsize=(13, 5.5), sharex='col')
    for k, (b, (pose, il)) in enumerate(load_diagrams(design, loads, ev).items()):
        axes[0, k].plot(il.s_m, il.shear_n[:, 0], 'C0')
        axes[0, k].axhline(0.0, color='k', lw=0.5)
        axes[0, k].set_title(f'{BODY_NAMES[b]}\n{pose_label(pose)}', fontsize=8)
        axes[1, k].plot(il.s_m, il.bending_nm[:, 1], 'C3')
        axes[1, k].axhline(0.0, color='k', lw=0.5)
        axes[1, k].set_xlabel('s along the body (m)')
    axes[0, 0].set_ylabel('shear V (N)')
    axes[1, 0].set_ylabel('bending moment M (N.m)')
    fig.suptitle("Shear and bending-moment diagrams at each body's worst static pose "
                 '(thesis Figs. 4.2/4.3 analogues; load case of section 2)', fontsize=9)
    fig.tight_layout()
    fig.savefig(out / 'load_diagrams.png', dpi=110)
    plt.close(fig)
    return 'load_diagrams.png'


def _diagram_lines(design, loads, ev):
    rows = []
    for b, (pose, il) in load_diagrams(design, loads, ev).items():
        i = int(np.argmax(np.abs(il.bending_nm[:, 1])))
        k = int(np.argmax(np.abs(il.shear_n[:, 0])))
        rows.append([BODY_NAMES[b], pose_label(pose), f'{il.bending_nm[i, 1]:+.3f}',
                     f'{il.s_m[i]:.3f}', f'{il.shear_n[k, 0]:+.2f}', f'{il.s_m[k]:.3f}'])
    return ['Shear and bending-moment diagrams (`load_diagrams.png`), each body at its worst '
            'static pose: the extreme values.', '',
            _table(['body', 'pose', 'M max N.m', 'at s m', 'V max N', 'at s m'], rows), '']


def _evaluation_sections(ev, cfg, title):
    lines = [f'### {title}', '']
    rows = []
    for b in BODIES:
        c, pose = ev.static_worst[b]
        s = c.stress
        rows.append([BODY_NAMES[b], ev.design.sections[b].label(),
                     f'{ev.design.tube_mass_kg(b):.4f}', _fmt(s.normal_pa, 'Pa'),
                     _fmt(s.shear_pa, 'Pa'), _fmt(s.combined_pa, 'Pa'),
                     f'{s.max_compression_n:.1f}',
                     'inf' if c.critical_load_n == math.inf else f'{c.critical_load_n:.4g}',
                     f'{c.utilisation:.4f}', f'{c.margin:.3g}', c.governing,
                     pose_label(pose)])
    lines += ['Static strength, worst pose of the grid (load case: own weights, payload'
              + (', wrist motor' if cfg.include_wrist_motor else '') + f'; Fs = '
              f'{cfg.safety_factor:g}):', '',
              _table(['body', 'section', 'mass kg', 'sigma max', 'tau max',
                      'sqrt(s^2+3t^2)', 'compression N', 'Euler P_cr N', 'utilisation',
                      'margin', 'governs', 'pose'], rows), '']
    rows = []
    for b in BODIES:
        w = ev.dynamic_worst[b]
        rows.append([BODY_NAMES[b], _fmt(w.normal_pa, 'Pa'), _fmt(w.shear_pa, 'Pa'),
                     f'{w.compression_n:.1f}', f'{w.utilisation:.4f}',
                     f'{1 / w.utilisation - 1:.3g}' if w.utilisation else 'inf', w.governing,
                     w.where])
    lines += ['Dynamic strength, worst sample over the demanding trajectories:', '',
              _table(['body', 'sigma max', 'tau max', 'compression N', 'utilisation',
                      'margin', 'governs', 'where'], rows), '']
    d, pose = ev.deflection_worst
    lines += [f'Worst static tool deflection: **{d.magnitude_m * 1e3:.3f} mm** at '
              f'{pose_label(pose)} (limit {cfg.deflection_limit_m * 1e3:g} mm, ASSUMED).', '']
    rows = []
    for j, v in ev.motors.items():
        rows.append([j, f'{v.peak_nm:.3f}', v.peak_where, f'{v.peak_margin:+.3f}',
                     f'{v.static_peak_nm:.3f}', f'{v.rms_nm:.3f}', v.rms_where,
                     f'{v.rms_margin:+.3f}', v.verdict])
    lines += ['Motor check (peak rating from design.drives; continuous rating '
              f'{cfg.motor.continuous_torque_nm:.3f} N.m, ASSUMED):', '',
              _table(['motor', 'peak N.m', 'where', 'peak margin', 'static peak N.m',
                      'RMS N.m (worst move)', 'move', 'RMS margin', 'verdict'], rows), '']
    return lines


def build_report(out, config_path=None, budget=None, optimise=True, progress=None):
    progress = progress or (lambda m: print(m, file=sys.stderr, flush=True))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config_path = Path(config_path or default_config_path())
    desc = load_description(config_path)
    robot = Robot(desc)
    cfg = parse_sizing(desc)
    design, payload = arm_design(desc)
    moves = demanding_moves(desc, cfg.samples_per_move)
    t0 = time.time()
    progress(f'sizing: {len(moves)} moves x {cfg.samples_per_move} samples, '
             f'{len(grid_poses(desc, cfg.pose_grid))} static poses')
    ev = evaluate(robot, design, payload, cfg, moves)
    progress(f'  configured design evaluated in {time.time() - t0:.1f} s')

    L = ['# Sizing report (thesis chapter 4)', '',
         f'Generated by `python -m parabot_model.sizing --out {_shown(out)}` from '
         f'`{_shown(config_path)}`.',
         'SI units; stresses in MPa. Code: `parabot_model/sizing/`; checks against hand '
         'calculations in `test_sizing_*.py`; thesis discrepancies in '
         '`docs/seed-errata.md` (Chapter 4).', '', '## Inputs', '',
         f'- material: rho = {design.material.density_kg_m3:g} kg/m^3, E = '
         f'{design.material.youngs_modulus_pa / 1e9:g} GPa, sigma_e = '
         f'{design.material.yield_strength_pa / 1e6:g} MPa (design.material); Fs = '
         f'{cfg.safety_factor:g} (sizing.safety_factor)',
         f'- lengths d2 = {design.d2_m} m, d3 = {design.d3_m} m, d4 = {design.d4_m} m; '
         f'payload {payload} kg (design.bodies.body4), wrist point masses '
         f'{design.wrist_mass_kg} kg (design.bodies.body3)',
         '- sections: ' + ', '.join(f'{b} {design.sections[b].label()}' for b in BODIES),
         f'- motors: {cfg.motor.name}, peak {cfg.motor.peak_torque_nm["joint2"]:g} N.m at '
         f'the output (design.drives, thesis §4.7.3), ratio '
         f'{cfg.motor.gear_ratio["joint2"]:g}; continuous '
         f'{cfg.motor.continuous_torque_nm:.3f} N.m = {cfg.motor.motor_continuous_torque_nm}'
         f' N.m x {cfg.motor.gear_ratio["joint2"]:g} x {cfg.motor.gear_efficiency} '
         f'({cfg.motor.source})',
         f'- buckling effective-length factors {cfg.k_factors}; deflection limit '
         f'{cfg.deflection_limit_m * 1e3:g} mm (ASSUMED)',
         f'- trajectories: {len(moves)} synchronised quintic moves between the '
         f'{len(feasible_polygon(desc))} vertices of the joint2/joint5 region, at the '
         'velocity/acceleration limits of `limits:` (half of them also sweeping joints 1 and '
         '4 over their range); durations ' + ', '.join(sorted({f'{m.t_s[-1]:.2f}'
                                                              for m in moves})) + ' s',
         '']
    L += _assumed_lines(desc, cfg)
    L += ['Companion reports (same folder): [motor check by motion law](motion_laws.md) '
          '(`python -m parabot_model.sizing.laws`), [drive-train sizing, the gear '
          'ratio](drive_train.md) (`python -m parabot_model.sizing.drive`).', '']
    # thesis comparison
    rows = [[r.quantity, r.equation, r.thesis, _fmt(r.ours, r.unit), r.status, r.note]
            for r in comparison(cfg.safety_factor, cfg.k_factors)]
    L += ["## 1. The thesis's figures (§4.5–4.6), recomputed", '',
          'Thesis load case: 1 kg payload at the wrist, own weights of the tubes, no wrist '
          'motor, arm at home. Sections as printed (D = 64/60 mm; a/b = 26/20, 74/70, '
          '14/10 mm).', '', _table(['quantity', 'eq.', 'thesis', 'recomputed', 'status',
                                    'note'], rows), '']
    td = thesis_design()
    th_loads = static_loads(td, 1.0, False, THESIS_G)
    chk = check_pose(td, *HOME, th_loads, cfg.safety_factor, cfg.k_factors)
    dh = tool_deflection(td, *HOME, th_loads)
    rows = [[BODY_NAMES[b], f'{chk[b].utilisation:.4f}', f'{chk[b].margin:.3g}',
             chk[b].governing, f'{1e3 * dh.bending_m[b][1]:+.4f}',
             f'{1e3 * dh.axial_m[b][1]:+.5f}'] for b in BODIES]
    L += ['Thesis design at home, thesis load case: utilisation and vertical tool '
          'displacement (mm, + up) caused by each body (the thesis leaves both out):', '',
          _table(['body', 'utilisation', 'margin', 'governs', 'bending share mm',
                  'axial share mm'], rows), '',
          f'Total tool deflection at home: {1e3 * dh.total_w_m:+.4f} mm (vertical). The '
          'crank (body 5) bending dominates: its tip deflection is amplified by d4/d3 = '
          f'{td.d4_m / td.d3_m:g} at the tool.', '']
    sol = solve_loop(td, *HOME, th_loads)
    L += [f'Static motor torques at home (thesis case): joint2 {sol.tau2_nm:+.3f} N.m, '
          f'joint5 {sol.tau5_nm:+.3f} N.m.', '']
    L += ['## 2. The configured design (`design:`), full load case', '']
    L += _evaluation_sections(ev, cfg, 'Strength, deflection, motors')
    L += _diagram_lines(design, static_loads(design, payload, cfg.include_wrist_motor,
                                             gravity_m_s2(desc)), ev)
    opt = None
    if optimise:
        raw = load_raw_config(config_path)
        drive = parse_drive_train(desc, cfg)
        runs = {}
        for label, with_motors in (('structural optimum', False), ('full optimum', True)):
            t1 = time.time()
            progress(f'{label}: constraints strength, buckling, deflection'
                     + (', peak motor torque' if with_motors else ''))
            problem, res = optimise_arm(raw, design, payload, cfg, moves,
                                        max_evaluations=budget, progress=progress,
                                        include_motors=with_motors, with_material=True)
            progress(f'  {label}: {res.evaluations} evaluations in {time.time() - t1:.1f} s; '
                     f'{res.stop_text(budget or cfg.max_evaluations)}')
            d_opt = problem.design(res.x)
            r_opt = Robot(parse_description(candidate_config(raw, d_opt)))
            ev_opt = evaluate(r_opt, d_opt, payload, cfg, moves)
            s_acc = acceleration_scale(r_opt, moves, {j: v.static_peak_nm for j, v in
                                                      ev_opt.motors.items()},
                                       cfg.motor.peak_torque_nm)
            runs[label] = (problem, res, ev_opt, s_acc)
        s_conf = acceleration_scale(robot, moves, {j: v.static_peak_nm for j, v in
                                                   ev.motors.items()},
                                    cfg.motor.peak_torque_nm)
        problem = runs['full optimum'][0]
        x0 = problem.nearest(design)
        cols = [('configured design', design, ev, s_conf, None)]
        cols += [(k, v[2].design, v[2], v[3], v[1]) for k, v in runs.items()]
        head = ['']
        descs = []
        for name, d_, ev_, s_, res_ in cols:
            head.append(name)
            descs.append({b: d_.sections[b].label() for b in BODIES})
            descs[-1].update({'d2': f'{d_.d2_m:.3f} m', 'd3': f'{d_.d3_m:.3f} m',
                              'd4': f'{d_.d4_m:.3f} m', 'material': d_.material.name})
        rows = [[k] + [dd[k] for dd in descs] for k in descs[0]]
        rows.append(['moving tube mass'] + [f'{c[1].moving_tube_mass_kg:.4f} kg'
                                            for c in cols])
        rows.append(['total moving mass (tubes + wrist + payload)']
                    + [f'{c[1].moving_tube_mass_kg + c[1].wrist_mass_kg + payload:.4f} kg'
                        for c in cols])
        for key in ('tool deflection', 'peak torque joint1', 'peak torque joint2',
                    'peak torque joint5'):
            rows.append([key + ' (utilisation)'] + [f'{c[2].constraints[key]:.3f}'
                                                    for c in cols])
        rows.append(['strongest body utilisation (static / dynamic)']
                    + [f'{max(c[2].static_worst[b][0].utilisation for b in BODIES):.3f} / '
                       f'{max(c[2].dynamic_worst[b].utilisation for b in BODIES):.3f}'
                       for c in cols])

        def own(c):
            """Return the constraints of the column's own problem (structural: no motors)."""
            if c[0] == 'structural optimum':
                return {k: v for k, v in c[2].constraints.items()
                        if not k.startswith('peak torque')}
            return c[2].constraints

        rows.append(['feasible (its own constraints)']
                    + [str(all(v <= 1.0 for v in own(c).values())) for c in cols])
        rows.append(['worst of its own constraints']
                    + ['{} = {:.3f}'.format(max(own(c), key=own(c).get), max(own(c).values()))
                       for c in cols])
        rows.append(['acceleration limits within the motor peak (x configured; 0: static)']
                    + [f'{c[3]:.3f}' for c in cols])
        for ratio in [r for r in drive.ratios if r >= drive.ratio_cfg][:3]:
            # the gravity torques do not depend on the ratio; the rating is the output stall
            rating = {j: float(drive.stall_nm(ratio)[MOTOR_JOINTS.index(j)])
                      for j in CHECKED_MOTORS}
            vals = [acceleration_scale(robot_at_ratio(raw, c[1], drive, ratio), moves,
                                       {j: v.static_peak_nm for j, v in c[2].motors.items()},
                                       rating) for c in cols]
            rows.append([f'acceleration factor within the motor peak at ratio {ratio:g} '
                         '(reflected rotor inertia x N^2)'] + [f'{v:.3f}' for v in vals])
        rows.append(['evaluations'] + ['-'] + [str(c[4].evaluations) for c in cols[1:]])
        rows.append(['search stopped'] + ['-'] + [
            'converged (local optimum)' if c[4].converged else
            f'budget of {budget or cfg.max_evaluations} spent (not converged)'
            for c in cols[1:]])
        L += ['## 3. Design optimisation', '',
              'Minimise the moving tube mass over the catalogue of `sizing.optimisation` '
              '(outer size and wall of each tube) and the lengths, with d2 + d4 >= '
              f'{cfg.min_reach_m} m, from the thesis design snapped to the catalogue '
              f'({", ".join(f"{k} {v}" for k, v in describe_x(problem, x0).items())}). '
              'optimise.py: penalised discrete coordinate + pair search; candidates are '
              'evaluated on a 5 x 5 pose grid, 101-point deflection integrals and the moves '
              'of the report; each optimum is re-evaluated in full here. Two runs: without '
              'the motor constraint (the structural optimum) and with it. The last rows give '
              'the factor on the configured joint acceleration limits (velocities x its '
              'square root) up to which motors 1, 2, 5 stay within their 9 N.m peak (0: a '
              'static pose already exceeds it).', '',
              _table(head, rows), '']
        unconverged = [k for k, v in runs.items() if not v[1].converged]
        if unconverged:
            L += [f'The {" and the ".join(unconverged)} search stopped on its evaluation '
                  f'budget ({budget or cfg.max_evaluations}, `sizing.optimisation.'
                  'max_evaluations` or `--budget`), not on convergence: a lighter or feasible '
                  'design may be a few moves away. Even a converged run is a local optimum '
                  'of a heuristic search: it does not prove that no catalogue design does '
                  'better.', '']
        for label, (problem, res, ev_opt, _) in runs.items():
            if not res.feasible:
                L += [f'**{label}: no feasible design found** by this search '
                      f'({res.stop_text(budget or cfg.max_evaluations)}); least-penalised '
                      'design shown, worst constraint above. This does not show that none '
                      'exists.', '']
            L += _evaluation_sections(ev_opt, cfg, f'The {label} in full')
        L += _material_lines(cfg, runs)
        opt = (runs['full optimum'][0], runs['structural optimum'][1],
               runs['structural optimum'][2])
    files = _plots(out, robot, design, payload, cfg, moves, ev, opt)
    L += ['## Plots', '']
    L += [f'![{k}]({v})' for k, v in files.items()]
    L += ['']
    (out / 'README.md').write_text('\n'.join(L))
    progress(f'sizing report written to {out / "README.md"} ({time.time() - t0:.1f} s)')
    return ev, opt
