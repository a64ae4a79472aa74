"""
Tests of trajectory_node with the real rclpy.

trajectory_node with the real rclpy: the Move action, the reference stream, the planned
trajectory, rejections with their reasons, feedback, preemption and cancel continuity.

The node runs in-process on a multi-threaded executor (its reference stream on its own
thread, as in production); a client node on a single-threaded executor in a second thread
sends goals (from that thread: see ExecutorThread) and records the topics. Continuity
bounds come from the limits (a step in position over dt cannot exceed v_max dt, a step in
velocity a_max dt), not from the planner's own output. No timing asserts.
"""

import math
import threading
import time

import numpy as np
from parabot_control.client_util import ExecutorThread, joint_goal
from parabot_control.conversions import pose_stamped
from parabot_control.trajectory_node import TrajectoryNode
from parabot_interfaces.action import Move
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

ROBOT = load_robot()
DESC = ROBOT.description
HOME = np.array(ROBOT.home)
MOTORS = list(ROBOT.motor_joints)
V = np.array([DESC.limits[j].velocity for j in MOTORS])
A = np.array([DESC.limits[j].acceleration for j in MOTORS])
J = np.array([DESC.limits[j].jerk for j in MOTORS])


class Harness:
    """The node under test and a client on one executor spinning in a thread."""

    def __init__(self, context, rate_hz=250.0):
        self.node = TrajectoryNode(context=context, parameter_overrides=[
            Parameter('rate_hz', value=rate_hz), Parameter('feedback_rate_hz', value=20.0)])
        self.client = rclpy.create_node('trajectory_test_client', context=context)
        self.lock = threading.Lock()
        self.reference = []      # (stamp_ns, q, qd, qdd)
        self.plans = []
        self.client.create_subscription(JointTrajectory, '/parabot/reference', self._on_ref,
                                        QoSProfile(depth=100))
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.client.create_subscription(JointTrajectory, '/parabot/planned_trajectory',
                                        self.plans.append, latched)
        self.action = ActionClient(self.client, Move, '/parabot/move')
        # the node as in production (multi-threaded); the client on its own single thread
        node_executor = MultiThreadedExecutor(num_threads=self.node.executor_threads,
                                              context=context)
        node_executor.add_node(self.node)
        self.node_spinner = ExecutorThread(node_executor)
        client_executor = SingleThreadedExecutor(context=context)
        client_executor.add_node(self.client)
        self.spinner = ExecutorThread(client_executor)
        assert self.action.wait_for_server(timeout_sec=10.0)
        assert wait_for(lambda: len(self.reference) > 5, 10.0), 'no reference stream'

    def _on_ref(self, msg):
        p = msg.points[0]
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self.lock:
            self.reference.append((stamp, np.array(p.positions), np.array(p.velocities),
                                   np.array(p.accelerations)))

    def ref_arrays(self):
        with self.lock:
            ref = list(self.reference)
        ns = np.array([r[0] for r in ref], dtype=np.int64)
        self.t0_ns = int(ns[0])
        t = (ns - ns[0]) * 1e-9     # s since the first sample: exact differences (int ns)
        return t, np.array([r[1] for r in ref]), np.array([r[2] for r in ref])

    def accelerations(self):
        with self.lock:
            return np.array([r[3] for r in self.reference])

    def send(self, goal, feedback=None):
        fut = self.spinner.call(
            lambda: self.action.send_goal_async(goal, feedback_callback=feedback))
        assert wait_for(fut.done, 10.0), 'goal not answered'
        handle = fut.result()
        assert handle.accepted   # every well-formed goal is accepted (see the node docstring)
        return handle

    def result(self, handle, timeout_s=15.0):
        fut = self.spinner.call(handle.get_result_async)
        assert wait_for(fut.done, timeout_s), 'no result'
        return fut.result().result

    def close(self):
        self.spinner.stop()
        self.node_spinner.stop()
        self.node.destroy_node()
        self.client.destroy_node()


def moving_faster_than(harness, speed):
    """Return True when some joint of the newest reference sample moves faster than `speed`."""
    qd = harness.ref_arrays()[2]
    return len(qd) > 0 and float(np.max(np.abs(qd[-1]))) > speed


