"""
trajectory_node with a planning scene, with the real rclpy: service, publication, moves.

The node runs in-process with scene_config = config/scene.yaml (a table and a fixture between
pick and place). Checked: the latched /parabot/scene markers name the objects; refused
ApplyScene requests (unknown primitive type, negative dimension, NaN pose) answer
success=false naming the field and change nothing; a move from above the pick to above the
place (whose straight joint move hits the fixture) succeeds and the streamed reference stays
clear of the scene (distances of the streamed samples); goals in collision end with
GOAL_IN_COLLISION naming the pair.
"""

from pathlib import Path
import threading
import time

import numpy as np
from parabot_control.client_util import ExecutorThread, joint_goal
from parabot_control.trajectory_node import TrajectoryNode
from parabot_interfaces.action import Move
from parabot_interfaces.msg import SceneObject
from parabot_interfaces.srv import ApplyScene
from parabot_model import collision as co, load_robot, planning_scene as ps
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from shape_msgs.msg import SolidPrimitive
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

REPO = Path(__file__).resolve().parents[1]
SCENE = REPO / 'config' / 'scene.yaml'
ROBOT = load_robot()


def _done(future, timeout_s):
    event = threading.Event()
    future.add_done_callback(lambda _: event.set())
    return event.wait(timeout_s) or future.done()


class Harness:

    def __init__(self, context):
        self.node = TrajectoryNode(context=context, parameter_overrides=[
            Parameter('rate_hz', value=100.0), Parameter('scene_config', value=str(SCENE))])
        self.client = rclpy.create_node('scene_test_client', context=context)
        self.scenes = []
        self.reference = []
        self.got_scene = threading.Event()
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.client.create_subscription(MarkerArray, '/parabot/scene', self._on_scene, latched)
        self.client.create_subscription(
            JointTrajectory, '/parabot/reference',
            lambda m: self.reference.append(np.array(m.points[0].positions)), 100)
        self.apply = self.client.create_client(ApplyScene, '/parabot/apply_scene')
        self.action = ActionClient(self.client, Move, '/parabot/move')
        ex = MultiThreadedExecutor(num_threads=self.node.executor_threads, context=context)
        ex.add_node(self.node)
        self.node_spinner = ExecutorThread(ex)
        cex = SingleThreadedExecutor(context=context)
        cex.add_node(self.client)
        self.spinner = ExecutorThread(cex)
        assert self.action.wait_for_server(timeout_sec=10.0)
        assert self.apply.wait_for_service(timeout_sec=10.0)

    def _on_scene(self, msg):
        self.scenes.append([m.text for m in msg.markers if m.action == m.ADD])
        self.got_scene.set()

    def wait_scenes(self, count, timeout_s):
        """Wait until `count` scene messages arrived (each one sets got_scene)."""
        deadline = time.monotonic() + timeout_s
        while len(self.scenes) < count:
            self.got_scene.clear()
            if len(self.scenes) >= count:
                break
            if not self.got_scene.wait(max(0.0, deadline - time.monotonic())):
                return len(self.scenes) >= count
        return True

    def call_apply(self, objects):
        req = ApplyScene.Request()
        req.objects = objects
        fut = self.spinner.call(lambda: self.apply.call_async(req))
        assert _done(fut, 10.0), 'apply_scene not answered'
        return fut.result()

    def move(self, q, timeout_s=30.0):
        fut = self.spinner.call(lambda: self.action.send_goal_async(joint_goal(q)))
        assert _done(fut, 10.0)
        handle = fut.result()
        res = self.spinner.call(handle.get_result_async)
        assert _done(res, timeout_s), 'no result'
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


def _object(oid, op, kind=SolidPrimitive.SPHERE, dims=(0.05,), xyz=(0.0, 0.5, 0.5)):
    o = SceneObject()
    o.id = oid
    o.operation = op
    o.primitive.type = kind
    o.primitive.dimensions = [float(d) for d in dims]
    o.pose.position.x, o.pose.position.y, o.pose.position.z = (float(v) for v in xyz)
    o.pose.orientation.w = 1.0
    return o


def test_scene_published_and_refusals_change_nothing(harness):
    assert harness.wait_scenes(1, 10.0)
    assert harness.scenes[-1] == list(ps.load_scene(SCENE).ids)
    cone = _object('cone', SceneObject.ADD, kind=SolidPrimitive.CONE, dims=(0.1, 0.05))
    negative = _object('ball', SceneObject.ADD, dims=(-0.05,))
    nan_pose = _object('ball', SceneObject.ADD, xyz=(float('nan'), 0.0, 0.3))
    ok = _object('ball', SceneObject.ADD)
    for bad, field in ((cone, 'primitive.type'), (negative, 'radius'),
                       (nan_pose, 'position.x')):
        n = len(harness.scenes)
        res = harness.call_apply([ok, bad])        # the good one is not applied either
        assert not res.success and field in res.message and 'unchanged' in res.message
        assert harness.node.scene_service.scene.ids == ps.load_scene(SCENE).ids
        assert len(harness.scenes) == n             # nothing republished
    n = len(harness.scenes)
    res = harness.call_apply([ok])
    assert res.success
    assert harness.wait_scenes(n + 1, 10.0)
    assert harness.scenes[-1][-1] == 'ball'
    res = harness.call_apply([_object('ball', SceneObject.REMOVE), _object('nothing',
                                                                           SceneObject.REMOVE)])
    assert not res.success and 'nothing' in res.message
    assert 'ball' in harness.node.scene_service.scene.ids


def test_move_around_the_fixture_and_goals_in_collision(harness):
    model = co.load_collision_model(ROBOT)
    scene = ps.load_scene(SCENE)
    above_pick = ROBOT.ik(np.array([0.35, -0.30, 0.30]), position_only=True).q
    above_place = ROBOT.ik(np.array([0.35, 0.30, 0.30]), position_only=True).q
    assert not model.check_joint_path(np.stack([above_pick, above_place]), scene).ok
    res = harness.move(above_pick)
    assert res.error_code == Move.Result.SUCCESS, res.message
    n = len(harness.reference)
    res = harness.move(above_place)
    assert res.error_code == Move.Result.SUCCESS, res.message
    streamed = np.array(harness.reference[n:])
    assert streamed.shape[0] > 50
    assert np.abs(streamed[-1] - above_place).max() < 1e-6
    # measured on what was streamed: never closer to the scene than 0
    assert model.distances(streamed, scene).distance_m.min() > 0.0
    # a goal inside the fixture, and one in self-collision (coupler against the upper arm)
    inside = ROBOT.ik(np.array(scene.get('fixture').xyz) + [0.0, 0.0, 0.1],
                      position_only=True).q
    res = harness.move(inside)
    assert res.error_code == Move.Result.GOAL_IN_COLLISION and 'fixture' in res.message
    res = harness.move(np.array([0.0, -2.0, -2.36, 0.0]))
    assert res.error_code == Move.Result.GOAL_IN_COLLISION
    assert 'coupler_tube' in res.message and 'upper_arm_tube' in res.message
