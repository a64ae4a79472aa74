"""
Cartesian goals and /parabot/compute_cartesian_path of trajectory_node, with the real rclpy.

The node runs in-process on a multi-threaded executor (as in production), a client node on
its own thread sends requests and goals and records /parabot/reference. Expected values come
from the programmed lines (point-to-segment distance of the fk of what is streamed or
answered), the request itself (fields named in the errors), and the running move's own goal
(it must still succeed after a bad Cartesian goal). No timing asserts.
"""

import math
import threading
import time

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose
import numpy as np
from parabot_control.client_util import ExecutorThread, joint_goal
from parabot_control.conversions import matrix_to_pose, pose_stamped
from parabot_control.trajectory_node import TrajectoryNode
from parabot_interfaces.action import Move
from parabot_interfaces.msg import CartesianWaypoint
from parabot_interfaces.srv import ComputeCartesianPath
from parabot_model import load_robot
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from trajectory_msgs.msg import JointTrajectory

ROBOT = load_robot()
HOME = np.array(ROBOT.home)
MOTORS = list(ROBOT.motor_joints)
SRV = ComputeCartesianPath.Response
P_HOME = ROBOT.fk(HOME)[:3, 3]


def wait_for(predicate, timeout_s):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


def segment_distance(p, a, b):
    d = b - a
    u = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * d), axis=1)


class Harness:
    """trajectory_node and a client (service, action, /parabot/reference recorder)."""

    def __init__(self, context):
        self.node = TrajectoryNode(context=context, parameter_overrides=[
            Parameter('rate_hz', value=250.0)])
        self.client = rclpy.create_node('cartesian_test_client', context=context)
        self.lock = threading.Lock()
        self.reference = []
        self.client.create_subscription(JointTrajectory, '/parabot/reference', self._on_ref,
                                        QoSProfile(depth=100))
        self.action = ActionClient(self.client, Move, '/parabot/move')
        self.service = self.client.create_client(ComputeCartesianPath,
                                                 '/parabot/compute_cartesian_path')
        node_executor = MultiThreadedExecutor(num_threads=self.node.executor_threads,
                                              context=context)
        node_executor.add_node(self.node)
        self.node_spinner = ExecutorThread(node_executor)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.client)
        self.spinner = ExecutorThread(self.executor)
        assert self.action.wait_for_server(timeout_sec=10.0)
        assert self.service.wait_for_service(timeout_sec=10.0)

    def _on_ref(self, msg):
        with self.lock:
            self.reference.append(np.array(msg.points[0].positions))

    def references(self):
        with self.lock:
            return np.array(self.reference)

    def compute(self, request):
        fut = self.spinner.call(lambda: self.service.call_async(request))
        assert wait_for(fut.done, 20.0), 'no answer'
        return fut.result()

    def send(self, goal):
        fut = self.spinner.call(lambda: self.action.send_goal_async(goal))
        assert wait_for(fut.done, 10.0), 'goal not answered'
        assert fut.result().accepted
        return fut.result()

    def result(self, handle, timeout_s=30.0):
        fut = self.spinner.call(handle.get_result_async)
        assert wait_for(fut.done, timeout_s), 'no result'
        return fut.result().result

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


def request(points, **fields):
    req = ComputeCartesianPath.Request(position_only=True, **fields)
    req.header.frame_id = 'base_link'
    for p in points:
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = map(float, p)
        req.waypoints.append(pose)
    return req


def solution_arrays(sol):
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec
                  for p in sol.points])
    q = np.array([p.positions for p in sol.points])
    return t, q, np.array([p.velocities for p in sol.points]), np.array(
        [p.effort for p in sol.points])


def test_compute_cartesian_path_follows_the_lines(harness):
    a = P_HOME + [0.0, 0.15, 0.0]
    b = a + [0.0, 0.0, -0.15]
    res = harness.compute(request([a, b], blend_radius=0.0, max_velocity_scaling_factor=0.5))
    assert res.error_code == SRV.SUCCESS, res.message
    assert res.fraction == 1.0
    assert list(res.solution.joint_names) == MOTORS
    t, q, qd, effort = solution_arrays(res.solution)
    assert t[0] == 0.0 and np.all(np.diff(t) > 0.0)
    assert np.all(np.isfinite(effort)) and effort.shape == q.shape
    np.testing.assert_allclose(q[0], HOME, atol=1e-12)
    assert np.all(qd[-1] == 0.0)
    p = ROBOT.fk(q)[:, :3, 3]
    dev = np.minimum(segment_distance(p, P_HOME, a), segment_distance(p, a, b))
    assert dev.max() <= 1e-4
    np.testing.assert_allclose(p[-1], b, atol=1e-9)
    # the corner is not blended: the tool stops there
    i = int(np.argmin(np.linalg.norm(p - a, axis=1)))
    assert np.linalg.norm(p[i] - a) < 1e-3


def test_compute_cartesian_path_refusals_name_the_field(harness):
    cases = [
        (request([]), SRV.INVALID_REQUEST, 'waypoints: empty'),
        (request([[math.nan, 0.0, 0.3]]), SRV.INVALID_REQUEST, 'waypoints[0].pose.position.x'),
        (request([P_HOME]), SRV.INVALID_REQUEST, 'waypoints[0].position: zero-length'),
        (request([P_HOME + [0, 0.1, 0]], max_velocity_scaling_factor=2.0),
         SRV.INVALID_REQUEST, 'max_velocity_scaling_factor'),
        (request([P_HOME + [0, 0.1, 0]], blend_radius=-0.1), SRV.INVALID_REQUEST,
         'blend_radius'),
    ]
    framed = request([P_HOME + [0, 0.1, 0]])
    framed.header.frame_id = 'map'
    cases.append((framed, SRV.FRAME_TRANSFORM_FAILURE, 'header.frame_id'))
    unit = request([P_HOME + [0, 0.1, 0]])
    unit.position_only = False          # an all-zero quaternion is not a rotation
    unit.waypoints[0].orientation.w = 0.0
    cases.append((unit, SRV.INVALID_REQUEST, 'waypoints[0].pose.orientation'))
    for req, code, field in cases:
        res = harness.compute(req)
        assert res.error_code == code and field in res.message, res.message
        assert res.fraction == 0.0 and not res.solution.points


