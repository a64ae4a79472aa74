"""
/parabot/follow_trajectory (FollowTrajectory.action) of trajectory_node, with the real rclpy.

Pure checks of the goal (joint_trajectory_controller's error codes; the points -> plan
conversion is parabot_model.follow's, tested in parabot_model/test/test_follow.py), then the
action on an in-process trajectory_node: the reference stream passes through the points; a
/joint_states that does not follow gives PATH_TOLERANCE_VIOLATED; a goal outside the limits
INVALID_GOAL.
"""

import threading

import numpy as np
from parabot_control.client_util import ExecutorThread
from parabot_control.conversions import joint_trajectory_msg
from parabot_control.follow_trajectory import validate_goal
from parabot_control.processes import wait_until as wait_for
from parabot_control.trajectory_node import TrajectoryNode
from parabot_interfaces.action import FollowTrajectory
from parabot_interfaces.msg import JointTolerance
from parabot_model import load_robot
from parabot_model.follow import plan_from_points
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

ROBOT = load_robot()
HOME = np.array(ROBOT.home)
R = FollowTrajectory.Result


def _points(duration_s=1.5, n=31, amplitude=0.2):
    """Return a smooth motion from home at rest (q = home + A (1 - cos(2 pi t / T)) / 2)."""
    t = np.linspace(0.0, duration_s, n)
    w = 2 * np.pi / duration_s
    shape = np.array([1.0, 0.5, -0.5, 1.0]) * amplitude
    q = HOME + shape * (0.5 * (1 - np.cos(w * t)))[:, None]
    qd = shape * (0.5 * w * np.sin(w * t))[:, None]
    qdd = shape * (0.5 * w * w * np.cos(w * t))[:, None]
    qd[-1] = 0.0
    qdd[-1] = 0.0
    return t, q, qd, qdd


def _goal(t, q, qd=None, qdd=None, names=None):
    goal = FollowTrajectory.Goal()
    if qd is None:
        traj = joint_trajectory_msg(t, q, q, q)
        for p in traj.points:
            p.velocities, p.accelerations = [], []
    else:
        traj = joint_trajectory_msg(t, q, qd, qdd)
    if names is not None:
        traj.joint_names = names
    goal.trajectory = traj
    return goal


@pytest.mark.parametrize('case, code, needle', [
    ('names', R.INVALID_JOINTS, 'unknown joint'),
    ('missing', R.INVALID_JOINTS, 'missing motor joint'),
    ('nan', R.INVALID_GOAL, 'not finite'),
    ('old', R.OLD_HEADER_TIMESTAMP, 'ended'),
    ('tolerance', R.INVALID_GOAL, 'path_tolerance[0].position'),
    ('velocities_only', R.INVALID_GOAL, 'both velocities and accelerations'),
])
def test_goal_error_codes(case, code, needle):
    t, q, qd, qdd = _points()
    goal = _goal(t, q, qd, qdd)
    now = 10_000_000_000_000
    if case == 'names':
        goal.trajectory.joint_names = ['joint1', 'joint2', 'joint5', 'wrist']
    elif case == 'missing':
        goal.trajectory.joint_names = ['joint1', 'joint2', 'joint5']
    elif case == 'nan':
        goal.trajectory.points[3].positions[1] = float('nan')
    elif case == 'old':
        goal.trajectory.header.stamp.sec = 100
    elif case == 'tolerance':
        goal.path_tolerance = [JointTolerance(name='joint1', position=-1.0)]
    else:
        for p in goal.trajectory.points:
            p.accelerations = []
    got, message, _ = validate_goal(goal, now)
    assert got == code and needle in message, message


class Harness:
    """trajectory_node in-process (multi-threaded) and a client with /joint_states."""

    def __init__(self, context):
        self.node = TrajectoryNode(context=context)
        self.client = rclpy.create_node('follow_test_client', context=context)
        self.lock = threading.Lock()
        self.reference = []
        self.client.create_subscription(JointTrajectory, '/parabot/reference', self._on_ref,
                                        QoSProfile(depth=100))
        self.js = self.client.create_publisher(JointState, '/joint_states', 10)
        self.action = ActionClient(self.client, FollowTrajectory, '/parabot/follow_trajectory')
        ex = MultiThreadedExecutor(num_threads=self.node.executor_threads, context=context)
        ex.add_node(self.node)
        self.node_spinner = ExecutorThread(ex)
        cex = SingleThreadedExecutor(context=context)
        cex.add_node(self.client)
        self.spinner = ExecutorThread(cex)
        assert self.action.wait_for_server(timeout_sec=10.0)

    def _on_ref(self, msg):
        p = msg.points[0]
        with self.lock:
            self.reference.append((msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec,
                                   np.array(p.positions)))

    def run(self, goal, timeout_s=20.0):
        fut = self.spinner.call(lambda: self.action.send_goal_async(goal))
        assert wait_for(fut.done, 10.0)
        handle = fut.result()
        assert handle.accepted
        res = self.spinner.call(handle.get_result_async)
        assert wait_for(res.done, timeout_s)
        return res.result().result

    def close(self):
        self.spinner.stop()
        self.node_spinner.stop()
        self.node.destroy_node()
        self.client.destroy_node()


@pytest.fixture
def harness(ros_context):
    h = Harness(ros_context)
    yield h
    h.close()


def test_trajectory_plays_through_its_points(harness):
    t, q, qd, qdd = _points()
    result = harness.run(_goal(t, q, qd, qdd))
    assert result.error_code == R.SUCCESSFUL, result.error_string
    with harness.lock:
        ref = list(harness.reference)
    stamps = np.array([r[0] for r in ref], dtype=np.int64)
    Q = np.array([r[1] for r in ref])
    # the samples that moved: their positions lie on the plan through the points
    moved = np.flatnonzero(np.abs(Q - HOME).max(axis=1) > 1e-9)
    assert len(moved) > 50
    start_ns = stamps[moved[0] - 1]
    plan, _ = plan_from_points(t, q, qd, qdd)
    tt = np.clip((stamps[moved] - start_ns) * 1e-9, 0.0, plan.duration_s)
    # the first moving sample lies within one period after the start
    err = np.abs(plan.sample_arrays(tt)[0] - Q[moved]).max()
    v = np.abs(qd).max()
    assert err < v * 0.0045
    assert np.abs(Q[-1] - q[-1]).max() < 1e-9


def test_goal_outside_the_limits_is_invalid_and_nothing_moves(harness):
    t, q, qd, qdd = _points(amplitude=3.0)
    result = harness.run(_goal(t, q, qd, qdd))
    assert result.error_code == R.INVALID_GOAL
    assert 'outside its limits' in result.error_string or 'beyond its limit' in \
        result.error_string
    with harness.lock:
        assert np.abs(harness.reference[-1][1] - HOME).max() < 1e-12


def test_arm_that_does_not_follow_violates_the_path_tolerance(harness):
    t, q, qd, qdd = _points()
    goal = _goal(t, q, qd, qdd)
    goal.path_tolerance = [JointTolerance(name='joint1', position=0.02)]
    stop = threading.Event()

    def stuck_arm():        # /joint_states holding home: the arm does not move
        while not stop.is_set():
            harness.js.publish(JointState(name=list(ROBOT.motor_joints),
                                          position=HOME.tolist(), velocity=[0.0] * 4))
            stop.wait(0.01)
    th = threading.Thread(target=stuck_arm)
    th.start()
    try:
        result = harness.run(goal)
    finally:
        stop.set()
        th.join()
    assert result.error_code == R.PATH_TOLERANCE_VIOLATED
    assert 'joint1' in result.error_string and 'braked to rest' in result.error_string
