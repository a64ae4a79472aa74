"""
Tests of `make demo`: the summary arithmetic, the plots and one short real run.

`make demo`: the summary arithmetic (demo_analysis) and the plots (demo_plots) on a synthetic
bag, and one short real run (demo).

The synthetic bag has hand-chosen signals: torque A sin(2 pi f t) (peak A, RMS A / sqrt 2 over
whole periods), a constant reference offset on one joint (the tracking error), a known
velocity; the expected numbers follow from those choices, not from the demo's code.
"""

import math
import os
from pathlib import Path
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from parabot_control import bag, demo, demo_analysis, demo_plots
from parabot_control.node_util import installed_robot_config
from parabot_model import load_robot
from parabot_model.description import MOTOR_JOINTS
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

ROOT = Path(__file__).resolve().parents[1]
T0 = 1_800_000_000_000_000_000
ALL = [f'joint{i}' for i in range(1, 8)]


def _stamp(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


def _synthetic_bag(path, robot, extra_diagnostics=()):
    """
    Write a synthetic bag of known signals.

    2 s at 100 Hz: joint1 sweeps at 0.5 rad/s; torques A_j sin(2 pi t); the reference is
    the state plus 0.004 rad on joint5; feedforward 0.9 x the applied torque.
    """
    amp = np.array([2.0, 4.0, 6.0, 1.0])
    home = np.asarray(robot.home, dtype=float)
    with bag.BagWriter(path) as w:
        w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', [QoSProfile(depth=10)])
        w.add_topic('/parabot/reference', 'trajectory_msgs/msg/JointTrajectory',
                    [QoSProfile(depth=10)])
        w.add_topic('/parabot/feedforward', 'sensor_msgs/msg/JointState', [QoSProfile(depth=10)])
        w.add_topic('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray', [QoSProfile(depth=10)])
        for k in range(201):
            t = k * 0.01
            ns = T0 + k * 10_000_000
            q = home + np.array([0.5 * t, 0.0, 0.0, 0.0])
            tau = amp * math.sin(2 * math.pi * t)
            theta = robot.joint_angles(q)
            js = JointState(name=ALL, position=[float(x) for x in theta],
                            velocity=[0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                            effort=[tau[0], tau[1], 0.0, tau[3], tau[2], 0.0, 0.0])
            _stamp(js, ns)
            w.write('/joint_states', serialize_message(js), ns, ns)
            ref = JointTrajectory(joint_names=list(MOTOR_JOINTS), points=[JointTrajectoryPoint(
                positions=[q[0], q[1], q[2] + 0.004, q[3]])])
            _stamp(ref, ns)
            w.write('/parabot/reference', serialize_message(ref), ns, ns)
            ff = JointState(name=['joint1', 'joint2', 'joint5'],
                            effort=[0.9 * tau[0], 0.9 * tau[1], 0.9 * tau[2]])
            _stamp(ff, ns)
            w.write('/parabot/feedforward', serialize_message(ff), ns, ns)
        diag = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='x'),
                                       DiagnosticStatus(level=DiagnosticStatus.OK, name='y')])
        _stamp(diag, T0)
        w.write('/diagnostics', serialize_message(diag), T0, T0)
        for ns, statuses in extra_diagnostics:
            diag = DiagnosticArray(status=list(statuses))
            _stamp(diag, ns)
            w.write('/diagnostics', serialize_message(diag), ns, ns)
    return amp


