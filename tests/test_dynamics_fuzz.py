"""
dynamics_node under abuse (issue 16.4): references with absurd magnitudes, over real DDS.

The node runs in its own process (config/dynamics_node.yaml); this process sends the
references and records /parabot/feedforward, /effort_controller/commands and /diagnostics.
Every reference carries a stamp of its own, so a feedforward is traced to the reference that
caused it. Asserted over >= 1000 absurd references (huge finite values, NaN and inf, wrong
lengths, unknown, duplicate and missing names, wrong point counts, positions outside the
limits): no feedforward or command for any of them, every published torque finite and within
its drive's peak torque (read from config/parabot.yaml here), every one counted as an ERROR
in /diagnostics, and a good reference sent at any point answered within 1 s.
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from parabot_control.processes import config_dir
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

MOTORS = ['joint1', 'joint2', 'joint5', 'joint4']
HOME = [0.0, -math.pi / 2, -math.pi, 0.0]
INPUT = 'dynamics_node: reference input'
TORQUE = 'dynamics_node: motor torque'


def drive_peaks():
    """peak_torque_nm of joint1, joint2, joint5 as written in config/parabot.yaml."""
    raw = yaml.safe_load((config_dir() / 'parabot.yaml').read_text())
    return np.array([raw['design']['drives'][j]['peak_torque_nm'] for j in MOTORS[:3]])


class Peer:
    """Sends references; records what comes back."""

    def __init__(self, context):
        self.node = rclpy.create_node('dynamics_fuzz_peer', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.pub = self.node.create_publisher(JointTrajectory, '/parabot/reference', 100)
        self.ff, self.cmd, self.diag = [], [], []
        self.ff_at = {}                 # stamp (ns) -> arrival (monotonic s)
        self.node.create_subscription(JointState, '/parabot/feedforward', self._on_ff, 1000)
        self.node.create_subscription(Float64MultiArray, '/effort_controller/commands',
                                      lambda m: self.cmd.append(list(m.data)), 1000)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      lambda m: self.diag.append(m), 1000)
        self.stamp_ns = 1_000_000_000

    def _on_ff(self, msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.ff.append((stamp, list(msg.effort)))
        self.ff_at[stamp] = time.monotonic()

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.002)

    def send(self, names=MOTORS, positions=HOME, velocities=(0.0,) * 4,
             accelerations=(0.0,) * 4, points=1):
        """Publish one reference with the next unique stamp; returns the stamp."""
        self.stamp_ns += 1_000_000
        msg = JointTrajectory()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self.stamp_ns, 1_000_000_000)
        msg.joint_names = list(names)
        msg.points = [JointTrajectoryPoint(positions=[float(v) for v in positions],
                                           velocities=[float(v) for v in velocities],
                                           accelerations=[float(v) for v in accelerations])
                      for _ in range(points)]
        self.pub.publish(msg)
        return self.stamp_ns

    def answered_within(self, stamp, timeout_s):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if stamp in self.ff_at:
                return True
            self.executor.spin_once(timeout_sec=0.005)
        return False

    def statuses(self, name):
        return [s for a in self.diag for s in a.status if s.name == name]

    def dropped_total(self):
        return sum(int({kv.key: kv.value for kv in s.values}['dropped in window'])
                   for s in self.statuses(INPUT))

    def destroy(self):
        self.node.destroy_node()


@pytest.fixture
def dynamics(ros_context, node_processes, tmp_path):
    """Yield a running dynamics_node (its own process) and a peer that it answers."""
    log = tmp_path / 'dynamics_node.log'
    proc = node_processes('dynamics_node', None, [
        '--params-file', str(config_dir() / 'dynamics_node.yaml'),
        '-p', 'diagnostics_period_s:=0.2'], log_path=log)
    peer = Peer(ros_context)
    end = time.monotonic() + 30.0
    while not peer.ff and time.monotonic() < end:
        assert proc.running(), log.read_text()
        peer.send()
        peer.spin_for(0.1)
    assert peer.ff, log.read_text()
    peer.spin_for(0.5)
    yield proc, peer
    peer.destroy()


def absurd_references(rng, n):
    """Return n (label, kwargs) of references no drive may follow, in a shuffled mix of kinds."""
    huge = [1e6, 1e15, 1e200, 1e308, -1e308, 1.7976931348623157e308, -3.3e250]
    bad_float = [math.nan, math.inf, -math.inf]
    kinds = []
    for k in range(n):
        kind = k % 11
        j = int(rng.integers(4))
        pos, vel, acc = list(HOME), [0.0] * 4, [0.0] * 4
        if kind == 0:
            vel[j] = float(rng.choice(huge)) * float(rng.choice([1, -1]))
            kinds.append(('huge velocity', {'velocities': vel}))
        elif kind == 1:
            acc[j] = float(rng.choice(huge)) * float(rng.choice([1, -1]))
            kinds.append(('huge acceleration', {'accelerations': acc}))
        elif kind == 2:
            pos[j] = float(rng.choice(huge))
            kinds.append(('huge position', {'positions': pos}))
        elif kind == 3:
            field = [pos, vel, acc][int(rng.integers(3))]
            field[j] = float(rng.choice(bad_float))
            kinds.append(('nan/inf', {'positions': pos, 'velocities': vel,
                                      'accelerations': acc}))
        elif kind == 4:
            # just beyond 50 x the limits (joint1 3 rad/s, 6 rad/s^2 in config/parabot.yaml)
            vel[0] = 150.0 * (1.0 + 1e-6 + rng.uniform(0.0, 10.0))
            acc[0] = 300.0 * (1.0 + 1e-6 + rng.uniform(0.0, 10.0))
            kinds.append(('beyond 50 x limits', {'velocities': vel, 'accelerations': acc}))
        elif kind == 5:
            pos[0] = float(rng.choice([1, -1])) * rng.uniform(2.97, 100.0)   # > 170 deg
            kinds.append(('outside the limits', {'positions': pos}))
        elif kind == 6:
            # (empty velocities or accelerations are a position-only reference: valid)
            length = int(rng.choice([1, 2, 3, 5, 7]))
            which = ['positions', 'velocities', 'accelerations'][int(rng.integers(3))]
            kinds.append(('wrong length', {which: ([0.5] * length)}))
        elif kind == 7:
            names = list(MOTORS)
            names[j] = str(rng.choice(['joint9', '', 'JOINT1', 'joint0', 'link1', 'joint1 ']))
            kinds.append(('unknown name', {'names': names}))
        elif kind == 8:
            names = list(MOTORS)
            names[j] = MOTORS[(j + 1) % 4]
            kinds.append(('duplicate name', {'names': names}))
        elif kind == 9:
            names = MOTORS[:3] if rng.integers(2) else ['joint1', 'joint2', 'joint3', 'joint4']
            kinds.append(('missing motor', {'names': names, 'positions': HOME[:len(names)],
                                            'velocities': [0.0] * len(names),
                                            'accelerations': [0.0] * len(names)}))
        else:
            kinds.append(('point count', {'points': int(rng.choice([0, 2, 3]))}))
    order = rng.permutation(n)
    return [kinds[i] for i in order]


def send_all(peer, rng, absurd, record):
    """
    Send the absurd references paced like the 250 Hz stream, a good one every 50.

    Send the absurd references paced like the 250 Hz stream (the node's queue is 10 deep),
    a good one after every 50 (each answered within 1 s); record stamps, labels and the good
    ones' answer times.
    """
    for k, (label, kwargs) in enumerate(absurd):
        stamp = peer.send(**kwargs)
        record['absurd'][stamp] = (label, repr(kwargs))
        record['labels'][label] = record['labels'].get(label, 0) + 1
        if k % 50 == 49:           # a good reference, answered within 1 s at any point
            q = np.array(HOME) + rng.uniform(-0.3, 0.3, 4)
            stamp = peer.send(positions=q, velocities=rng.uniform(-1, 1, 4),
                              accelerations=rng.uniform(-3, 3, 4))
            sent = time.monotonic()
            assert peer.answered_within(stamp, 1.0), f'good reference {k} not answered in 1 s'
            record['good'].append(stamp)
            record['waits'].append(peer.ff_at[stamp] - sent)
        else:
            peer.spin_for(0.004)


def test_fuzzed_absurd_references_get_no_command_and_an_error_each(dynamics, realtime_thread):
    proc, peer = dynamics
    peaks = drive_peaks()
    rng = np.random.default_rng(16)
    absurd = absurd_references(rng, 1100)
    peer.ff.clear()
    peer.cmd.clear()
    peer.spin_for(0.5)             # a report window without input errors before counting
    dropped_before = peer.dropped_total()
    t0 = time.monotonic()
    record = {'absurd': {}, 'labels': {}, 'good': [], 'waits': []}
    # SCHED_FIFO while sending, as trajectory_node streams: the stream keeps its pace on a
    # loaded machine, and the node (SCHED_FIFO from its yaml) keeps up with it
    with realtime_thread():
        send_all(peer, rng, absurd, record)
    good_stamps, waits = record['good'], record['waits']
    # a last good reference, then the report windows that hold the end of the run
    stamp = peer.send()
    assert peer.answered_within(stamp, 1.0)
    good_stamps.append(stamp)
    end = time.monotonic() + 5.0
    while peer.dropped_total() - dropped_before < len(absurd) and time.monotonic() < end:
        peer.spin_for(0.05)
    peer.spin_for(0.5)
    elapsed = time.monotonic() - t0
    ff_stamps = [s for s, _ in peer.ff]
    efforts = np.array([e for _, e in peer.ff] + peer.cmd)
    errors = [s for s in peer.statuses(INPUT) if s.level == DiagnosticStatus.ERROR]
    print(f'\n{len(absurd)} absurd references ({record["labels"]}) and {len(good_stamps)} '
          f'good ones in {elapsed:.1f} s; good answered after at most '
          f'{max(waits) * 1e3:.1f} ms (median {np.median(waits) * 1e3:.1f} ms); '
          f'{len(errors)} ERROR reports counting {peer.dropped_total() - dropped_before} '
          f'dropped; e.g. {errors[0].message!r}')
    assert proc.running()
    answered = [record['absurd'][s] for s in ff_stamps if s in record['absurd']]
    assert not answered                                  # no feedforward for any absurd one
    assert sorted(ff_stamps) == sorted(good_stamps)      # ... and one for every good one
    assert len(peer.cmd) == len(good_stamps)             # one command per feedforward
    assert np.isfinite(efforts).all()                    # 0 non-finite commands
    assert np.all(np.abs(efforts) <= peaks + 1e-12)      # 0 commands beyond the peak
    assert peer.dropped_total() - dropped_before == len(absurd)   # every one an ERROR
    assert all(s.message.startswith('dropped reference: reference') for s in errors)


def test_issue_reproductions_1e200_velocity_and_1e308_acceleration(dynamics):
    """
    The issue's 1e200 rad/s velocity and 1e308 rad/s^2 acceleration give no command.

    The issue's cases: a velocity of 1e200 rad/s published +-inf and an acceleration of
    1e308 rad/s^2 published 4.4e307 N.m; now no command and an ERROR naming the field.
    """
    proc, peer = dynamics
    for field, kwargs, needle in (
            ('velocity', {'velocities': [0.0, 1e200, 0.0, 0.0]},
             'reference.points[0].velocities (joint2) = 1e+200 rad/s: beyond 50 x its '
             'velocity limit 2 rad/s'),
            ('acceleration', {'accelerations': [1e308, 0.0, 0.0, 0.0]},
             'reference.points[0].accelerations (joint1) = 1e+308 rad/s^2: beyond 50 x its '
             'acceleration limit 6 rad/s^2')):
        peer.spin_for(0.3)          # the previous window's error reported
        peer.diag.clear()
        peer.cmd.clear()
        stamp = peer.send(**kwargs)
        end = time.monotonic() + 5.0
        while not any(needle in s.message for s in peer.statuses(INPUT)) \
                and time.monotonic() < end:
            peer.spin_for(0.02)
        assert any(s.level == DiagnosticStatus.ERROR and needle in s.message
                   for s in peer.statuses(INPUT)), [s.message for s in peer.statuses(INPUT)]
        assert stamp not in peer.ff_at and not peer.cmd, field
    assert proc.running()


def test_a_reference_the_drives_cannot_follow_is_clamped_with_a_warning(dynamics):
    """
    A reference the drives cannot follow is clamped at the peak, with a WARN.

    joint1 acceleration 100 rad/s^2 (inside 50 x 6): A11 >= the reflected rotor inertia
    65.5^2 x 7.1e-6 = 0.030 kg m^2 plus the arm (> 0.09 kg m^2) asks more than 9 N.m; the
    command is the peak, exactly, and the WARN says clamped.
    """
    proc, peer = dynamics
    peaks = drive_peaks()
    peer.spin_for(0.3)
    peer.diag.clear()
    stamp = peer.send(accelerations=[100.0, 0.0, 0.0, 0.0])
    assert peer.answered_within(stamp, 1.0)
    effort = dict(peer.ff)[stamp]
    assert effort[0] == peaks[0]
    end = time.monotonic() + 5.0
    while not any(s.level == DiagnosticStatus.WARN for s in peer.statuses(TORQUE)) \
            and time.monotonic() < end:
        peer.spin_for(0.02)
    warn = [s for s in peer.statuses(TORQUE) if s.level == DiagnosticStatus.WARN]
    assert warn and warn[0].message.startswith('joint1 torque ') \
        and warn[0].message.endswith("beyond the drive's peak 9.000 N.m: clamped"), warn
    assert proc.running()