def wait_for(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


@pytest.fixture
def harness(ros_context):
    h = Harness(ros_context)
    yield h
    h.close()


def assert_continuous(t, q, qd, slack=1e-9):
    """
    Assert that consecutive reference samples respect the velocity and acceleration bounds.

    Consecutive reference samples: |dq| <= v_max dt and |dqd| <= a_max dt (dt from the
    stamps, which are the sample times).
    """
    dt = np.diff(t)
    assert np.all(dt > 0.0), 'stamps not increasing'
    dq = np.abs(np.diff(q, axis=0))
    dqd = np.abs(np.diff(qd, axis=0))
    worst_q = np.max(dq / (V * dt[:, None]))
    worst_qd = np.max(dqd / (A * dt[:, None]))
    assert worst_q <= 1.0 + 1e-6 and np.all(dq <= V * dt[:, None] + slack), worst_q
    assert worst_qd <= 1.0 + 1e-6 and np.all(dqd <= A * dt[:, None] + slack), worst_qd


def assert_jerk_limited(t, qdd):
    """
    Assert a jerk-limited stream: accelerations step by at most j_max dt.

    A jerk-limited stream (ruckig: piecewise-constant jerk within the limits): consecutive
    accelerations differ by at most j_max dt. A jump in acceleration (a planner restarted from
    the wrong state) breaks it; the position and velocity bounds above are too loose to see
    one.
    """
    dt = np.diff(t)
    dqdd = np.abs(np.diff(qdd, axis=0))
    worst = np.max(dqdd / (J * dt[:, None]))
    assert worst <= 1.0 + 1e-6, worst


def test_idle_stream_holds_home(harness):
    t, q, qd = harness.ref_arrays()
    np.testing.assert_array_equal(q[-1], HOME)
    assert np.all(qd == 0.0)
    assert np.all(np.diff(t) > 0.0)


def test_move_streams_reference_plan_and_feedback(harness):
    target = HOME + [0.5, 0.25, -0.2, 1.0]
    feedback = []
    handle = harness.send(joint_goal(target, 'quintic'), lambda m: feedback.append(m.feedback))
    res = harness.result(handle)
    assert res.success and res.error_code == Move.Result.SUCCESS, res.message
    np.testing.assert_array_equal(np.array(res.final_state.position), target)
    assert list(res.final_state.name) == MOTORS

    # feedback: progress in [0, 1] and non-decreasing, time left non-increasing
    assert len(feedback) >= 3
    progress = [f.progress for f in feedback]
    left = [f.time_left.sec + 1e-9 * f.time_left.nanosec for f in feedback]
    assert all(0.0 <= p <= 1.0 for p in progress)
    assert progress == sorted(progress) and left == sorted(left, reverse=True)

    # planned trajectory: the whole plan, final velocity zero, efforts filled
    assert wait_for(lambda: harness.plans, 5.0)
    plan = harness.plans[-1]
    assert list(plan.joint_names) == MOTORS
    last = plan.points[-1]
    np.testing.assert_array_equal(np.array(last.positions), target)
    assert list(last.velocities) == [0.0] * 4 and list(last.accelerations) == [0.0] * 4
    np.testing.assert_allclose(np.array(plan.points[0].positions), HOME, atol=1e-12)
    tfs = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in plan.points]
    assert tfs[0] == 0.0 and np.all(np.diff(tfs) > 0.0)
    # joint4 moves 1 rad at a = 10 rad/s^2 -> quintic T = sqrt(10 / (sqrt(3) * 10)) = 0.760 s;
    # joint1 (0.5 rad, v 3, a 6): 0.694 s; joint2 (0.25, a 5): 0.537 s -> T = 0.760 s
    assert tfs[-1] == pytest.approx(math.sqrt(1.0 / math.sqrt(3.0)), abs=1e-9)
    effort = np.array([p.effort for p in plan.points])
    assert effort.shape == (len(plan.points), 4) and np.all(np.isfinite(effort))
    # at rest at the end: the base yaw axis is vertical, gravity has no moment about it, and
    # the wrist roll axis carries a payload on its axis: both torques vanish; the shoulder
    # motors hold the arm against gravity (non-zero)
    assert abs(effort[-1, 0]) < 1e-9 and abs(effort[-1, 3]) < 1e-9
    assert abs(effort[-1, 1]) > 0.1 and abs(effort[-1, 2]) > 0.1

    # the reference stream went there continuously and holds the target
    assert wait_for(lambda: np.array_equal(harness.ref_arrays()[1][-1], target), 2.0)
    t, q, qd = harness.ref_arrays()
    assert_continuous(t, q, qd)
    assert np.max(np.abs(qd)) > 0.5      # it really moved
    assert np.all(qd[-1] == 0.0)


