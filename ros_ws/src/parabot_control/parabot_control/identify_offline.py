"""
Identification from bags (python -m parabot_control.identify, parabot_control.identify_run).

Reading /joint_states from our bags, the identification itself (parabot_model.identification),
identified.yaml, report.md + PNG and summary.json written all or nothing. No ROS: the
end-to-end run (identify_run) and the command line (identify) both call this module.
"""

import json
import os
from pathlib import Path
import shutil
import tempfile
import time

import numpy as np
from parabot_model import identification as idn
from parabot_model import load_robot
from parabot_model.description import MOTOR_JOINTS
from parabot_model.regressor import base_parameters, N_STANDARD, STANDARD_NAMES, \
    standard_vector, unit_of
import yaml

from . import bag

VALIDATED = ('joint1', 'joint2', 'joint5')      # the motors of the acceptance (dynamics_node's)
EXCITATION_PERIOD_S = 8.0
EXCITATION_PERIODS = 2


def say(text):
    print(f'identify: {text}', flush=True)


class BagError(Exception):
    """A bag that cannot be identified from: the message names the bag and what is missing."""


# --------------------------------------------------------------------------------------------
# bags
def read_samples(path) -> idn.Samples:
    """Return the motor signals of a bag's /joint_states (BagError naming what is missing)."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from .conversions import time_to_ns
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    try:
        reader = bag.BagReader(path)
        info = reader.info()
    except Exception as exc:        # the reader names the problem
        raise BagError(f'{path}: not a readable bag ({exc})') from None
    if '/joint_states' not in info.topics:
        raise BagError(f'{path}: no /joint_states topic (topics: '
                       f'{", ".join(sorted(info.topics)) or "none"})')
    t, q, qd, tau = [], [], [], []
    for m in reader.messages(['/joint_states']):
        js = deserialize_message(m.data, JointState)
        names = list(js.name)
        if not all(j in names for j in MOTOR_JOINTS):
            continue
        if len(js.effort) != len(names):
            raise BagError(f'{path}: /joint_states carries no effort (the torque the drives '
                           f'applied is what the identification fits)')
        if len(js.velocity) != len(names):
            raise BagError(f'{path}: /joint_states carries no velocity')
        idx = [names.index(j) for j in MOTOR_JOINTS]
        t.append(time_to_ns(js.header.stamp))
        q.append([js.position[i] for i in idx])
        qd.append([js.velocity[i] for i in idx])
        tau.append([js.effort[i] for i in idx])
    if not t:
        raise BagError(f'{path}: /joint_states has no message naming the motor joints '
                       f'{", ".join(MOTOR_JOINTS)}')
    t = np.array(t, dtype=np.int64)
    order = np.argsort(t, kind='stable')
    t, keep = np.unique(t[order], return_index=True)
    arrays = [np.array(a, dtype=float)[order][keep] for a in (q, qd, tau)]
    s = idn.Samples((t - t[0]) * 1e-9, *arrays)
    reason = idn.check_samples(s)
    if reason:
        raise BagError(f'{path}: /joint_states {reason}')
    return s


# --------------------------------------------------------------------------------------------
# identification from bags
def identify_bags(robot, config_path, loaded, unloaded, validation, out_dir, cond_max,
                  plant=None):
    """
    Identify from bags and write the results into out_dir (all or nothing).

    Returns the summary dict. BagError / ValueError name the problem; nothing is written then.
    """
    t0 = time.monotonic()
    base = base_parameters(robot)
    say(f'{base.count} base parameters (of {N_STANDARD} standard)')
    prep = {}
    for label, paths in (('loaded', loaded), ('unloaded', unloaded),
                         ('validation', validation)):
        prep[label] = []
        for p in paths:
            s = read_samples(p)
            say(f'read {p}: {len(s.t)} samples, {s.t[-1]:.1f} s ({label})')
            prep[label].append(idn.prepare(s))
    try:
        ident = idn.identify_arm(robot, base, prep['loaded'], prep['unloaded'], cond_max,
                                 progress=say)
    except ValueError as exc:
        raise BagError(f'{", ".join(str(p) for p in loaded + unloaded)}: {exc}') from None
    say(f'cond(W) of the records {ident.condition_number:.1f} (threshold {cond_max:g})')
    if ident.payload is not None:
        say(f'payload {ident.payload[0]:.4f} kg (std {ident.payload_std[0]:.4f})')
    phi, note = idn.consistent_arm(robot, ident)
    say(f'physically consistent standard set: {note}')
    nominal_cfg = yaml.safe_load(Path(config_path).read_text())
    ratios = [robot.dynamics.model.drives[j].gear_ratio for j in MOTOR_JOINTS]
    cfg = idn.identified_config(nominal_cfg, phi, ratios)
    phi_nom = standard_vector(robot.dynamics.model)
    beta_nom = base.values(phi_nom)
    beta_phys = base.values(phi)
    truth = None
    if plant is not None:
        truth = base.values(standard_vector(plant.dynamics.model))
    motors = {}
    plots = []
    for p in prep['validation']:
        rows = idn.validation_rows(robot, base, p, ident.delay_s)
        ok = rows.mask.all(axis=1)
        meas = rows.yf
        pred, pred_c, pred_n = (rows.Wf @ b for b in (ident.beta, beta_phys, beta_nom))
        plots.append((rows, meas, pred_c, pred_n))
        say(f'validation: {int(ok.sum())} of {len(ok)} rows away from gaps in the stamps')
        meas, pred, pred_c, pred_n = (a[ok] for a in (meas, pred, pred_c, pred_n))
        for k, j in enumerate(MOTOR_JOINTS):
            motors[j] = {'validation_rms_error_nm': float(idn.rms(pred_c[:, k] - meas[:, k])),
                         'validation_rms_torque_nm': float(idn.rms(meas[:, k])),
                         'nominal_rms_error_nm': float(idn.rms(pred_n[:, k] - meas[:, k])),
                         'least_squares_rms_error_nm': float(idn.rms(pred[:, k] - meas[:, k]))}
    summary = {
        'motors': motors,
        'payload_mass_kg': float(ident.payload[0]) if ident.payload is not None else
        float(phi[STANDARD_NAMES.index('M4')]),
        'payload_mass_std_kg': float(ident.payload_std[0]) if ident.payload is not None
        else None,
        'condition_number': ident.condition_number,
        'condition_threshold': cond_max,
        'torque_delay_s': ident.delay_s,
        'base_parameters': [
            {'name': n, 'expression': base.expression(i), 'unit': unit_of(
                STANDARD_NAMES[base.independent[i]]),
             'identified': float(ident.beta[i]), 'std': float(ident.std[i]),
             'rel_std_pct': float(ident.rel_std_pct[i]), 'nominal': float(beta_nom[i]),
             'consistent': float(beta_phys[i]),
             'truth': None if truth is None else float(truth[i])}
            for i, n in enumerate(base.names)],
        'consistency': note,
        'bags': {k: [str(p) for p in v] for k, v in (('loaded', loaded), ('unloaded', unloaded),
                                                     ('validation', validation))},
    }
    # write everything in a scratch directory first, then move the files in: all or nothing
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix='.identify-', dir=out_dir))
    try:
        ypath = tmp / 'identified.yaml'
        ypath.write_text('# parabot: identified by python -m parabot_control.identify '
                         f'({time.strftime("%Y-%m-%d %H:%M:%S")}) from '
                         f'{", ".join(str(p) for p in loaded)}; see report.md\n'
                         + yaml.safe_dump(cfg, sort_keys=False))
        check = load_robot(ypath)          # what dynamics_node will do with it
        if not check.dynamics.uses_generated_code:
            say(f'note: identified.yaml runs the slow dynamics: '
                f'{check.dynamics.fast_path_reason[:160]}')
        png = _plot(plots, tmp / 'validation_torques.png')
        (tmp / 'report.md').write_text(_report(summary, base, ident, phi, phi_nom, png))
        (tmp / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
        for f in tmp.iterdir():
            os.replace(f, out_dir / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    say(f'wrote {out_dir}/identified.yaml, report.md, validation_torques.png, summary.json '
        f'({time.monotonic() - t0:.1f} s)')
    return summary


def _plot(plots, path):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    for rows, meas, pred, pred_n in plots[:1]:
        t = rows.t
        for k, j in enumerate(MOTOR_JOINTS):
            ax = axes[k]
            ax.plot(t, meas[:, k], 'k', lw=1.2, label='measured (filtered)')
            ax.plot(t, pred[:, k], 'C0', lw=1.0, label='identified')
            ax.plot(t, pred_n[:, k], 'C3--', lw=0.8, label='nominal model')
            ax.set_ylabel(f'{j} N.m')
            ax.grid(alpha=0.3)
        axes[0].legend(loc='upper right', fontsize=8)
        axes[-1].set_xlabel('t (s), held-out validation bag')
    fig.suptitle('Motor torque: measured vs predicted (held-out bag)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path.name


def tracking_section(summary) -> str:
    """Return the report's section on the tracking of the validation cycle (end to end)."""
    tr = summary['tracking']
    lines = ['', '## Tracking of the validation cycle (same plant)', '',
             '| motor | RMS error nominal ff mrad | RMS error identified ff mrad |',
             '|---|---|---|']
    for j in MOTOR_JOINTS:
        lines.append(f'| {j} | {1e3 * tr["nominal_rms_rad"][j]:.3f} | '
                     f'{1e3 * tr["identified_rms_rad"][j]:.3f} |')
    lines.append(f'\nMotors {", ".join(VALIDATED)} together: '
                 f'{1e3 * tr["nominal_rms_125_rad"]:.3f} -> '
                 f'{1e3 * tr["identified_rms_125_rad"]:.3f} mrad '
                 f'({tr["reduction_pct"]:.1f} % less), live (two runs of the bring-up: the '
                 f"real-time simulation under this machine's load differs between them).")
    if 'replay_nominal_rms_125_rad' in tr:
        lines.append(f'\nThe recorded reference of the nominal validation run replayed '
                     f'offline on the same plant (parabot_model.simulation.simulate_plan, '
                     f'same PD, feedforward of joints 1, 2, 5 and 4 from the model, no '
                     f'real-time load): {1e3 * tr["replay_nominal_rms_125_rad"]:.3f} -> '
                     f'{1e3 * tr["replay_identified_rms_125_rad"]:.3f} mrad '
                     f'({tr["replay_reduction_pct"]:.1f} % less); per motor '
                     + ', '.join(f'{j} {1e3 * tr["replay_nominal_rms_rad"][j]:.3f} -> '
                                 f'{1e3 * tr["replay_identified_rms_rad"][j]:.3f}'
                                 for j in MOTOR_JOINTS) + ' mrad.')
    return '\n'.join(lines) + '\n\n'


