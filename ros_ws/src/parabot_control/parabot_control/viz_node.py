"""
viz_node: the arm in Foxglove, live or from a replayed bag (a Foxglove WebSocket server).

Topics (subscribed):
  /joint_states                 sensor_msgs/JointState (the sim, the real arm or player_node)
  /parabot/planned_trajectory   trajectory_msgs/JointTrajectory (trajectory_node's plans)
  /parabot/reference            trajectory_msgs/JointTrajectory, one point (tracking error)
  /parabot/scene                visualization_msgs/MarkerArray, transient local: the planning
                                scene's objects (trajectory_node, scene_service.py)
Foxglove channels (served on ws://host:port, subprotocol foxglove.websocket.v1):
  /parabot/viz/tf               foxglove.FrameTransforms: base_link, link1..link6, tool0 and the
                                cut joint7 on both of its bodies (joint7_link6, joint7_link3),
                                from the closed-loop model (parabot_model.scene)
  /parabot/viz/scene            foxglove.SceneUpdate: the design's tubes and motors, each
                                locked to its frame; the planned tool path; the tool's trail;
                                the planning scene's objects
  /parabot/viz/motor_torques    JSON: effort (N.m) of joint1, joint2, joint5, joint4 and the
                                peak torque of each, + and - (design.drives), as plot lines
  /parabot/viz/singularity      JSON: robot.singularity_measure (0 on a singularity)
  /parabot/viz/tracking_error   JSON: reference - measured motor angles (rad)
The frames are drawn at `rate_hz`, the plots sent at `plot_rate_hz`, from the latest
/joint_states (decimating a faster stream: the subscription is raw and only keeps the bytes; a
tick deserializes the one it draws). Each client has a bounded backlog (`message_backlog`:
foxglove-sdk drops the oldest data message of a client that does not read), so a slow or gone
client never slows the stream. Parameters: config/viz_node.yaml.
"""

from dataclasses import dataclass
import time

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from foxglove.messages import Color, CubePrimitive, CylinderPrimitive, Duration, \
    FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose, Quaternion, SceneEntity, \
    SceneUpdate, SpherePrimitive, Timestamp, Vector3
import numpy as np
from parabot_model.description import MOTOR_JOINTS
from parabot_model.scene import BASE_FRAME, Scene
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import motor_positions_from_trajectory, motor_vector_from_joint_state, \
    MotorReferenceReader, quaternion_from_matrix, time_to_ns
from .node_util import declare, load_node_robot, node_main, refuse, robot_config_parameter, \
    set_realtime_priority, spin_node

TF_TOPIC = '/parabot/viz/tf'
SCENE_TOPIC = '/parabot/viz/scene'
TORQUE_TOPIC = '/parabot/viz/motor_torques'
SINGULARITY_TOPIC = '/parabot/viz/singularity'
TRACKING_TOPIC = '/parabot/viz/tracking_error'
COLORS = {'cylinder': (0.75, 0.77, 0.80, 1.0), 'box': (0.20, 0.22, 0.25, 1.0),
          'trail': (0.95, 0.45, 0.10, 1.0), 'plan': (0.15, 0.55, 0.95, 1.0),
          'obstacle': (0.55, 0.60, 0.65, 0.6)}
LINE_THICKNESS_PX = 3.0


def _number_schema(keys):
    return {'type': 'object', 'properties': {k: {'type': 'number'} for k in keys}}


@dataclass(frozen=True)
class VizParams:
    robot_config: str
    host: str
    port: int
    rate_hz: float
    plot_rate_hz: float
    scene_rate_hz: float
    trail_length: int
    message_backlog: int
    realtime_priority: int


def foxglove_pose(T) -> Pose:
    """Return the foxglove Pose of a 4x4 matrix (conversions.quaternion_from_matrix)."""
    x, y, z, w = quaternion_from_matrix(T)
    px, py, pz = np.asarray(T, dtype=float)[:3, 3].tolist()
    return Pose(position=Vector3(x=px, y=py, z=pz), orientation=Quaternion(x=x, y=y, z=z, w=w))


