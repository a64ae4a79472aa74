"""
dynamics_node and robot_sim_node across processes (real rclpy, this process is the peer).

Independent expectations:
  * holding torques at home from a hand virtual-work sum over the design data (tube sections
    times the density, point masses), not from the dynamics code;
  * passive joints from the loop closure theta3 = pi/2 - t2 + t5, theta6 = t2 - t5,
    theta7 = pi - t2 + t5 (and their time derivatives);
  * the quintic reference s = 10 tau^3 - 15 tau^4 + 6 tau^5 (thesis eq. 4.45) written here;
  * a singular configuration by hand: d2 = L, t5 = -t2 (mod 2 pi) puts the wrist on the base
    axis (rho = d2 cos t2 - L cos t5 = 0).
The moving-reference feedforward is compared with robot.motor_torques, whose physics is checked
in parabot_model's own tests (power balance, statics): here it checks the node's plumbing
(joint order, stamps, both topics).
"""

import math
import os
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
from parabot_control.client_util import spin_until
from parabot_control.processes import config_dir, processes_in_domain
from parabot_interfaces.action import Move
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
import yaml

MOTORS = ['joint1', 'joint2', 'joint5', 'joint4']
ALL = [f'joint{i}' for i in range(1, 8)]
HOME = np.array([0.0, -math.pi / 2, -math.pi, 0.0])
G_ACC = 9.81


@pytest.fixture(scope='module')
def robot():
    return load_robot()


STALL_S = 0.015     # a reference answered this late: the answering process did not run
PERIOD_S = 0.004    # trajectory_node's and robot_sim_node's period (250 Hz)


class Peer:
    """This process's node: publishes references, records what comes back (with arrival time)."""

    TOPICS = (('/parabot/feedforward', JointState),
              ('/effort_controller/commands', Float64MultiArray),
              ('/joint_states', JointState),
              ('/diagnostics', DiagnosticArray))

    def __init__(self, context, topics=None):
        self.node = rclpy.create_node('sim_dynamics_test_peer', context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.received = {}
        self.pub = self.node.create_publisher(JointTrajectory, '/parabot/reference', 10)
        for topic, kind in self.TOPICS:
            self.received[topic] = []
            if topics is None or topic in topics:
                self.node.create_subscription(
                    kind, topic,
                    lambda m, t=topic: self.received[t].append((time.monotonic(), m)), 500)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def wait_for(self, topic, predicate=lambda msgs: bool(msgs), timeout_s=20.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if predicate([m for _, m in self.received[topic]]):
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return False

    def wait_matched(self, timeout_s=20.0):
        end = time.monotonic() + timeout_s
        while self.pub.get_subscription_count() == 0 and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)
        self.spin_for(0.3)   # let the other direction match too

    def reference(self, q, qd=(0.0,) * 4, qdd=(0.0,) * 4, stamp_ns=None, names=MOTORS):
        msg = JointTrajectory()
        ns = self.node.get_clock().now().nanoseconds if stamp_ns is None else stamp_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(ns), 1_000_000_000)
        msg.joint_names = list(names)
        msg.points = [JointTrajectoryPoint(positions=[float(v) for v in q],
                                           velocities=[float(v) for v in qd],
                                           accelerations=[float(v) for v in qdd])]
        self.pub.publish(msg)
        return msg

    def clear(self):
        for v in self.received.values():
            v.clear()

    def destroy(self):
        self.node.destroy_node()


@pytest.fixture
def peer(ros_context):
    p = Peer(ros_context)
    yield p
    p.destroy()


def reference_q(msg):
    """Return the positions of a one-point reference in motor order."""
    pos = dict(zip(msg.joint_names, msg.points[0].positions))
    return np.array([pos[j] for j in MOTORS])


def start(node_processes, tmp_path, node, *params):
    """
    Start `node` with config/<node>.yaml, then the `name:=value` overrides.

    config/<node>.yaml, then the `name:=value` overrides (a -p before --params-file would
    lose to the file: the last assignment wins).
    """
    ros_args = ['--params-file', str(config_dir() / f'{node}.yaml')]
    for p in params:
        ros_args += ['-p', p]
    return node_processes(node, None, ros_args, log_path=tmp_path / f'{node}.log')


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def statuses(peer, name):
    return [s for _, a in peer.received['/diagnostics'] for s in a.status if s.name == name]


# ---------------------------------------------------------------- hand statics
def home_holding_torque_joint5_nm(robot):
    """
    Compute the holding torque of joint5 at home (N.m) by virtual work.

    Virtual work at home (upper arm vertical, forearm horizontal forward, crank horizontal
    backward): turning the crank (joint5) by d turns the forearm (body 3) by d about the
    elbow and translates the coupler (body 6) with the crank tip. Masses from the design data:
    tube cross-sections times the density; the wrist motor and the payload at the wrist.
    """
    design = robot.description.sections['design']
    rho = design['material']['density_kg_m3']
    d2, d3, d4 = (robot.description.lengths_m[k] for k in ('d2', 'd3', 'd4'))
    forearm_tube = rho * math.pi / 4 * (0.064 ** 2 - 0.060 ** 2) * (d3 + d4)   # y3 in [-d3, d4]
    crank = rho * (0.014 ** 2 - 0.010 ** 2) * d3
    coupler = rho * (0.026 ** 2 - 0.020 ** 2) * d2
    wrist_motor, payload = 0.6, 1.0
    forearm_moment = forearm_tube * (d4 - d3) / 2 + (wrist_motor + payload) * d4
    # forearm forward of the elbow; crank centroid d3/2 and coupler (translating with the
    # crank tip) d3 behind the shoulder: they counter the forearm
    moment = forearm_moment - crank * d3 / 2 - coupler * d3
    # positive joint angles point down: holding against gravity is a negative torque
    return -G_ACC * moment


