"""
The Move action under abuse (issue 16.2, 16.3), against the trajectory_node process.

Over 100 goals: a storm of 50 valid goals 20 ms apart and one of 30 sent at once (the issue's
reproductions: on main 14 and 10 of them never got a goal response), malformed goals (each
REJECTED naming its field), extreme valid ones (600 s and 3600 s moves, the slowest allowed
speed scale) and the two goals that exhausted memory on main (duration.sec = 2147483647,
speed_scale = 1e-6). Asserted: every goal gets a goal response and a result (0 lost), no
result is an internal error and the node process keeps running (0 crashes), a good goal sent
at any point of the run is answered within 1 s, and every reference sample received is inside
the joint limits, the parallelogram range and the velocity and acceleration limits, with steps
bounded by v_max dt and a_max dt (bounds from the limits, not from the planner).
"""

import threading
import time

import numpy as np
from parabot_control.client_util import ExecutorThread, joint_goal
from parabot_control.conversions import pose_stamped
from parabot_interfaces.action import Move
from parabot_model import load_robot
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from trajectory_msgs.msg import JointTrajectory

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
MOTORS = list(ROBOT.motor_joints)
LO = np.array([DESC.limits[j].lower for j in MOTORS])
HI = np.array([DESC.limits[j].upper for j in MOTORS])
V = np.array([DESC.limits[j].velocity for j in MOTORS])
A = np.array([DESC.limits[j].acceleration for j in MOTORS])
PSI_MIN, PSI_MAX = DESC.parallelogram_range
ANSWER_S = 1.0          # a good goal is answered within this, at any point of the run
RESULT_TIMEOUT_S = 20.0
TERMINAL = (Move.Result.SUCCESS, Move.Result.REJECTED, Move.Result.PREEMPTED,
            Move.Result.CANCELED)


class Sent:
    """One goal: when it was sent, its goal response and its result."""

    def __init__(self, label, goal, needle=None):
        self.label, self.goal, self.needle = label, goal, needle
        self.sent = time.monotonic()
        self.future = None
        self.answered = None         # monotonic time of the goal response
        self.result_future = None