def test_rejections_give_the_reason_and_change_nothing(harness):
    bad = []
    g = joint_goal(HOME + [0.0, 2.0, 0.0, 0.0])
    bad.append((g, 'joint2'))
    g = joint_goal(HOME)
    g.joint_target.name = ['joint1', 'joint2', 'joint9', 'joint4']
    bad.append((g, "'joint9'"))
    g = joint_goal(HOME)
    g.joint_target.position[3] = float('nan')
    bad.append((g, 'nan'))
    bad.append((joint_goal(HOME + 0.1, 'trapezoid'), "'trapezoid'"))
    for s in (1.5, -0.2, float('nan')):
        bad.append((joint_goal(HOME + 0.1, 'quintic', s), 'speed_scale'))
    bad.append((joint_goal(HOME + [0, 0, 0, 2.0], 'quintic', 1.0, 0.3), 'too short'))
    g = Move.Goal()
    g.target_type = Move.Goal.TARGET_POSE
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.4]
    g.pose_target = pose_stamped(far)
    bad.append((g, 'out_of_reach'))
    g = Move.Goal()
    g.target_type = Move.Goal.TARGET_POSE
    g.pose_target = pose_stamped(ROBOT.fk(HOME), frame_id='world')
    bad.append((g, "'world'"))
    g = Move.Goal()
    g.target_type = 7
    bad.append((g, 'target_type'))
    for goal, needle in bad:
        res = harness.result(harness.send(goal))
        assert not res.success and res.error_code == Move.Result.REJECTED, res.message
        assert res.message.startswith('rejected: ') and needle in res.message, res.message
    assert harness.plans == []         # nothing was planned
    n = len(harness.ref_arrays()[0])
    assert wait_for(lambda: len(harness.ref_arrays()[0]) >= n + 10, 2.0)   # 10 more samples
    t, q, qd = harness.ref_arrays()
    assert np.all(q == HOME) and np.all(qd == 0.0)


def test_pose_goal_solved_with_ik(harness):
    q_target = HOME + [0.4, 0.2, -0.1, 0.3]
    goal = Move.Goal()
    goal.target_type = Move.Goal.TARGET_POSE
    goal.pose_target = pose_stamped(ROBOT.fk(q_target))
    goal.profile = 'jerk_limited'
    res = harness.result(harness.send(goal))
    assert res.success, res.message
    # the tool pose of the final state is the requested one
    T = ROBOT.fk(np.array(res.final_state.position))
    np.testing.assert_allclose(T, ROBOT.fk(q_target), atol=1e-9)


def test_preemption_mid_move_is_continuous(harness):
    first = HOME + [1.2, 0.5, -0.4, 2.5]
    h1 = harness.send(joint_goal(first, 'jerk_limited'))
    assert wait_for(lambda: moving_faster_than(harness, 1.0), 5.0)
    # a bad goal mid-move is refused and does not disturb the move
    res_bad = harness.result(harness.send(joint_goal(HOME + [0, 2.0, 0, 0])))
    assert res_bad.error_code == Move.Result.REJECTED
    assert moving_faster_than(harness, 1.0)
    second = HOME + [-0.8, -0.3, 0.2, -1.0]     # turn back while moving
    t_switch = time.time()
    h2 = harness.send(joint_goal(second, 'quintic'))
    r1 = harness.result(h1)
    assert not r1.success and r1.error_code == Move.Result.PREEMPTED, r1.message
    r2 = harness.result(h2)
    assert r2.success, r2.message
    np.testing.assert_array_equal(np.array(r2.final_state.position), second)
    assert wait_for(lambda: np.array_equal(harness.ref_arrays()[1][-1], second), 2.0)
    t, q, qd = harness.ref_arrays()
    assert_continuous(t, q, qd)
    # both moves are jerk-limited (the quintic asked for mid-move is planned with ruckig)
    assert_jerk_limited(t, harness.accelerations()[:len(t)])
    # the switch really happened while moving fast
    near = np.abs(t - (t_switch - harness.t0_ns * 1e-9)) < 0.05
    assert near.any() and np.max(np.abs(qd[near])) > 1.0
    # the second plan starts from the moving reference state at its start stamp
    assert wait_for(lambda: len(harness.plans) >= 2, 2.0), len(harness.plans)
    plan = harness.plans[-1]
    start = (plan.header.stamp.sec * 1_000_000_000 + plan.header.stamp.nanosec
             - harness.t0_ns) * 1e-9
    k = int(np.argmin(np.abs(t - start)))
    dt = abs(t[k] - start)
    assert dt <= 0.004 + 1e-9, dt                 # a reference sample within one period
    p0 = plan.points[0]
    assert np.max(np.abs(np.array(p0.velocities))) > 1.0    # it starts while moving
    np.testing.assert_array_less(np.abs(np.array(p0.positions) - q[k]), V * dt + 1e-9)
    np.testing.assert_array_less(np.abs(np.array(p0.velocities) - qd[k]), A * dt + 1e-9)