def test_home_holding_torques_by_hand(robot):
    """The hand sum itself against the published design numbers (a check of the check)."""
    tau5 = home_holding_torque_joint5_nm(robot)
    assert -6.5 < tau5 < -6.0      # 0.70 kg m forearm moment minus 0.064 kg m behind


# ---------------------------------------------------------------- dynamics_node
def test_feedforward_follows_the_reference_with_matching_stamps(peer, node_processes,
                                                                tmp_path, robot):
    proc = start(node_processes, tmp_path, 'dynamics_node')
    peer.wait_matched()
    # until the node answers at all
    end = time.monotonic() + 20.0
    while not peer.received['/parabot/feedforward'] and time.monotonic() < end:
        peer.reference(HOME)
        peer.spin_for(0.1)
    assert peer.received['/parabot/feedforward'], (tmp_path / 'dynamics_node.log').read_text()
    peer.clear()
    # 1) at rest at home: the hand statics
    home_msg = peer.reference(HOME, stamp_ns=1_000_000_123)
    assert peer.wait_for('/parabot/feedforward', lambda m: any(
        stamp_ns(x) == 1_000_000_123 for x in m), 5.0)
    ff = next(m for _, m in peer.received['/parabot/feedforward']
              if stamp_ns(m) == stamp_ns(home_msg))
    assert list(ff.name) == ['joint1', 'joint2', 'joint5']
    assert ff.effort[0] == pytest.approx(0.0, abs=1e-9)     # vertical axis
    assert ff.effort[1] == pytest.approx(0.0, abs=1e-9)     # upper arm vertical
    assert ff.effort[2] == pytest.approx(home_holding_torque_joint5_nm(robot), abs=2e-3)
    # 2) a moving reference: every message answered, same stamp, same torques on both topics
    peer.spin_for(0.3)
    peer.clear()
    rng = np.random.default_rng(3)
    sent = {}
    for k in range(100):
        q = HOME + rng.uniform(-0.3, 0.3, 4)
        qd, qdd = rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 4)
        names = MOTORS if k % 2 else ['joint4', 'joint5', 'joint2', 'joint1']   # by name
        order = [MOTORS.index(n) for n in names]
        msg = peer.reference(q[order], qd[order], qdd[order],
                             stamp_ns=2_000_000_000 + k * 4_000_000, names=names)
        sent[stamp_ns(msg)] = robot.motor_torques(q, qd, qdd)
        peer.spin_for(0.004)
    assert peer.wait_for('/parabot/feedforward', lambda m: len(m) >= 100, 10.0)
    assert peer.wait_for('/effort_controller/commands', lambda m: len(m) >= 100, 5.0)
    ffs = [m for _, m in peer.received['/parabot/feedforward']]
    cmds = [m for _, m in peer.received['/effort_controller/commands']]
    assert sorted(stamp_ns(m) for m in ffs) == sorted(sent)
    assert len(cmds) == len(ffs)
    for m, cmd in zip(ffs, cmds):      # both topics published per reference, in order
        tau = sent[stamp_ns(m)]
        np.testing.assert_allclose(m.effort, tau[:3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(cmd.data, tau[:3], rtol=0, atol=1e-9)
    assert proc.running()


def test_diagnostics_on_over_limit_singular_malformed_and_stale(peer, node_processes,
                                                                tmp_path, robot):
    proc = start(node_processes, tmp_path, 'dynamics_node', 'diagnostics_period_s:=0.5')
    peer.wait_matched()
    assert peer.wait_for('/diagnostics', timeout_s=20.0), \
        (tmp_path / 'dynamics_node.log').read_text()
    # never received: STALE
    assert statuses(peer, 'dynamics_node: reference stream')[0].level == DiagnosticStatus.STALE
    for _ in range(30):   # a healthy stream at home
        peer.reference(HOME)
        peer.spin_for(0.004)
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: reference stream' and s.level == DiagnosticStatus.OK
        for x in a for s in x.status), 5.0)
    peer.clear()
    # joint1 acceleration 100 rad/s^2: A11 >= the reflected rotor inertia 65.5^2 * 7.1e-6
    # = 0.030 kg m^2 plus the arm (> 0.09 kg m^2) -> > 9 N.m
    peer.reference(HOME, qdd=(100.0, 0.0, 0.0, 0.0))
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: motor torque' and s.level == DiagnosticStatus.WARN
        for x in a for s in x.status), 5.0)
    torque = [s for s in statuses(peer, 'dynamics_node: motor torque')
              if s.level == DiagnosticStatus.WARN][0]
    assert torque.message.startswith('joint1 torque ') and \
        "beyond the drive's peak 9.000 N.m: clamped" in torque.message, torque.message
    # wrist on the base axis (rho = 0), inside the limits: t2 = -120 deg, t5 = -t2 - 2 pi
    # = -240 deg, psi = 120 deg
    t2 = math.radians(-120.0)
    peer.reference([0.0, t2, -t2 - 2 * math.pi, 0.0])
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: singularity' and s.level == DiagnosticStatus.WARN
        for x in a for s in x.status), 5.0)
    # malformed: unknown joint name, NaN
    peer.reference(HOME, names=['joint1', 'joint2', 'joint5', 'joint9'])
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: reference input' and s.level == DiagnosticStatus.ERROR
        for x in a for s in x.status), 5.0)
    err = [s for s in statuses(peer, 'dynamics_node: reference input')
           if s.level == DiagnosticStatus.ERROR][0]
    assert "reference.joint_names[3]: unknown joint 'joint9'" in err.message, err.message
    peer.spin_for(0.6)        # next window: the error clears
    peer.clear()
    peer.reference(HOME, qd=(0.0, math.nan, 0.0, 0.0))
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: reference input' and s.level == DiagnosticStatus.ERROR
        and 'reference.points[0].velocities[1] (joint2): not finite' in s.message
        for x in a for s in x.status), 5.0)
    # a healthy stream again, then none: STALE after 25 periods of 4 ms
    for _ in range(30):
        peer.reference(HOME)
        peer.spin_for(0.004)
    peer.clear()
    t0 = time.monotonic()
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: reference stream' and s.level == DiagnosticStatus.STALE
        for x in a for s in x.status), 5.0)
    assert time.monotonic() - t0 < 1.0
    # a late reference (stamped 50 ms ago): WARN late
    peer.clear()
    peer.reference(HOME, stamp_ns=peer.node.get_clock().now().nanoseconds - 50_000_000)
    assert peer.wait_for('/diagnostics', lambda a: any(
        s.name == 'dynamics_node: reference stream' and s.level == DiagnosticStatus.WARN
        and 'after its stamp' in s.message for x in a for s in x.status), 5.0)
    assert proc.running()