class Fuzzer:
    """
    The fuzzing client, with action queues as deep as the node's.

    The client: its action queues are as deep as the node's (action_queue_depth), since
    a client's own response queue (rclpy's default depth 10) drops the responses to a burst
    it sends faster than it takes them (30 at once: 20 lost on the client side).
    """

    def __init__(self, context, depth=100):
        self.node = rclpy.create_node('move_fuzz_client', context=context)
        deep = QoSProfile(depth=depth)
        self.action = ActionClient(self.node, Move, '/parabot/move',
                                   goal_service_qos_profile=deep,
                                   result_service_qos_profile=deep,
                                   cancel_service_qos_profile=deep)
        self.lock = threading.Lock()
        self.ref = []
        self.node.create_subscription(JointTrajectory, '/parabot/reference', self._on_ref,
                                      QoSProfile(depth=1000))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(self.node)
        self.spinner = ExecutorThread(executor, period_s=0.005)
        self.goals = []

    def _on_ref(self, msg):
        p = msg.points[0]
        with self.lock:
            self.ref.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec,
                             p.positions, p.velocities, p.accelerations))

    def send_many(self, items):
        """Send (label, goal, needle) items from the spin thread, back to back."""
        def send():
            out = []
            for label, goal, needle in items:
                s = Sent(label, goal, needle)
                s.future = self.action.send_goal_async(goal)
                s.future.add_done_callback(lambda f, s=s: setattr(s, 'answered',
                                                                  time.monotonic()))
                out.append(s)
            return out
        sent = self.spinner.call(send)
        self.goals.extend(sent)
        return sent

    def answered(self, sent, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not all(
                s.future.done() and s.answered is not None for s in sent):
            time.sleep(0.01)
        return [s for s in sent if not s.future.done() or s.answered is None]

    def results(self, sent, timeout_s=RESULT_TIMEOUT_S):
        for s in sent:
            handle = s.future.result()
            assert handle.accepted, s.label     # the node accepts and answers with a reason
            if s.result_future is None:
                s.result_future = self.spinner.call(handle.get_result_async)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not all(s.result_future.done() for s in sent):
            time.sleep(0.01)
        missing = [s.label for s in sent if not s.result_future.done()]
        assert not missing, f'no result for {len(missing)} goals: {missing[:10]}'
        return [s.result_future.result().result for s in sent]

    def probe(self, q):
        """Send a good goal, answered within ANSWER_S (goal response) whatever runs."""
        (s,) = self.send_many([('probe', joint_goal(q, 'jerk_limited'), None)])
        assert not self.answered([s], 10.0), 'probe goal never answered'
        latency = s.answered - s.sent
        assert latency <= ANSWER_S, f'probe answered after {latency:.3f} s'
        return s, latency

    def close(self):
        self.spinner.stop()
        self.node.destroy_node()


def valid_targets(n, rng):
    """Draw n motor targets inside the joint limits and the parallelogram range, near home."""
    out = []
    while len(out) < n:
        q = HOME + rng.uniform(-1.0, 1.0, 4) * [1.0, 0.4, 0.4, 2.0]
        psi = q[1] - q[2]
        if np.all(q > LO + 0.05) and np.all(q < HI - 0.05) and \
                PSI_MIN + 0.05 < psi < PSI_MAX - 0.05:
            out.append(q)
    return out


def malformed_goals():
    """(label, goal, needle): goals the node must refuse naming the field (or the value)."""
    items = []

    def joints(label, needle, edit, **kw):
        g = joint_goal(HOME + [0.1, 0.05, -0.05, 0.2], **kw)
        edit(g)
        items.append((label, g, needle))

    def set_pos(i, v):
        def edit(g):
            p = list(g.joint_target.position)
            p[i] = v
            g.joint_target.position = p
        return edit
    joints('nan', 'nan', set_pos(3, float('nan')))
    joints('inf', 'inf', set_pos(0, float('inf')))
    joints('huge', 'joint1', set_pos(0, 1e308))
    joints('-huge', 'joint2', set_pos(1, -1e308))
    joints('1e18', 'joint4', set_pos(3, 1e18))
    joints('unknown joint', "'joint9'",
           lambda g: setattr(g.joint_target, 'name', ['joint1', 'joint2', 'joint9', 'joint4']))
    joints('duplicate joint', 'duplicate',
           lambda g: setattr(g.joint_target, 'name', ['joint1', 'joint2', 'joint2', 'joint4']))
    joints('length mismatch', 'position has',
           lambda g: setattr(g.joint_target, 'position', [0.0, -1.5, -3.0]))
    joints('empty', 'missing', lambda g: (setattr(g.joint_target, 'name', []),
                                          setattr(g.joint_target, 'position', [])))
    joints('bad profile', "'trapezoid'", lambda g: None, profile='trapezoid')
    joints('long profile', 'profile', lambda g: None, profile='x' * 5000)
    for s in (-1.0, 2.0, float('nan'), float('inf'), 1e-300, 1e-6):
        joints(f'speed_scale {s!r}', 'speed_scale', lambda g: None, speed_scale=s)
    joints('duration 2**31-1', 'duration',
           lambda g: setattr(g.duration, 'sec', 2147483647))
    joints('negative duration', 'duration', lambda g: setattr(g.duration, 'sec', -5))
    joints('duration too short', 'too short', lambda g: None, profile='quintic',
           duration_s=0.01)
    joints('beyond the limits', 'joint2', set_pos(1, HOME[1] + 2.0))
    g = Move.Goal()
    g.target_type = 255
    items.append(('target_type', g, 'target_type'))
    T = ROBOT.fk(HOME + [0.2, 0.1, -0.1, 0.3])
    g = Move.Goal(target_type=Move.Goal.TARGET_POSE)
    g.pose_target = pose_stamped(T, frame_id='world')
    items.append(('frame', g, "'world'"))
    g = Move.Goal(target_type=Move.Goal.TARGET_POSE)
    g.pose_target = pose_stamped(T)
    g.pose_target.pose.position.x = float('nan')
    items.append(('pose nan', g, 'pose_target'))
    g = Move.Goal(target_type=Move.Goal.TARGET_POSE)
    g.pose_target = pose_stamped(T)
    g.pose_target.pose.orientation.w = 0.0
    g.pose_target.pose.orientation.x = g.pose_target.pose.orientation.y = 0.0
    g.pose_target.pose.orientation.z = 0.0
    items.append(('zero quaternion', g, 'pose_target'))
    far = np.eye(4)
    far[:3, 3] = [30.0, 0.0, 0.4]
    g = Move.Goal(target_type=Move.Goal.TARGET_POSE, position_only=True)
    g.pose_target = pose_stamped(far)
    items.append(('out of reach', g, 'pose_target'))
    return items


def check_stream(ref):
    """Every received reference sample within the limits, steps bounded by the limits."""
    t = np.array([r[0] for r in ref], dtype=np.int64)
    q = np.array([r[1] for r in ref])
    qd = np.array([r[2] for r in ref])
    qdd = np.array([r[3] for r in ref])
    assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))
    tol = 1e-9
    assert np.all(q >= LO - tol) and np.all(q <= HI + tol), 'reference outside joint limits'
    psi = q[:, 1] - q[:, 2]
    assert np.all(psi >= PSI_MIN - tol) and np.all(psi <= PSI_MAX + tol), 'psi outside'
    assert np.all(np.abs(qd) <= V * (1 + 1e-9)), np.max(np.abs(qd) / V)
    assert np.all(np.abs(qdd) <= A * (1 + 1e-9)), np.max(np.abs(qdd) / A)
    dt = np.diff(t) * 1e-9
    assert np.all(dt > 0.0), 'stamps not increasing'
    assert np.all(np.abs(np.diff(q, axis=0)) <= V * dt[:, None] * (1 + 1e-6) + tol)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= A * dt[:, None] * (1 + 1e-6) + tol)