def foxglove_stamp(ns: int) -> Timestamp:
    return Timestamp(sec=int(ns // 1_000_000_000), nsec=int(ns % 1_000_000_000))


def _color(kind):
    r, g, b, a = COLORS[kind]
    return Color(r=r, g=g, b=b, a=a)


class VizNode(Node):

    def __init__(self, **kwargs):
        super().__init__('viz_node', **kwargs)
        self.params = p = VizParams(
            robot_config=robot_config_parameter(self),
            host=declare(self, 'host', '127.0.0.1',
                         'Address the Foxglove WebSocket server binds (127.0.0.1: this machine '
                         'only; 0.0.0.0 exposes the view, unauthenticated, to the network)',
                         read_only=True),
            port=declare(self, 'port', 8765, 'TCP port of the Foxglove WebSocket server '
                         '(0 = any free port, logged)', read_only=True, low=0, high=65535),
            rate_hz=declare(self, 'rate_hz', 60.0, 'View rate (Hz): the frames of the bodies '
                            'from the latest /joint_states', read_only=True,
                            low=50.0, high=1000.0),
            plot_rate_hz=declare(self, 'plot_rate_hz', 50.0, 'Rate (Hz) of the plot channels '
                                 '(torques, margin, tracking error), from the latest drawn '
                                 'state', read_only=True, low=1.0, high=1000.0),
            scene_rate_hz=declare(self, 'scene_rate_hz', 10.0, 'Rate (Hz) of the scene '
                                  '(geometry, planned path, trail)', read_only=True,
                                  low=0.5, high=100.0),
            trail_length=declare(self, 'trail_length', 600, 'Tool positions kept in the '
                                 'trail (one per view tick)', read_only=True, low=2, high=100000),
            message_backlog=declare(self, 'message_backlog', 256, 'Messages buffered per '
                                    'client; the oldest is dropped for a client that does not '
                                    'read', read_only=True, low=1, high=100000),
            realtime_priority=declare(
                self, 'realtime_priority', 0,
                'SCHED_FIFO priority (1..99) of the spinning thread and of the server threads '
                '(started after it); 0 = normal scheduling. Refused (no CAP_SYS_NICE / rtprio '
                'limit): a warning, normal scheduling', read_only=True, low=0, high=99))
        self.robot = load_node_robot('viz_node', p.robot_config)
        self.scene = Scene(self.robot)
        self.peak_torque_nm = self.robot.inertial_model.drive_vector('peak_torque_nm')
        set_realtime_priority(self, p.realtime_priority)
        try:
            self.server = foxglove.start_server(name='parabot', host=p.host, port=p.port,
                                                message_backlog_size=p.message_backlog)
        except RuntimeError as exc:    # FoxgloveError: Failed to bind port: <why>
            if 'in use' in str(exc):
                refuse('viz_node', 'port', p.port, f'a free TCP port on {p.host} ({exc})')
            refuse('viz_node', 'host', p.host, f'an address of this machine ({exc})')
        self.port = self.server.port
        self.tf_channel = FrameTransformsChannel(TF_TOPIC)
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC)
        torque_keys = [f'{j}_{k}' for k in ('nm', 'limit_nm', 'limit_low_nm')
                       for j in MOTOR_JOINTS]
        self.torque_channel = foxglove.Channel(TORQUE_TOPIC, schema=_number_schema(torque_keys))
        self.singularity_channel = foxglove.Channel(
            SINGULARITY_TOPIC, schema=_number_schema(['measure']))
        self.tracking_channel = foxglove.Channel(
            TRACKING_TOPIC, schema=_number_schema([f'{j}_rad' for j in MOTOR_JOINTS]))
        self.reference_reader = MotorReferenceReader('reference')
        self.latest = None                 # the latest JointState (CDR bytes), for the next tick
        self.drawn = None                  # the last one drawn
        self.plot_state = None             # (q, JointState, stamp ns) drawn, not yet plotted
        self.q_ref = None
        self.plan_points = []              # foxglove Point3 of the planned tool path
        self.trail = np.zeros((p.trail_length, 3))
        self.trail_count = 0
        self._last_warning = 0.0
        self.create_subscription(JointState, '/joint_states', self._on_joint_states, 10,
                                 raw=True)
        self.create_subscription(JointTrajectory, '/parabot/planned_trajectory',
                                 self._on_planned_trajectory, 10)
        self.create_subscription(JointTrajectory, '/parabot/reference', self._on_reference, 10)
        self.obstacles = []                # markers of /parabot/scene
        self.create_subscription(MarkerArray, '/parabot/scene', self._on_planning_scene,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.create_timer(1.0 / p.rate_hz, self._on_tick)
        self.create_timer(1.0 / p.plot_rate_hz, self._on_plot_tick)
        self.create_timer(1.0 / p.scene_rate_hz, self._on_scene_tick)
        self.get_logger().info(f'Foxglove WebSocket server on ws://{p.host}:{self.port} '
                               f'(view {p.rate_hz:g} Hz)')

    def destroy_node(self):
        """Stop the WebSocket server (its clients are disconnected), then the node."""
        self.server.stop()
        return super().destroy_node()

    # ------------------------------------------------------------------ subscriptions
    def _on_joint_states(self, msg):
        self.latest = msg

    def _on_planned_trajectory(self, msg):
        Q, reason = motor_positions_from_trajectory(msg, 'planned_trajectory')
        if reason:
            self._warn(reason)
            return
        P = self.robot.fk(Q)[:, :3, 3] if len(Q) else np.zeros((0, 3))
        self.plan_points = [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in P]
        self._on_scene_tick()

    def _on_planning_scene(self, msg):
        self.obstacles = [m for m in msg.markers if m.action == Marker.ADD]
        self._on_scene_tick()

    def _on_reference(self, msg):
        q, _, _, reason = self.reference_reader.read(msg)
        if reason:
            self._warn(reason)
            return
        self.q_ref = q

    def _warn(self, reason):
        now = time.monotonic()
        if now - self._last_warning > 5.0:
            self._last_warning = now
            self.get_logger().warning(f'ignored: {reason}')

    # ------------------------------------------------------------------ view
    def _on_tick(self):
        msg = self.latest
        if msg is None or msg is self.drawn:
            return
        self.drawn = msg
        msg = deserialize_message(msg, JointState)
        q, reason = motor_vector_from_joint_state(msg)
        if reason:
            self._warn(reason)
            return
        stamp_ns = time_to_ns(msg.header.stamp) or time.time_ns()
        stamp = foxglove_stamp(stamp_ns)
        if self.tf_channel.has_sinks():
            self.tf_channel.log(FrameTransforms(transforms=[
                self._frame_transform(parent, child, T, stamp)
                for parent, child, T in self.scene.transforms(q)]), log_time=stamp_ns)
        tool = self.robot.fk(q)[:3, 3]
        self.trail[self.trail_count % len(self.trail)] = tool
        self.trail_count += 1
        self.plot_state = (q, msg, stamp_ns)

    def _on_plot_tick(self):
        state, self.plot_state = self.plot_state, None
        if state is None:
            return
        q, msg, stamp_ns = state
        if self.torque_channel.has_sinks() and len(msg.effort) == len(msg.name):
            effort = dict(zip(msg.name, msg.effort))
            data = {f'{j}_nm': float(effort.get(j, float('nan'))) for j in MOTOR_JOINTS}
            for j, v in zip(MOTOR_JOINTS, self.peak_torque_nm):
                data[f'{j}_limit_nm'] = float(v)
                data[f'{j}_limit_low_nm'] = -float(v)
            self.torque_channel.log(data, log_time=stamp_ns)
        if self.singularity_channel.has_sinks():
            self.singularity_channel.log(
                {'measure': float(self.robot.singularity_measure(q))}, log_time=stamp_ns)
        if self.q_ref is not None and self.tracking_channel.has_sinks():
            self.tracking_channel.log({f'{j}_rad': float(e) for j, e in
                                       zip(MOTOR_JOINTS, self.q_ref - q)}, log_time=stamp_ns)

    @staticmethod
    def _frame_transform(parent, child, T, stamp):
        x, y, z, w = quaternion_from_matrix(T)
        px, py, pz = T[:3, 3].tolist()
        return FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                              translation=Vector3(x=px, y=py, z=pz),
                              rotation=Quaternion(x=x, y=y, z=z, w=w))

    def _on_scene_tick(self):
        if not self.scene_channel.has_sinks():
            return
        stamp = foxglove_stamp(time.time_ns())
        entities = []
        for prim in self.scene.primitives:
            size = Vector3(x=prim.size_m[0], y=prim.size_m[1], z=prim.size_m[2])
            shape = {'pose': foxglove_pose(prim.T_frame_primitive), 'size': size,
                     'color': _color(prim.kind)}
            if prim.kind == 'cylinder':
                kw = {'cylinders': [CylinderPrimitive(bottom_scale=1.0, top_scale=1.0,
                                                      **shape)]}
            else:
                kw = {'cubes': [CubePrimitive(**shape)]}
            entities.append(SceneEntity(timestamp=stamp, frame_id=prim.frame, id=prim.name,
                                        frame_locked=True, lifetime=Duration(sec=0, nsec=0),
                                        **kw))
        n = min(self.trail_count, len(self.trail))
        order = (np.arange(self.trail_count - n, self.trail_count)) % len(self.trail)
        trail = [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in self.trail[order]]
        for name, points, kind in (('tool_trail', trail, 'trail'),
                                   ('planned_path', self.plan_points, 'plan')):
            line = LinePrimitive(pose=foxglove_pose(np.eye(4)), thickness=LINE_THICKNESS_PX,
                                 scale_invariant=True, points=points, color=_color(kind))
            entities.append(SceneEntity(timestamp=stamp, frame_id=BASE_FRAME, id=name,
                                        lines=[line]))
        for m in self.obstacles:
            p, o = m.pose.position, m.pose.orientation
            shape = {'pose': Pose(position=Vector3(x=p.x, y=p.y, z=p.z),
                                  orientation=Quaternion(x=o.x, y=o.y, z=o.z, w=o.w)),
                     'size': Vector3(x=m.scale.x, y=m.scale.y, z=m.scale.z),
                     'color': _color('obstacle')}
            kw = {Marker.CUBE: {'cubes': [CubePrimitive(**shape)]},
                  Marker.SPHERE: {'spheres': [SpherePrimitive(**shape)]}}.get(
                m.type, {'cylinders': [CylinderPrimitive(bottom_scale=1.0, top_scale=1.0,
                                                         **shape)]})
            entities.append(SceneEntity(timestamp=stamp, frame_id=BASE_FRAME,
                                        id=f'obstacle_{m.text}', **kw))
        self.scene_channel.log(SceneUpdate(entities=entities))


@node_main
def main(args=None):
    spin_node(VizNode, args)


if __name__ == '__main__':
    main()