def test_compute_cartesian_path_through_the_axis_answers_the_achieved_part(harness):
    # a line through the base axis (its xy shrinks from p0 to -0.6 p0)
    start = ROBOT.ik(np.array([0.3, 0.08, 0.5]), position_only=True).q
    p0 = ROBOT.fk(start)[:3, 3]
    goal = np.array([-0.6 * p0[0], -0.6 * p0[1], p0[2]])
    req = request([goal])
    req.start_state.name = MOTORS
    req.start_state.position = start.tolist()
    res = harness.compute(req)
    assert res.error_code == SRV.SINGULAR, res.message
    # the axis is crossed at 1 / 1.6 of the line (xy shrinks from p0 to -0.6 p0)
    assert res.fraction == pytest.approx(1.0 / 1.6, abs=0.01)
    assert 'rho = 0' in res.message and 'at s = ' in res.message
    t, q, qd, effort = solution_arrays(res.solution)
    p = ROBOT.fk(q)[:, :3, 3]
    assert segment_distance(p, p0, goal).max() <= 1e-4
    # the achieved part ends before the crossing, 2 cm from the axis (no speed exists at it)
    assert len(p) > 10
    assert np.linalg.norm(p[-1] - p0) < res.fraction * np.linalg.norm(goal - p0)
    assert np.hypot(p[-1, 0], p[-1, 1]) == pytest.approx(0.02, abs=0.005)


def lin_goal(target, path_type=Move.Goal.PATH_LIN, **fields):
    T = np.eye(4)
    T[:3, 3] = target
    goal = Move.Goal(target_type=Move.Goal.TARGET_POSE, position_only=True,
                     path_type=path_type, **fields)
    goal.pose_target = pose_stamped(T)
    return goal


def test_lin_goal_streams_the_line(harness):
    target = P_HOME + [0.0, 0.12, -0.12]
    n0 = len(harness.references())
    res = harness.result(harness.send(lin_goal(target, speed_scale=0.5)))
    assert res.success and res.error_code == Move.Result.SUCCESS, res.message
    q = harness.references()[n0:]
    p = ROBOT.fk(q)[:, :3, 3]
    assert segment_distance(p, P_HOME, target).max() <= 1e-4
    np.testing.assert_allclose(ROBOT.fk(np.array(res.final_state.position))[:3, 3], target,
                               atol=1e-9)


def test_blended_sequence_goal(harness):
    a = P_HOME + [0.0, 0.12, 0.0]
    b = a + [0.0, 0.0, -0.12]
    goal = Move.Goal(target_type=Move.Goal.TARGET_SEQUENCE, position_only=True,
                     waypoints_frame_id='base_link', speed_scale=0.5)
    for p, r in ((a, 0.03), (b, 0.0)):
        T = np.eye(4)
        T[:3, 3] = p
        goal.waypoints.append(CartesianWaypoint(pose=matrix_to_pose(T), blend_radius=r,
                                                path_type=CartesianWaypoint.PATH_LIN))
    n0 = len(harness.references())
    res = harness.result(harness.send(goal))
    assert res.success, res.message
    p = ROBOT.fk(harness.references()[n0:])[:, :3, 3]
    outside = np.linalg.norm(p - a, axis=1) > 0.03
    dev = np.minimum(segment_distance(p, P_HOME, a), segment_distance(p, a, b))
    assert dev[outside].max() <= 1e-4           # on the lines outside the blend sphere
    assert np.linalg.norm(p - a, axis=1).min() > 1e-3   # the corner itself is cut


def test_bad_cartesian_goals_are_rejected_and_the_running_move_goes_on(harness):
    running = harness.send(joint_goal(HOME + [0.8, 0.2, -0.2, 1.5], 'quintic', 0.3))
    assert wait_for(lambda: np.abs(harness.references()[-1] - HOME).max() > 1e-3, 5.0)
    nan_circ = lin_goal(P_HOME + [0, 0.1, 0], Move.Goal.PATH_CIRC,
                        circ_point=Point(x=math.nan))
    target = P_HOME + [0, 0.1, 0]     # a VIA point on the goal: no circle, wherever the start
    collinear = lin_goal(target, Move.Goal.PATH_CIRC,
                         circ_point=Point(x=target[0], y=target[1], z=target[2]))
    framed = lin_goal(P_HOME + [0, 0.1, 0])
    framed.pose_target.header.frame_id = 'tool0'
    bad_type = lin_goal(P_HOME + [0, 0.1, 0], 7)
    empty = Move.Goal(target_type=Move.Goal.TARGET_SEQUENCE, waypoints_frame_id='base_link')
    for goal, field in ((nan_circ, 'circ_point'), (collinear, 'collinear'),
                        (framed, 'pose_target.header.frame_id'), (bad_type, 'path_type'),
                        (empty, 'waypoints: empty'),
                        (lin_goal(P_HOME + [0, 0.1, 0], duration=Duration(sec=2)),
                         'duration')):
        res = harness.result(harness.send(goal))
        assert res.error_code == Move.Result.REJECTED and field in res.message, res.message
    res = harness.result(running)
    assert res.success, res.message