def test_move_goals_under_abuse_all_answered(ros_context, node_processes, tmp_path):
    from parabot_control.processes import config_dir
    t_start = time.monotonic()
    log = tmp_path / 'trajectory_node.log'
    proc = node_processes('trajectory_node', config_dir() / 'trajectory_node.yaml',
                          log_path=log)
    fz = Fuzzer(ros_context)
    rng = np.random.default_rng(16)
    try:
        assert fz.action.wait_for_server(timeout_sec=20.0), log.read_text()
        deadline = time.monotonic() + 10.0
        while len(fz.ref) < 10 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(fz.ref) >= 10, 'no reference stream'
        probes = [fz.probe(HOME + [0.2, 0.1, -0.1, 0.5])]

        # storm 1: 50 valid goals 20 ms apart (the last one wins)
        targets = valid_targets(90, rng)
        storm1 = []
        t_next = time.monotonic()
        for k in range(50):
            profile = ('jerk_limited', 'quintic', '')[k % 3]
            storm1 += fz.send_many([(f'storm1[{k}]', joint_goal(targets[k], profile), None)])
            t_next += 0.02
            time.sleep(max(0.0, t_next - time.monotonic()))
        probes.append(fz.probe(targets[50]))
        lost = fz.answered(storm1, 10.0)
        assert not lost, f'storm 1: {len(lost)} of 50 goals without a goal response'

        # storm 2: 30 valid goals at once
        storm2 = fz.send_many([(f'storm2[{k}]', joint_goal(targets[51 + k], 'jerk_limited'),
                                None) for k in range(30)])
        probes.append(fz.probe(targets[0]))
        lost = fz.answered(storm2, 10.0)
        assert not lost, f'storm 2: {len(lost)} of 30 goals without a goal response'

        # malformed goals, one after the other while a move runs
        bad = fz.send_many(malformed_goals())
        assert not fz.answered(bad, 10.0)
        for s, res in zip(bad, fz.results(bad)):
            assert res.error_code == Move.Result.REJECTED, (s.label, res.message)
            assert res.message.startswith('rejected: ') and s.needle in res.message, \
                (s.label, res.message)

        # extreme but valid: long moves (each preempted by the next goal), slowest scale
        # (each from rest: a tiny speed scale cannot take over a fast move, ruckig refuses;
        # the probe that preempts it brings the arm to rest again)
        fz.results(fz.goals)                # the storms are over: every goal has its result
        (settle,) = fz.send_many([('settle', joint_goal(targets[0], 'jerk_limited'), None)])
        assert not fz.answered([settle], 10.0)
        res = fz.results([settle])[0]
        assert res.error_code == Move.Result.SUCCESS, res.message
        extreme = []
        for label, goal in (('600 s', joint_goal(targets[1], 'jerk_limited', 0.0, 600.0)),
                            ('3600 s', joint_goal(targets[2], 'quintic', 0.0, 3600.0)),
                            ('slowest', joint_goal(targets[3], 'jerk_limited', 0.0025))):
            if extreme:
                res = fz.results([probes[-1][0]])[0]
                assert res.error_code == Move.Result.SUCCESS, res.message
            extreme += fz.send_many([(label, goal, None)])
            assert not fz.answered(extreme[-1:], 10.0)
            probes.append(fz.probe(targets[4 + len(extreme)]))
        assert not fz.answered(extreme, 10.0)
        fz.send_many([('final', joint_goal(targets[10], 'jerk_limited'), None)])

        everything = fz.goals
        assert not fz.answered(everything, 10.0), 'goals without a goal response'
        results = fz.results(everything)
        codes = [r.error_code for r in results]
        labels = {s.label: r for s, r in zip(everything, results)}
        assert all(c in TERMINAL for c in codes), \
            [(s.label, r.message) for s, r in zip(everything, results) if r.error_code
             not in TERMINAL]
        for s, r in zip(everything, results):
            if r.error_code == Move.Result.REJECTED:
                assert r.message.startswith('rejected: '), (s.label, r.message)
            if s in storm1 + storm2 and r.error_code == Move.Result.REJECTED:
                assert 'busy: ' in r.message, (s.label, r.message)    # valid goals
        for label in ('600 s', '3600 s', 'slowest'):
            assert labels[label].error_code == Move.Result.PREEMPTED, labels[label].message
        assert labels['final'].error_code == Move.Result.SUCCESS, labels['final'].message
        np.testing.assert_array_equal(np.array(labels['final'].final_state.position),
                                      targets[10])
        # the last goal of each storm is the one the arm went to (the newest wins)
        assert results[everything.index(storm1[-1])].error_code != Move.Result.REJECTED
        assert len(everything) >= 100, len(everything)
        with fz.lock:
            ref = list(fz.ref)
        check_stream(ref)
        assert proc.running(), log.read_text()
        busy = sum('busy: ' in r.message for r in results)
        latencies = [s.answered - s.sent for s in everything]
        print(f'\nmove fuzz: {len(everything)} goals, 0 lost, {busy} busy, '
              f'{sum(c == Move.Result.REJECTED for c in codes) - busy} rejected as malformed, '
              f'goal response max {max(latencies) * 1e3:.0f} ms (probes '
              f'{max(p[1] for p in probes) * 1e3:.0f} ms), {len(ref)} reference samples, '
              f'{time.monotonic() - t_start:.1f} s')
        assert 'Traceback' not in log.read_text(), log.read_text()
    finally:
        fz.close()
