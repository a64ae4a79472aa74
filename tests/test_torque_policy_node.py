"""
trajectory_node's torque_policy with the real rclpy: slow_down, reject, a payload it cannot hold.

The node runs in-process (multi-threaded executor), a client on a second executor. The goal
is a move from home that asks joint2 for more than peak x margin at full speed (found with
the model's ignore policy). References: the planned trajectory's own effort column
(robot.motor_torques at its points) against the limits, the reference stream standing still
for refused goals. No timing asserts.
"""

import re
import time

import numpy as np
from parabot_control.client_util import ExecutorThread, joint_goal
from parabot_control.trajectory_node import TrajectoryNode
from parabot_interfaces.action import Move
from parabot_model import load_robot
from parabot_model import torque_check as tc
from parabot_model.description import default_config_path, load_yaml
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory
import yaml

ROBOT = load_robot()
HOME = np.array(ROBOT.home)
ALLOWED = tc.torque_limits(ROBOT)
# a move from home the motors cannot follow at full speed: joint2 swings the arm forward
DEMANDING = HOME + np.array([1.0, -0.75, 0.3, 0.0])


def wait_for(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


class PolicyHarness:
    """trajectory_node with the given parameters, a client, the topics recorded."""

    def __init__(self, context, **params):
        self.node = TrajectoryNode(context=context, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.client = rclpy.create_node('torque_policy_client', context=context)
        self.plans, self.reference = [], []
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.client.create_subscription(JointTrajectory, '/parabot/planned_trajectory',
                                        self.plans.append, latched)
        self.client.create_subscription(
            JointTrajectory, '/parabot/reference',
            lambda m: self.reference.append(np.array(m.points[0].positions)),
            QoSProfile(depth=100))
        self.action = ActionClient(self.client, Move, '/parabot/move')
        node_executor = MultiThreadedExecutor(num_threads=self.node.executor_threads,
                                              context=context)
        node_executor.add_node(self.node)
        self.node_spinner = ExecutorThread(node_executor)
        client_executor = SingleThreadedExecutor(context=context)
        client_executor.add_node(self.client)
        self.spinner = ExecutorThread(client_executor)
        assert self.action.wait_for_server(timeout_sec=10.0)
        assert wait_for(lambda: len(self.reference) > 5, 10.0), 'no reference stream'

    def move(self, goal, feedback=None, timeout_s=20.0):
        fut = self.spinner.call(
            lambda: self.action.send_goal_async(goal, feedback_callback=feedback))
        assert wait_for(fut.done, 10.0), 'goal not answered'
        res = self.spinner.call(fut.result().get_result_async)
        assert wait_for(res.done, timeout_s), 'no result'
        return res.result().result

    def close(self):
        self.spinner.stop()
        self.node_spinner.stop()
        self.node.destroy_node()
        self.client.destroy_node()


def test_demanding_goal_is_infeasible_at_full_speed():
    # the premise of the node tests below, from the model
    res = ROBOT.plan_move(HOME, DEMANDING, 'jerk_limited', torque_policy='ignore')
    assert res.success and not res.torque_check.ok, res.torque_check
    assert res.torque_check.joint == 'joint2'


@pytest.mark.parametrize('profile', ['quintic', 'jerk_limited'])
def test_slow_down_reports_and_fits(ros_context, profile):
    h = PolicyHarness(ros_context)
    try:
        feedback = []
        res = h.move(joint_goal(DEMANDING, profile), lambda m: feedback.append(m.feedback))
        assert res.success, res.message
        assert res.slowed_by > 1.0 and 'slowed down' in res.message, res.message
        assert feedback and all(f.slowed_by == res.slowed_by for f in feedback)
        np.testing.assert_allclose(res.torque_limits_nm, ALLOWED)
        assert np.all(np.array(res.peak_motor_torques_nm) <= ALLOWED)
        assert wait_for(lambda: h.plans, 5.0)
        effort = np.array([p.effort for p in h.plans[-1].points])
        assert np.all(np.abs(effort[1:-1]) <= ALLOWED)      # the torque it was checked with
        assert np.max(np.abs(effort[:, 1])) > 0.95 * ALLOWED[1]   # and not slowed needlessly
    finally:
        h.close()


def test_reject_policy_names_motor_and_nothing_moves(ros_context):
    h = PolicyHarness(ros_context, torque_policy='reject')
    try:
        res = h.move(joint_goal(DEMANDING, 'jerk_limited'))
        assert not res.success and res.error_code == Move.Result.REJECTED
        assert res.message.startswith('rejected: joint2 needs ') and ' N.m at t = ' in \
            res.message and ', limit 8.10 N.m' in res.message, res.message
        n = len(h.reference)
        assert wait_for(lambda: len(h.reference) >= n + 10, 2.0)
        assert h.plans == [] and all(np.array_equal(q, HOME) for q in h.reference)
    finally:
        h.close()


def test_payload_it_cannot_hold_is_rejected_and_nothing_moves(ros_context, tmp_path):
    raw = load_yaml(default_config_path().read_text())
    raw['design']['bodies']['body4']['parts'][0]['mass_kg'] = 3.0
    path = tmp_path / 'heavy.yaml'
    path.write_text(yaml.safe_dump(raw))
    h = PolicyHarness(ros_context, robot_config=str(path))
    try:
        res = h.move(joint_goal(HOME + [0.0, 0.57, 0.54, 0.0], 'quintic'))
        assert not res.success and res.error_code == Move.Result.REJECTED
        assert re.fullmatch(r'rejected: joint\d cannot hold the arm at the target: static '
                            r'torque \d+\.\d N\.m \(gravity and payload \d+\.\d \+ Coulomb '
                            r'friction 0\.150\), limit 8\.10 N\.m', res.message), res.message
        n = len(h.reference)
        assert wait_for(lambda: len(h.reference) >= n + 10, 2.0)
        assert h.plans == [] and all(np.array_equal(q, HOME) for q in h.reference)
    finally:
        h.close()
