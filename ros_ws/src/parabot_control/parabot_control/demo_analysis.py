"""
The analysis of a demo run: the bag read back, the per-motor summary and its report.

What `make demo` prints after the cycle: from the recorded /joint_states (simulated state and
applied torque), /parabot/reference, /parabot/feedforward and /diagnostics, per motor the
peak and RMS torque against the drive's peak torque, the peak feedforward, the peak velocity
against its limit, the maximum tracking error (reference - state) over the cycle, and the
smallest singularity margin. Pure arithmetic on the bag: no node, no DDS.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
from typing import Dict, List

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from parabot_model.description import MOTOR_JOINTS
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from . import bag
from .conversions import time_to_ns


def say(text):
    """Print one line of the demo's report."""
    print(f'demo: {text}', flush=True)


@dataclass
class Move:
    """One Move goal of the cycle: profile, target, wall-clock span, outcome."""

    profile: str
    target: str
    start_ns: int
    end_ns: int = 0
    ok: bool = False
    message: str = ''


@dataclass
class Run:
    """The moves of a demo run, in order."""

    moves: List[Move] = field(default_factory=list)


@dataclass
class Series:
    """The signals of a demo bag, times in s since the first /joint_states stamp."""

    t_s: np.ndarray           # since the first /joint_states stamp
    q: np.ndarray             # (N, 4) simulated motor angles, rad
    qd: np.ndarray            # (N, 4) rad/s
    tau: np.ndarray           # (N, 4) applied motor torque, N.m
    q_ref: np.ndarray         # (N, 4) reference interpolated at t_s (NaN outside)
    t_ff_s: np.ndarray        # /parabot/feedforward times, same origin
    tau_ff: np.ndarray        # (M, 3) feedforward torques joint1, joint2, joint5, N.m
    t0_ns: int
    diagnostics: Dict[str, int]
    counts: Dict[str, int]
    problems: list
    # every non-OK diagnostic status: (t_s, level, name, message), t_s = the array's stamp
    notices: list = field(default_factory=list)


def read_run(bag_dir) -> Series:
    """Read a demo bag back into its signals (motor joints in MOTOR_JOINTS order)."""
    reader = bag.BagReader(bag_dir)
    t, q, qd, tau = [], [], [], []
    t_ref, q_ref = [], []
    t_ff, tau_ff = [], []
    diag = {'OK': 0, 'WARN': 0, 'ERROR': 0, 'STALE': 0}
    levels = {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}
    counts = {}
    notices = []
    for m in reader.messages():
        counts[m.topic] = counts.get(m.topic, 0) + 1
        if m.topic == '/joint_states':
            js = deserialize_message(m.data, JointState)
            idx = [list(js.name).index(j) for j in MOTOR_JOINTS]
            t.append(time_to_ns(js.header.stamp))
            q.append([js.position[i] for i in idx])
            qd.append([js.velocity[i] for i in idx] if js.velocity else [0.0] * 4)
            tau.append([js.effort[i] for i in idx] if js.effort else [0.0] * 4)
        elif m.topic == '/parabot/reference':
            ref = deserialize_message(m.data, JointTrajectory)
            if ref.points:
                idx = [list(ref.joint_names).index(j) for j in MOTOR_JOINTS]
                t_ref.append(time_to_ns(ref.header.stamp))
                q_ref.append([ref.points[0].positions[i] for i in idx])
        elif m.topic == '/parabot/feedforward':
            ff = deserialize_message(m.data, JointState)
            idx = [list(ff.name).index(j) for j in MOTOR_JOINTS[:3]]
            t_ff.append(time_to_ns(ff.header.stamp))
            tau_ff.append([ff.effort[i] for i in idx])
        elif m.topic == '/diagnostics':
            array = deserialize_message(m.data, DiagnosticArray)
            for s in array.status:
                level = s.level[0] if isinstance(s.level, bytes) else int(s.level)
                diag[levels.get(level, 'ERROR')] += 1
                if level != 0:
                    notices.append((time_to_ns(array.header.stamp), levels.get(level, 'ERROR'),
                                    s.name, s.message))
    t = np.array(t, dtype=np.int64)
    order = np.argsort(t, kind='stable')
    t = t[order]
    t0 = int(t[0]) if len(t) else 0
    q, qd, tau = (np.array(a, dtype=float).reshape(-1, 4)[order] for a in (q, qd, tau))
    t_ref = np.array(t_ref, dtype=np.int64)
    q_ref = np.array(q_ref, dtype=float).reshape(-1, 4)
    ro = np.argsort(t_ref, kind='stable')
    t_ref, q_ref = t_ref[ro], q_ref[ro]
    q_ref_at = np.full_like(q, np.nan)
    if len(t_ref) >= 2:
        x = (t - t0) / 1e9
        xr = (t_ref - t0) / 1e9
        inside = (x >= xr[0]) & (x <= xr[-1])
        for j in range(4):
            q_ref_at[inside, j] = np.interp(x[inside], xr, q_ref[:, j])
    t_ff = (np.array(t_ff, dtype=np.int64) - t0) / 1e9
    tau_ff = np.array(tau_ff, dtype=float).reshape(-1, 3)
    notices = sorted(((ns - t0) / 1e9, level, name, text) for ns, level, name, text in notices)
    return Series((t - t0) / 1e9, q, qd, tau, q_ref_at, t_ff, tau_ff, t0, diag, counts,
                  list(reader.problems), notices)