def _report(summary, base, ident, phi, phi_nom, png):
    lines = ['# Dynamic identification of parabot', '',
             'Method: inverse dynamic model least squares (Gautier & Khalil) on the base '
             'regressor (parabot_model.regressor), zero-phase Butterworth filtering of q, qd '
             'and parallel filtering of W and tau, qdd by a 4th-order central difference of '
             'the filtered velocity, torque delay fitted '
             f'({summary["torque_delay_s"] * 1e3:+.1f} ms), weighted least squares '
             '(parabot_model.identification). Physically consistent standard set: '
             f'{summary["consistency"]}.', '',
             f'cond(W) of the records: {summary["condition_number"]:.1f} (refused above '
             f'{summary["condition_threshold"]:g})', '',
             f'Payload mass: {summary["payload_mass_kg"]:.4f} kg'
             + (f' (std {summary["payload_mass_std_kg"]:.4f} kg, from the records without '
                f'and with it)' if summary['payload_mass_std_kg'] is not None else
                ' (one loaded record only: the payload cannot be told from body 3; this is '
                "the consistent set's split, driven by the prior)"), '',
             '## Held-out validation (torque)', '', f'![validation]({png})', '',
             '| motor | RMS torque N.m | RMS error identified N.m | % | RMS error nominal '
             'N.m | % |', '|---|---|---|---|---|---|']
    for j, m in summary['motors'].items():
        rt = m['validation_rms_torque_nm']
        lines.append(f'| {j} | {rt:.3f} | {m["validation_rms_error_nm"]:.4f} | '
                     f'{100 * m["validation_rms_error_nm"] / rt:.2f} | '
                     f'{m["nominal_rms_error_nm"]:.4f} | '
                     f'{100 * m["nominal_rms_error_nm"] / rt:.2f} |')
    if 'tracking' in summary:
        lines += tracking_section(summary).rstrip('\n').split('\n')
    lines += ['', '## Base parameters', '',
              '| name | expression | identified | rel std % | nominal | consistent set | '
              'truth |', '|---|---|---|---|---|---|---|']
    for b in summary['base_parameters']:
        truth = '' if b['truth'] is None else f'{b["truth"]:.5g}'
        lines.append(f'| {b["name"]} | {b["expression"]} | {b["identified"]:.5g} {b["unit"]} | '
                     f'{b["rel_std_pct"]:.3g} | {b["nominal"]:.5g} | {b["consistent"]:.5g} | '
                     f'{truth} |')
    lines += ['', '## Standard parameters (physically consistent set, identified.yaml)', '',
              '| parameter | nominal | identified |', '|---|---|---|']
    for k, n in enumerate(STANDARD_NAMES):
        lines.append(f'| {n} | {phi_nom[k]:.5g} | {phi[k]:.5g} {unit_of(n)} |')
    return '\n'.join(lines) + '\n'