def test_summary_of_a_synthetic_bag(tmp_path):
    robot = load_robot(installed_robot_config())
    amp = _synthetic_bag(tmp_path / 'syn', robot)
    series = demo_analysis.read_run(tmp_path / 'syn')
    assert series.problems == []
    assert len(series.t_s) == 201 and series.t_s[-1] == 2.0
    # joint5 is the third motor: its effort sits at index 4 of joint1..joint7.
    np.testing.assert_allclose(series.tau[25], amp, rtol=1e-12)    # t = 0.25 s: sin = 1
    run = demo_analysis.Run([demo_analysis.Move('quintic', 'x', T0 + 200_000_000,
                                                T0 + 1_500_000_000, True)])
    motors, margin, per_profile = demo_analysis.summarise(series, robot, run)
    # Window: 0.2 - 0.2 = 0.0 s .. 1.5 + 0.5 = 2.0 s, the whole bag (two full periods).
    assert [m.joint for m in motors] == ['joint1', 'joint2', 'joint5', 'joint4']
    for m, a in zip(motors, amp):
        assert math.isclose(m.peak_torque_nm, a, rel_tol=1e-12)          # sin(pi/2) sampled
        # 200 samples per 2 periods + the endpoint (sin = 0): RMS = a sqrt(100/201)
        assert math.isclose(m.rms_torque_nm, a * math.sqrt(100 / 201), rel_tol=1e-9)
        assert m.torque_limit_nm == 9.0                  # design.drives peak_torque_nm
    assert [m.velocity_limit_rad_s for m in motors] == [3.0, 2.0, 2.0, 4.0]
    assert math.isclose(motors[0].peak_velocity_rad_s, 0.5)
    assert math.isclose(motors[2].max_tracking_error_rad, 0.004, rel_tol=1e-9)
    assert motors[0].max_tracking_error_rad < 1e-12
    assert math.isclose(motors[1].peak_feedforward_nm, 0.9 * amp[1], rel_tol=1e-12)
    assert math.isnan(motors[3].peak_feedforward_nm)
    # joint1 (base yaw) does not change the arm-plane geometry: the margin is home's.
    assert math.isclose(margin[0], robot.singularity_measure(robot.home), rel_tol=1e-9)
    assert series.diagnostics == {'OK': 1, 'WARN': 1, 'ERROR': 0, 'STALE': 0}
    # Moves of one profile only: the peaks of that profile over its span 0.2 .. 1.5 s.
    peaks, dur = per_profile['quintic']
    assert 'jerk_limited' not in per_profile and math.isclose(dur, 1.3)
    np.testing.assert_allclose(peaks, amp, rtol=1e-12)
    written = demo_plots.plot(series, motors, run, tmp_path)
    assert [p.name for p in written] == ['torques.png', 'velocities.png', 'tracking_error.png']
    for p in written:
        assert p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_bad_arguments_are_named():
    r = subprocess.run([sys.executable, '-m', 'parabot_control.demo', '--speed-scale', '1.5'],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and '--speed-scale 1.5' in r.stderr


def test_make_demo_style_run_exits_0(tmp_path):
    """
    A `make demo`-style run at 50 Hz exits 0 with its bag, summary and plots.

    The whole job, at 50 Hz to be light on a shared machine: exit 0, every move ok, a bag
    rosbags reads, the summary and the three plots.
    """
    env = dict(os.environ)
    r = subprocess.run([sys.executable, '-m', 'parabot_control.demo', '--output-dir',
                        str(tmp_path), '--name', 'run', '--rate-hz', '50'],
                       capture_output=True, text=True, timeout=240, env=env, cwd=ROOT)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert out.count(' ok\n') == len(demo.PROFILES) * len(demo.CYCLE), out
    for profile in demo.PROFILES:
        assert f'\n  {profile:12s} moves ' in out and ' N.m): ' in out
    for joint in MOTOR_JOINTS:
        assert f'\n  {joint} ' in out
    assert 'smallest singularity margin' in out
    assert 'smallest clearance to the scene (scene.yaml)' in out     # issue 18
    for name in ('torques.png', 'velocities.png', 'tracking_error.png'):
        assert (tmp_path / 'run' / name).is_file()
    assert 0 < (tmp_path / 'run' / 'arm.gif').stat().st_size <= 2_000_000
    with Reader(tmp_path / 'run') as reader:
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert set(topics) == set(demo.RECORDED)
    assert topics['/joint_states'] > 50 * 10 and topics['/parabot/planned_trajectory'] == \
        len(demo.PROFILES) * len(demo.CYCLE)


def test_summary_names_each_warn_and_error_with_its_reason_and_time(tmp_path, capsys):
    """
    Check that the summary lists every non-OK diagnostic: time, level, status and message.

    A synthetic bag (the one above) plus three arrays at known stamps: two WARN of the
    reference stream (their lateness in the message) and one ERROR; OK statuses are counted,
    not listed. Times are from the first /joint_states stamp (T0).
    """
    robot = load_robot(installed_robot_config())
    path = tmp_path / 'syn'
    extra = []
    for dt_ns, level, name, text in (
            (500_000_000, DiagnosticStatus.WARN, 'dynamics_node: reference stream',
             'reference arrived 12.3 ms after its stamp'),
            (1_250_000_000, DiagnosticStatus.ERROR, 'dynamics_node: reference input',
             'dropped reference: reference.points[0].positions (joint2) = nan'),
            (1_750_000_000, DiagnosticStatus.WARN, 'dynamics_node: reference stream',
             'reference arrived 8.1 ms after its stamp')):
        extra.append((T0 + dt_ns, [
            DiagnosticStatus(level=level, name=name, message=text),
            DiagnosticStatus(level=DiagnosticStatus.OK, name='dynamics_node: singularity',
                             message='ok')]))
    _synthetic_bag(path, robot, extra)
    series = demo_analysis.read_run(path)
    assert series.diagnostics == {'OK': 4, 'WARN': 3, 'ERROR': 1, 'STALE': 0}
    lines = demo_analysis.notice_lines(series.notices)
    assert lines == [
        '    t =   0.00 s  WARN  x: ',
        '    t =   0.50 s  WARN  dynamics_node: reference stream: reference arrived 12.3 ms '
        'after its stamp',
        '    t =   1.25 s  ERROR dynamics_node: reference input: dropped reference: '
        'reference.points[0].positions (joint2) = nan',
        '    t =   1.75 s  WARN  dynamics_node: reference stream: reference arrived 8.1 ms '
        'after its stamp']
    many = [(0.1 * k, 'WARN', 's', f'm{k}') for k in range(20)]
    cut = demo_analysis.notice_lines(many, most=5)
    assert len(cut) == 5 and cut[-1] == "    ... and 16 more (all in the bag's /diagnostics)"
    run = demo_analysis.Run([demo_analysis.Move('quintic', 'x', T0 + 200_000_000,
                                                T0 + 1_500_000_000, True)])
    motors, margin, per_profile = demo_analysis.summarise(series, robot, run)
    demo_analysis.print_summary(motors, margin, per_profile, series, path, (0.0, 2.0))
    out = capsys.readouterr().out
    assert '3 WARN, 1 ERROR' in out and all(line in out for line in lines)