@dataclass
class MotorSummary:
    """The summary of one motor over the cycle."""

    joint: str
    peak_torque_nm: float
    rms_torque_nm: float
    torque_limit_nm: float
    peak_velocity_rad_s: float
    velocity_limit_rad_s: float
    max_tracking_error_rad: float
    peak_feedforward_nm: float    # NaN for joint4 (not on /parabot/feedforward)


def cycle_window(series: Series, run: Run):
    """
    Return (start, end) in s of the pick-and-place cycle.

    From the first move's start - 0.2 s to the last move's end + 0.5 s (the start-up before
    the first move is left out of the summary).
    """
    if not run.moves:
        return float(series.t_s[0]), float(series.t_s[-1])
    return ((run.moves[0].start_ns - series.t0_ns) / 1e9 - 0.2,
            (run.moves[-1].end_ns - series.t0_ns) / 1e9 + 0.5)


def summarise(series: Series, robot, run: Run):
    """Return (motor summaries, (smallest margin, at t), {profile: (peaks, time moving)})."""
    limits = np.asarray(robot.inertial_model.drive_vector('peak_torque_nm'), dtype=float)
    vlim = [robot.description.limits[j].velocity for j in MOTOR_JOINTS]
    a, b = cycle_window(series, run)
    w = (series.t_s >= a) & (series.t_s <= b)
    wff = (series.t_ff_s >= a) & (series.t_ff_s <= b)
    err = (series.q_ref - series.q)[w]
    tau, qd, q = series.tau[w], series.qd[w], series.q[w]
    motors = []
    for j, name in enumerate(MOTOR_JOINTS):
        e = err[:, j]
        e = e[np.isfinite(e)]
        ff = (float(np.max(np.abs(series.tau_ff[wff, j]))) if j < 3 and wff.any()
              else float('nan'))
        motors.append(MotorSummary(
            name, float(np.max(np.abs(tau[:, j]))), float(np.sqrt(np.mean(tau[:, j] ** 2))),
            float(limits[j]), float(np.max(np.abs(qd[:, j]))), float(vlim[j]),
            float(np.max(np.abs(e))) if len(e) else float('nan'), ff))
    t_w = series.t_s[w]
    step = max(1, len(q) // 2000)
    margins = [(float(robot.singularity_measure(q[i])), float(t_w[i]))
               for i in range(0, len(q), step)]
    per_profile = {}
    for profile in dict.fromkeys(m.profile for m in run.moves):   # in the order they ran
        spans = [((m.start_ns - series.t0_ns) / 1e9, (m.end_ns - series.t0_ns) / 1e9)
                 for m in run.moves if m.profile == profile]
        if not spans:
            continue
        mask = np.zeros(len(series.t_s), dtype=bool)
        for a, b in spans:
            mask |= (series.t_s >= a) & (series.t_s <= b)
        if mask.any():
            per_profile[profile] = (np.max(np.abs(series.tau[mask]), axis=0),
                                    sum(b - a for a, b in spans))
    return motors, min(margins) if margins else (float('nan'), 0.0), per_profile


def notice_lines(notices, most=12):
    """
    Return one line per non-OK diagnostic: time (s since the first state), level, status, why.

    At most `most` lines; beyond, the first most - 1 and a count of the rest (all are in the
    bag's /diagnostics).
    """
    shown = notices if len(notices) <= most else notices[:most - 1]
    lines = [f'    t = {t:6.2f} s  {level:5s} {name}: {text}' for t, level, name, text in shown]
    if len(shown) < len(notices):
        lines.append(f"    ... and {len(notices) - len(shown)} more (all in the bag's "
                     f'/diagnostics)')
    return lines


def print_summary(motors, margin, per_profile, series, bag_dir, window, allowed_nm=None):
    """Print the summary table of a run (allowed_nm: peak x torque_margin per motor)."""
    say(f'summary per motor over the cycle (t = {window[0]:.1f} .. {window[1]:.1f} s; applied '
        f'torque = /joint_states effort of the dynamic simulation, feedforward = '
        f'/parabot/feedforward, error = reference - state):')
    print(f'  {"motor":7s} {"peak |tau|":>11s} {"RMS tau":>9s} {"limit":>7s} {"peak/limit":>10s}'
          f' {"peak |ff|":>10s} {"peak |qd|":>10s} {"qd limit":>9s} {"max |e|":>11s}')
    for m in motors:
        ff = '      n/a' if math.isnan(m.peak_feedforward_nm) else \
            f'{m.peak_feedforward_nm:6.3f} Nm'
        print(f'  {m.joint:7s} {m.peak_torque_nm:8.3f} Nm {m.rms_torque_nm:6.3f} Nm '
              f'{m.torque_limit_nm:4.1f} Nm {100 * m.peak_torque_nm / m.torque_limit_nm:8.1f} % '
              f'{ff:>10s} {m.peak_velocity_rad_s:6.3f} r/s {m.velocity_limit_rad_s:5.2f} r/s '
              f'{1e3 * m.max_tracking_error_rad:7.3f} mrad')
    for m in motors:
        if not math.isnan(m.peak_feedforward_nm) and \
                m.peak_torque_nm > 1.25 * m.peak_feedforward_nm + 0.5:
            print(f'  note: {m.joint} applied torque peaks far above its feedforward: the sim '
                  f'or the reference stream missed ticks (CPU load?); try a lower --rate-hz')
            break
    for profile, (peaks, dur) in per_profile.items():
        line = (f'  {profile:12s} moves {dur:5.2f} s, peak |tau| '
                + ', '.join(f'{j} {p:.3f}' for j, p in zip(MOTOR_JOINTS, peaks)) + ' N.m')
        if allowed_nm is not None:
            line += ('; of the limit (peak x torque_margin, ' + ', '.join(
                f'{a:.2f}' for a in allowed_nm) + ' N.m): ' + ', '.join(
                f'{100 * p / a:.0f} %' for p, a in zip(peaks, allowed_nm)))
        print(line)
    print(f'  smallest singularity margin {margin[0]:.3f} (0 = singular) at t = {margin[1]:.2f} s')
    d = series.diagnostics
    print(f'  /diagnostics statuses: {d["OK"]} OK, {d["WARN"]} WARN, {d["ERROR"]} ERROR, '
          f'{d["STALE"]} STALE')
    for line in notice_lines(series.notices):
        print(line)
    size = sum(f.stat().st_size for f in Path(bag_dir).iterdir() if f.suffix == '.mcap')
    print(f'  bag {bag_dir}: ' + ', '.join(f'{t} {n}' for t, n in sorted(series.counts.items()))
          + f' messages; {size / 1024:.0f} KiB')