def test_cancel_brakes_to_rest_continuously(harness):
    target = HOME + [1.5, 0.0, 0.0, 3.0]
    h = harness.send(joint_goal(target, 'jerk_limited'))
    assert wait_for(lambda: moving_faster_than(harness, 1.0), 5.0)
    fut = harness.spinner.call(h.cancel_goal_async)
    assert wait_for(fut.done, 5.0)
    res = harness.result(h)
    assert not res.success and res.error_code == Move.Result.CANCELED, res.message
    assert wait_for(lambda: not moving_faster_than(harness, 0.0), 2.0)   # the stream at rest
    t, q, qd = harness.ref_arrays()
    assert_continuous(t, q, qd)
    assert_jerk_limited(t, harness.accelerations()[:len(t)])   # the brake too
    assert np.all(qd[-1] == 0.0)
    assert abs(q[-1, 0] - target[0]) > 0.1, res.message     # stopped short of the target
    np.testing.assert_allclose(np.array(res.final_state.position), q[-1], atol=1e-12)


def test_node_process_at_1khz_moves_and_streams(ros_context, node_processes, tmp_path):
    """
    The installed executable at 1 kHz serves a move across processes.

    The installed executable (main(), params file, rate_hz 1000) serves a move across
    processes; the stream received here reaches the target continuously.
    """
    from parabot_control.processes import config_dir
    log = tmp_path / 'trajectory_node.log'
    proc = node_processes('trajectory_node', config_dir() / 'trajectory_node.yaml',
                          ros_args=['-p', 'rate_hz:=1000.0'], log_path=log)
    client = rclpy.create_node('trajectory_process_client', context=ros_context)
    ref = []
    client.create_subscription(JointTrajectory, '/parabot/reference', ref.append,
                               QoSProfile(depth=1000))
    action = ActionClient(client, Move, '/parabot/move')
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(client)
    spinner = ExecutorThread(executor)
    try:
        assert action.wait_for_server(timeout_sec=20.0), log.read_text()
        assert wait_for(lambda: len(ref) > 10, 10.0)
        target = HOME + [-0.4, 0.2, 0.1, -1.0]
        fut = spinner.call(lambda: action.send_goal_async(joint_goal(target, 'jerk_limited')))
        assert wait_for(fut.done, 10.0) and fut.result().accepted
        res_fut = spinner.call(fut.result().get_result_async)
        assert wait_for(res_fut.done, 15.0)
        res = res_fut.result().result
        assert res.success, res.message
        assert wait_for(lambda: list(ref[-1].points[0].positions) == list(target), 2.0)
    finally:
        spinner.stop()
        client.destroy_node()
    assert proc.running(), log.read_text()
    ns = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in ref],
                  dtype=np.int64)
    t = (ns - ns[0]) * 1e-9
    q = np.array([m.points[0].positions for m in ref])
    qd = np.array([m.points[0].velocities for m in ref])
    assert_continuous(t, q, qd)
    assert np.max(np.abs(qd)) > 0.5


@pytest.mark.parametrize('name,value,needle', [
    ('default_profile', 'trapezoid', "default_profile='trapezoid': allowed quintic or "
                                     'jerk_limited or time_optimal'),
    ('torque_policy', 'hope', "torque_policy='hope': allowed slow_down or reject or ignore"),
    ('max_pending_goals', 0, 'max_pending_goals=0: allowed [1, 64]'),
    ('max_duration_s', 8000.0, 'max_duration_s=8000.0: allowed [1, 7600]'),
    ('realtime_priority', 100, 'realtime_priority=100: allowed [0, 99]'),
])
def test_bad_parameter_is_one_line_refusal(ros_context, name, value, needle):
    from parabot_control.node_util import StartupError
    with pytest.raises(StartupError) as info:
        TrajectoryNode(context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    message = str(info.value)
    assert message == f'trajectory_node: parameter {needle}', message
    assert info.value.code == 2