# ---------------------------------------------------------------- robot_sim_node
def check_seven_joints(js, q, qd):
    t1, t2, t5, t4 = q
    w1, w2, w5, w4 = qd
    assert list(js.name) == ALL
    expected = [t1, t2, math.pi / 2 - t2 + t5, t4, t5, t2 - t5, math.pi - t2 + t5]
    np.testing.assert_allclose(js.position, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(js.velocity, [w1, w2, -w2 + w5, w4, w5, w2 - w5, -w2 + w5],
                               rtol=0, atol=1e-12)


def test_sim_starts_at_home_and_follows_in_kinematic_mode(peer, node_processes, tmp_path):
    proc = start(node_processes, tmp_path, 'robot_sim_node', 'mode:=kinematic')
    assert peer.wait_for('/joint_states', timeout_s=20.0), \
        (tmp_path / 'robot_sim_node.log').read_text()
    check_seven_joints(peer.received['/joint_states'][-1][1], HOME, np.zeros(4))
    peer.wait_matched()
    peer.clear()
    peer.spin_for(1.0)
    n = len(peer.received['/joint_states'])
    assert 200 <= n <= 300, n          # 250 Hz default
    q = HOME + np.array([0.3, 0.2, -0.1, 1.0])
    qd = np.array([0.5, -0.2, 0.4, 1.5])
    peer.reference(q, qd)
    assert peer.wait_for('/joint_states', lambda m: abs(m[-1].position[0] - q[0]) < 1e-12, 5.0)
    check_seven_joints(peer.received['/joint_states'][-1][1], q, qd)
    efforts = peer.received['/joint_states'][-1][1].effort
    assert len(efforts) == 7 and efforts[2] == 0.0 and efforts[5] == 0.0 and efforts[6] == 0.0
    assert proc.running()


def test_sim_drops_a_reference_out_of_range_and_keeps_its_state(peer, node_processes, tmp_path):
    """
    The simulator drops an out-of-range reference and keeps its state.

    The simulator's reference input is range-checked like dynamics_node's: a position
    beyond joint1's 170 deg limit, or a velocity of 1e200 rad/s, moves nothing.
    """
    log = tmp_path / 'robot_sim_node.log'
    proc = start(node_processes, tmp_path, 'robot_sim_node', 'mode:=kinematic')
    assert peer.wait_for('/joint_states', timeout_s=20.0), log.read_text()
    peer.wait_matched()
    q = HOME + np.array([0.3, 0.2, -0.1, 1.0])
    peer.reference(q)
    assert peer.wait_for('/joint_states', lambda m: abs(m[-1].position[0] - q[0]) < 1e-12, 5.0)
    peer.reference(HOME + np.array([10.0, 0.0, 0.0, 0.0]))
    peer.reference(HOME, qd=(0.0, 1e200, 0.0, 0.0))
    end = time.monotonic() + 10.0
    while time.monotonic() < end and 'reference.points[0].positions: joint1 = ' not in \
            log.read_text():
        peer.spin_for(0.05)
    peer.clear()
    peer.spin_for(0.3)
    assert peer.received['/joint_states']
    for _, js in peer.received['/joint_states']:
        check_seven_joints(js, q, np.zeros(4))
    text = log.read_text()
    assert 'dropped reference: reference.points[0].positions: joint1 = ' in text, text
    assert proc.running()


def quintic(q0, q1, T, t):
    """Thesis eq. 4.45: q = q0 + D s(tau), s = 10 tau^3 - 15 tau^4 + 6 tau^5, tau = t / T."""
    tau = min(max(t / T, 0.0), 1.0)
    D = q1 - q0
    s = 10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5
    sd = (30 * tau ** 2 - 60 * tau ** 3 + 30 * tau ** 4) / T
    sdd = (60 * tau - 180 * tau ** 2 + 120 * tau ** 3) / T ** 2
    return q0 + D * s, D * sd, D * sdd


def run_quintic(peer, q0, q1, T, settle_s=0.5, period_s=0.004):
    """
    Stream the quintic reference at 250 Hz; return the start time and largest lateness.

    Stream the quintic reference at 250 Hz (stamp = sample time); returns the start time
    and the largest lateness (s) of a publish behind its sample time.
    """
    clock = peer.node.get_clock()
    t0_ns = clock.now().nanoseconds
    k = 0
    late_ns = 0
    while True:
        t_ns = t0_ns + int(k * period_s * 1e9)
        q, qd, qdd = quintic(q0, q1, T, (t_ns - t0_ns) * 1e-9)
        peer.reference(q, qd, qdd, stamp_ns=t_ns)
        late_ns = max(late_ns, clock.now().nanoseconds - t_ns)
        k += 1
        if (t_ns - t0_ns) * 1e-9 > T + settle_s:
            break
        # pace on the ROS clock, spinning meanwhile
        while peer.node.get_clock().now().nanoseconds < t0_ns + int(k * period_s * 1e9):
            peer.executor.spin_once(timeout_sec=0.001)
    return t0_ns, late_ns * 1e-9


def state_gap_s(peer, t0_ns):
    """
    Return the largest gap (s) between consecutive /joint_states stamps from t0 on.

    Largest gap (s) between consecutive /joint_states stamps from t0 on: the sim publishes
    every 4 ms, so a long gap means its process did not run (the machine stalled it).
    """
    ns = np.array([stamp_ns(js) for _, js in peer.received['/joint_states']
                   if stamp_ns(js) >= t0_ns], dtype=np.int64)
    return float(np.max(np.diff(ns))) * 1e-9 if ns.size > 1 else float('inf')


def pd_sag_rad(robot):
    """Return joint5's sag at home under the PD alone: holding torque / Kp (rad)."""
    kp5 = yaml.safe_load((config_dir() / 'robot_sim_node.yaml').read_text())[
        'robot_sim_node']['ros__parameters']['kp_nm_rad'][2]
    return abs(home_holding_torque_joint5_nm(robot)) / kp5


def joint5_offset_rad(peer):
    """Return |joint5 - home| in the last /joint_states received (inf when none)."""
    if not peer.received['/joint_states']:
        return math.inf
    js = peer.received['/joint_states'][-1][1]
    return abs(dict(zip(js.name, js.position))['joint5'] - HOME[2])


def feedforward_stall_s(peer, t0_ns):
    """
    Return how long dynamics_node's answers to the references from t0 on were held up (s).

    The larger of the longest gap between consecutive answered stamps (references it lost:
    its process did not run while its queue overflowed) and the longest delay of an answer's
    arrival here beyond the quickest one's (an answer normally takes < 2 ms). robot_sim_node
    applies the latest feedforward: a held-up answer is a stale or a missing one there.
    """
    got = [(t, stamp_ns(m)) for t, m in peer.received['/parabot/feedforward']
           if stamp_ns(m) >= t0_ns]
    if len(got) < 2:
        return float('inf')
    arrival, ns = (np.array(v, dtype=float) for v in zip(*got))
    lag = arrival - ns * 1e-9
    return max(float(np.max(np.diff(np.sort(ns)))) * 1e-9, float(np.max(lag - np.min(lag))))


def tracking_errors(peer, q0, q1, T, t0_ns):
    """
    Return the max tracking error per motor joint against the analytic quintic.

    Max |q_ref(t) - q(t)| per motor joint over the move and the settling, with q_ref the
    analytic quintic at each /joint_states stamp.
    """
    errs = []
    for _, js in peer.received['/joint_states']:
        t = (stamp_ns(js) - t0_ns) * 1e-9
        if t < 0.0:
            continue
        th = dict(zip(js.name, js.position))
        q = np.array([th[j] for j in MOTORS])
        errs.append(np.abs(q - quintic(q0, q1, T, t)[0]))
    if not errs:
        return np.full(len(MOTORS), math.inf), 0
    return np.max(errs, axis=0), len(errs)


@pytest.mark.parametrize('with_feedforward', [True, False])
def test_sim_dynamic_mode_tracks_a_quintic_move(ros_context, node_processes, tmp_path, robot,
                                                record_property, realtime_thread,
                                                with_feedforward):
    # a light peer (it paces the stream): /joint_states, and /parabot/feedforward to know when
    # the dynamics node is up
    peer = Peer(ros_context, topics=('/joint_states', '/parabot/feedforward'))
    if with_feedforward:
        start(node_processes, tmp_path, 'dynamics_node')
    sim = start(node_processes, tmp_path, 'robot_sim_node', 'mode:=dynamic')
    assert peer.wait_for('/joint_states', timeout_s=20.0), \
        (tmp_path / 'robot_sim_node.log').read_text()
    peer.wait_matched()
    if with_feedforward:
        end = time.monotonic() + 20.0
        while not peer.received['/parabot/feedforward'] and time.monotonic() < end:
            peer.reference(HOME)
            peer.spin_for(0.05)
        assert peer.received['/parabot/feedforward'], \
            (tmp_path / 'dynamics_node.log').read_text()
        # the feedforward reaching this process does not mean robot_sim_node has matched
        # dynamics_node's publisher yet (seen once: the whole move ran on the PD alone, joint5
        # 16 mrad behind, as without feedforward): hold home until the sim holds it without
        # the PD's sag (holding torque / Kp, 17 mrad), a quarter of it at most
        end = time.monotonic() + 20.0
        while joint5_offset_rad(peer) > 0.25 * pd_sag_rad(robot) and time.monotonic() < end:
            run_quintic(peer, HOME, HOME, 0.2, settle_s=0.0)
            peer.spin_for(0.02)
        assert joint5_offset_rad(peer) <= 0.25 * pd_sag_rad(robot), (
            f'robot_sim_node sags {joint5_offset_rad(peer) * 1e3:.1f} mrad at home after 20 s '
            f'with dynamics_node answering: it does not apply the feedforward')
    # hold home with the reference for 1 s (settles the PD sag, warms up the feedforward)
    q0 = HOME.copy()
    q1 = HOME + np.array([0.6, 0.35, -0.4, 1.2])
    T = 1.5
    # SCHED_FIFO while streaming (the trajectory node streams from a SCHED_FIFO thread too):
    # a reference stream starved by other processes would measure the machine's load
    # The tracking is measured on the states this process received: at least half of the
    # move's. A move is reported, undone and made again (at most three times) when fewer
    # arrived, or when its verdict failed while the machine measurably disturbed it: the
    # reference stream (this process's own) published more than 5 periods (20 ms) late, the
    # sim's states paused here, or dynamics_node's answers were held up that long (the sim then
    # applies a stale or no feedforward). A failed verdict without a disturbance fails at once.
    sag_rad = pd_sag_rad(robot)

    def verdict(err, peak):
        """Return True when the move tracked as this variant should, without saturating."""
        within = bool(np.all(peak[[0, 1, 4, 3]] < 9.0))
        if with_feedforward:
            return within and np.max(err) < 5e-3
        return within and err[2] > 0.5 * sag_rad    # PD alone sags: holding torque / Kp

    expected_states = 0.5 * (T + 0.5) * 250           # half the 250 Hz states over the move
    for attempt in range(1, 4):
        with realtime_thread():
            run_quintic(peer, q0, q0, 1.0, settle_s=0.0)
            peer.clear()
            t0_ns, late_s = run_quintic(peer, q0, q1, T)
            peer.spin_for(0.05)
        ff_s = feedforward_stall_s(peer, t0_ns) if with_feedforward else 0.0
        stall_s = max(late_s, state_gap_s(peer, t0_ns), ff_s)
        err, n = tracking_errors(peer, q0, q1, T, t0_ns)
        efforts = np.array([m.effort for _, m in peer.received['/joint_states']])
        peak = np.max(np.abs(efforts), axis=0)
        if n > expected_states and (verdict(err, peak) or stall_s <= 0.02):
            break
        print(f'\nattempt {attempt}: {n} states received, tracking error '
              f'{np.array2string(err, precision=6)} rad; the reference, the feedforward or the '
              f'sim stalled {stall_s * 1e3:.1f} ms (reference publish up to {late_s * 1e3:.1f} '
              f'ms late, feedforward {ff_s * 1e3:.1f} ms); the move is repeated')
        with realtime_thread():
            run_quintic(peer, q1, q0, T)
    else:
        pytest.fail(f'the machine stalled the stream or the sim in 3 attempts (last '
                    f'{stall_s * 1e3:.1f} ms, {n} states received): tracking not measured')
    peer.destroy()
    # the move's torques stay within 9 N.m: no saturation (checked on the sim's efforts)
    print(f'\ndynamic sim, feedforward {"on" if with_feedforward else "off"}: max tracking '
          f'error (rad) joint1 {err[0]:.2e} joint2 {err[1]:.2e} joint5 {err[2]:.2e} '
          f'joint4 {err[3]:.2e}; peak |tau| (N.m) {np.round(peak[[0, 1, 4, 3]], 3)}')
    record_property('max_tracking_error_rad', err.tolist())
    assert sim.running()
    assert np.all(peak[[0, 1, 4, 3]] < 9.0), peak
    if with_feedforward:
        assert np.max(err) < 5e-3, err
    else:
        # PD alone sags under gravity: about the joint5 static torque over its stiffness
        assert err[2] > 0.5 * sag_rad, err


def test_sim_dynamic_mode_saturates_the_motor_torque(peer, node_processes, tmp_path):
    """
    The dynamic sim clips the applied torque at the motor's 9 N.m.

    A step of 0.5 rad on joint1 asks the PD for 400 N.m/rad x 0.5 rad = 200 N.m: the
    applied torque (the sim's effort) is clipped at the motor's 9 N.m, never beyond.
    """
    sim = start(node_processes, tmp_path, 'robot_sim_node', 'mode:=dynamic')
    assert peer.wait_for('/joint_states', timeout_s=20.0), \
        (tmp_path / 'robot_sim_node.log').read_text()
    peer.wait_matched()
    for _ in range(50):                      # hold home 0.2 s
        peer.reference(HOME)
        peer.spin_for(0.004)
    peer.clear()
    target = HOME + np.array([0.5, 0.0, 0.0, 0.0])
    for _ in range(75):                      # the step, held 0.3 s
        peer.reference(target)
        peer.spin_for(0.004)
    efforts = np.array([m.effort for _, m in peer.received['/joint_states']])
    assert sim.running()
    assert len(efforts) > 30
    assert np.max(np.abs(efforts)) <= 9.0 + 1e-12
    assert np.any(efforts[:, 0] == 9.0), np.max(efforts[:, 0])   # clipped, exactly


def test_move_goal_end_to_end_reference_feedforward_sim(ros_context, node_processes, tmp_path):
    """
    A quintic Move goal end to end: reference, feedforward, dynamic sim tracking.

    trajectory_node streams the reference of a quintic Move goal; dynamics_node answers
    every reference with the same stamp; robot_sim_node (dynamic) tracks the stream. The
    tracking error is measured at each /joint_states stamp against the plan trajectory_node
    published on /parabot/planned_trajectory (reliable, transient local: this process gets it
    whatever it missed of the 250 Hz stream): its points carry positions, velocities and
    accelerations of a quintic, so the quintic Hermite between two points is that quintic.
    """
    peer = Peer(ros_context, topics=('/joint_states', '/parabot/feedforward'))
    refs, ref_arrival, plans = [], [], []
    peer.node.create_subscription(JointTrajectory, '/parabot/reference',
                                  lambda m: (refs.append(m), ref_arrival.append(time.monotonic())),
                                  500)
    peer.node.create_subscription(
        JointTrajectory, '/parabot/planned_trajectory', plans.append,
        QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    start(node_processes, tmp_path, 'trajectory_node')
    start(node_processes, tmp_path, 'dynamics_node')     # SCHED_FIFO 10 from its yaml
    sim = start(node_processes, tmp_path, 'robot_sim_node', 'mode:=dynamic')
    action = ActionClient(peer.node, Move, '/parabot/move')
    end = time.monotonic() + 30.0
    while time.monotonic() < end and not (action.server_is_ready() and refs
                                          and peer.received['/parabot/feedforward']
                                          and peer.received['/joint_states']):
        peer.executor.spin_once(timeout_sec=0.05)
    assert action.server_is_ready(), (tmp_path / 'trajectory_node.log').read_text()
    assert peer.received['/parabot/feedforward'], (tmp_path / 'dynamics_node.log').read_text()
    peer.spin_for(1.0)                  # the sim settles on the held home reference
    # ... with the feedforward applied: robot_sim_node has matched dynamics_node (receiving it
    # here does not say so); without it the sim sags by the PD's holding torque / Kp
    sag = 0.25 * pd_sag_rad(load_robot())
    end = time.monotonic() + 20.0
    while joint5_offset_rad(peer) > sag and time.monotonic() < end:
        peer.spin_for(0.05)
    assert joint5_offset_rad(peer) <= sag, (
        f'robot_sim_node sags {joint5_offset_rad(peer) * 1e3:.1f} mrad at home: it does not '
        f'apply the feedforward')
    # one reference stream: a second publisher (a node left in this domain) would mix its
    # held pose into the sim's input and the tracking would measure the mix
    writers = [i.node_name for i in peer.node.get_publishers_info_by_topic('/parabot/reference')
               if i.node_name != peer.node.get_name()]
    assert writers == ['trajectory_node'], \
        (writers, processes_in_domain(int(os.environ['ROS_DOMAIN_ID'])))
    target = HOME + np.array([0.6, 0.35, -0.4, 1.2])

    def move_to(q):
        """Send a quintic Move goal to q; return its result once the stream holds q."""
        goal = Move.Goal(target_type=Move.Goal.TARGET_JOINTS, profile='quintic',
                         speed_scale=1.0)
        goal.joint_target = JointState(name=MOTORS, position=q.tolist())
        accepted = action.send_goal_async(goal)
        assert spin_until(peer.executor, accepted, 10.0) and accepted.result().accepted
        result = accepted.result().get_result_async()
        assert spin_until(peer.executor, result, 20.0)
        # this process has taken the stream up to the hold at q (a backlog of its own queue
        # drained) and the plan to q, then 0.3 s of the hold
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not (
                refs and np.allclose(reference_q(refs[-1]), q, atol=1e-9) and plans
                and np.allclose(plan_q(plans[-1], -1), q, atol=1e-9)):
            peer.executor.spin_once(timeout_sec=0.01)
        peer.spin_for(0.3)
        return result.result().result

    def plan_q(plan, k):
        """Return the positions of point k of a plan message in motor order."""
        order = [list(plan.joint_names).index(j) for j in MOTORS]
        return np.array(plan.points[k].positions)[order]

    # The tracking is measured on the states this process received; at least half of the
    # move's states must have arrived for a measurement. A move is reported, undone and made
    # again (at most three times) when fewer arrived, or when its measurement failed while
    # /joint_states paused here for more than 5 periods (this process or the sim did not run:
    # the machine, not the nodes) or dynamics_node answered more than 5 periods late (the sim
    # then applies a stale feedforward; once under the burner joint5 was 11 mrad behind with
    # every state received and no pause, its cause not measured then). A failed measurement
    # without either fails at once.
    for attempt in range(1, 4):
        refs.clear()
        ref_arrival.clear()
        plans.clear()            # the plan of an earlier attempt ends at the target too
        peer.clear()
        res = move_to(target)
        assert res.success, res.message
        plan = plans[-1]
        err, n_states, n_expected, sim_gap_s = plan_tracking(plan, peer)
        # dynamics_node's turnaround as seen here: an answer's arrival after its reference's
        # (normally < 2 ms); a late answer is a stale feedforward in the sim
        ff_arrival = {stamp_ns(m): t for t, m in peer.received['/parabot/feedforward']}
        turnaround_s = max([ff_arrival[stamp_ns(m)] - t for m, t in zip(refs, ref_arrival)
                            if stamp_ns(m) in ff_arrival] or [math.inf])
        enough = n_states >= 0.5 * n_expected
        calm = sim_gap_s <= 5 * PERIOD_S and turnaround_s <= 5 * PERIOD_S
        if enough and (np.max(err) < 5e-3 or calm):
            break
        print(f'\nattempt {attempt}: tracking error {np.array2string(err, precision=6)} rad '
              f'with /joint_states paused here up to {sim_gap_s * 1e3:.1f} ms ({n_states} of '
              f'{n_expected} states of the move received; the sim publishes every '
              f'{PERIOD_S * 1e3:g} ms), dynamics_node answering up to {turnaround_s * 1e3:.1f} '
              f'ms after the reference arrived here; the move is repeated')
        assert move_to(HOME).success
        peer.spin_for(1.0)
    else:
        pytest.fail(f'the sim or this process stalled in 3 attempts (last: /joint_states paused '
                    f'up to {sim_gap_s * 1e3:.1f} ms, tracking error {err}): tracking not '
                    f'measured')
    r_t = np.array([stamp_ns(m) for m in refs])
    peer.destroy()
    # the plan and the stream went from home to the target
    assert np.allclose(plan_q(plan, 0), HOME, atol=1e-9)
    assert np.allclose(reference_q(refs[-1]), target, atol=1e-9)
    # every reference answered by a feedforward with its stamp, except where this process
    # did not receive both streams around it (the reference before or after it, or their
    # answers, missing here: under load this process's own DDS threads lose messages of
    # either stream) or while dynamics_node was measurably stalled: its depth-10 queue then
    # loses references, and the first answer after the gap comes >= STALL_S after that
    # reference reached this process (normally < 2 ms). A host freeze of a process measures
    # the machine, not the node (seen at load 5+).
    ff_arrival = {stamp_ns(m): t for t, m in peer.received['/parabot/feedforward']}
    missing = [i for i, t in enumerate(r_t[5:-5], 5) if t not in ff_arrival]
    explained = []
    for i in missing:
        around = (r_t[i + 1] - r_t[i - 1]) * 1e-9 <= 2.5 * PERIOD_S and \
            r_t[i - 1] in ff_arrival and r_t[i + 1] in ff_arrival
        if not around:
            explained.append((i, 'not received here'))
            continue
        k = next((k for k in range(i + 1, len(r_t)) if r_t[k] in ff_arrival), None)
        turnaround_s = ff_arrival[r_t[k]] - ref_arrival[k] if k is not None else 0.0
        if turnaround_s >= STALL_S:
            explained.append((i, round(turnaround_s * 1e3, 1)))
    if explained:
        print(f'\nend to end: {len(explained)} references without an answer here, explained '
              f'(index, why or ms until the next answer): {explained}')
    unexplained = [i for i in missing if i not in {e[0] for e in explained}]
    assert len(unexplained) <= 0.01 * len(r_t), \
        f'{len(unexplained)} of {len(r_t)} not answered: {unexplained} (stalls: {explained})'
    print(f'\nend to end (trajectory_node -> dynamics_node -> robot_sim_node dynamic): '
          f'{len(r_t)} references received, {n_states} of {n_expected} states of the move, '
          f'max tracking error against the plan (rad) {np.array2string(err, precision=6)}')
    assert sim.running()
    assert np.max(err) < 5e-3, err


def quintic_hermite(p0, v0, a0, p1, v1, a1, h, s):
    """
    Evaluate the quintic with these end positions, velocities, accelerations at s in [0, 1].

    Its basis (h the interval, s = t / h): H0 = 1 - 10 s^3 + 15 s^4 - 6 s^5, H1 = s - 6 s^3
    + 8 s^4 - 3 s^5, H2 = (s^2 - 3 s^3 + 3 s^4 - s^5) / 2 and their mirror images; a quintic
    is its own quintic Hermite interpolant.
    """
    h0 = 1 - 10 * s ** 3 + 15 * s ** 4 - 6 * s ** 5
    h1 = s - 6 * s ** 3 + 8 * s ** 4 - 3 * s ** 5
    h2 = (s ** 2 - 3 * s ** 3 + 3 * s ** 4 - s ** 5) / 2
    g0 = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    g1 = -4 * s ** 3 + 7 * s ** 4 - 3 * s ** 5
    g2 = (s ** 3 - 2 * s ** 4 + s ** 5) / 2
    return (h0 * p0 + h1 * h * v0 + h2 * h * h * a0
            + g0 * p1 + g1 * h * v1 + g2 * h * h * a1)


def plan_tracking(plan, peer, settle_s=0.3):
    """
    Return the tracking of a plan message by the /joint_states received.

    (max |q - q_plan| per motor joint, states received from the plan's start to its end +
    settle_s, states the sim published meanwhile (250 Hz), the longest pause between them).
    """
    order = [list(plan.joint_names).index(j) for j in MOTORS]
    t0 = stamp_ns(plan)
    pt = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9
                   for p in plan.points])
    P = np.array([p.positions for p in plan.points])[:, order]
    V = np.array([p.velocities for p in plan.points])[:, order]
    A = np.array([p.accelerations for p in plan.points])[:, order]
    window = pt[-1] + settle_s
    errs, ts = [], []
    for _, js in peer.received['/joint_states']:
        t = (stamp_ns(js) - t0) * 1e-9
        if t < 0.0 or t > window:
            continue
        if t >= pt[-1]:
            q_ref = P[-1]
        else:
            i = int(np.searchsorted(pt, t, side='right')) - 1
            h = pt[i + 1] - pt[i]
            q_ref = quintic_hermite(P[i], V[i], A[i], P[i + 1], V[i + 1], A[i + 1], h,
                                    (t - pt[i]) / h)
        th = dict(zip(js.name, js.position))
        errs.append(np.abs(np.array([th[j] for j in MOTORS]) - q_ref))
        ts.append(t)
    expected = int(window / PERIOD_S)
    if not errs:
        return np.full(len(MOTORS), math.inf), 0, expected, window
    edges = np.concatenate([[0.0], ts, [window]])
    return np.max(errs, axis=0), len(errs), expected, float(np.max(np.diff(edges)))


# ---------------------------------------------------------------- bad parameters
@pytest.mark.parametrize('node,name,value,allowed', [
    ('robot_sim_node', 'mode', 'fast', "allowed 'kinematic' or 'dynamic'"),
    ('robot_sim_node', 'kp_nm_rad', [400.0, 400.0, 400.0],
     'allowed 4 numbers in [0, 1e+06] in motor order joint1, joint2, joint5, joint4'),
    ('robot_sim_node', 'kd_nm_s_rad', [16.0, -1.0, 16.0, 2.5], 'allowed 4 numbers in [0, 10000]'),
    ('robot_sim_node', 'integration_dt_s', 0.01, 'allowed [1e-05, 0.001]'),
    ('robot_sim_node', 'feedforward_timeout_s', -1.0, 'allowed [0, 3600]'),
    ('robot_sim_node', 'realtime_priority', 100, 'allowed [0, 99]'),
    ('robot_sim_node', 'rate_hz', 'fast', 'allowed a number in [1, 2000]'),
    ('dynamics_node', 'realtime_priority', -1, 'allowed [0, 99]'),
    ('dynamics_node', 'diagnostics_period_s', 0.0, 'allowed [0.05, 60]'),
    ('dynamics_node', 'singularity_threshold', 2.0, 'allowed [0, 1]'),
])
def test_a_bad_parameter_is_one_line_naming_it(ros_context, node, name, value, allowed):
    """
    A bad parameter is refused with one line naming it (exit status 2).

    Built in-process with the real rclpy: the StartupError (exit status 2 from main) is
    the one line naming node, parameter, value and what is allowed.
    """
    from parabot_control.dynamics_node import DynamicsNode
    from parabot_control.node_util import StartupError
    from parabot_control.robot_sim_node import RobotSimNode
    from rclpy.parameter import Parameter
    node_class = {'robot_sim_node': RobotSimNode, 'dynamics_node': DynamicsNode}[node]
    with pytest.raises(StartupError) as info:
        node_class(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    message = str(info.value)
    assert message.startswith(f'{node}: parameter {name}='), message
    assert allowed in message and '\n' not in message, message
    assert info.value.code == 2


def test_a_refused_node_process_exits_2_with_one_line(node_processes, tmp_path):
    from parabot_control.processes import wait_until
    log = tmp_path / 'robot_sim_node.log'
    proc = node_processes('robot_sim_node', ros_args=['-p', 'kp_nm_rad:=[1.0, 2.0]'],
                          log_path=log)
    assert wait_until(lambda: not proc.running(), 30.0)
    assert proc.proc.returncode == 2
    lines = [x for x in log.read_text().splitlines() if x.strip()]
    assert lines == ['robot_sim_node: parameter kp_nm_rad=[1.0, 2.0]: allowed 4 numbers in '
                     '[0, 1e+06] in motor order joint1, joint2, joint5, joint4'], lines
