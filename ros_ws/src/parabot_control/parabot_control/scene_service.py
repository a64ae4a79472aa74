"""
The planning scene of a node that plans (trajectory_node): parameters, service, publication.

Parameters (declared on the node):
  scene_config            config/scene.yaml of the objects ('' = none at start); a bad file
                          ends the node at start-up naming the object and the field
  planning_time_budget_s  OMPL's time for one goal (solve + simplification), s
  collision_margin_m      padding of every distance while planning, m
Service:
  /parabot/apply_scene  parabot_interfaces/srv/ApplyScene: objects shaped after
                        moveit_msgs/CollisionObject (id, shape_msgs/SolidPrimitive, pose in
                        base_link, operation ADD / REMOVE / MOVE); all or nothing: a refused
                        object (unknown primitive type, a dimension <= 0, a NaN pose, an
                        unknown id) answers success=false naming it and the field, and the
                        scene stays as it was.
Topic:
  /parabot/scene  visualization_msgs/MarkerArray (transient local): the objects, republished
                  on every change (a DELETEALL marker first), for viewers and recorders.

The planning itself is parabot_model.motion_planning (this module converts and calls).
"""

import threading

from geometry_msgs.msg import PoseStamped
from parabot_interfaces.action import Move
from parabot_interfaces.msg import SceneObject as SceneObjectMsg
from parabot_interfaces.srv import ApplyScene
from parabot_model import motion_planning as mp
from parabot_model import planning_scene as ps
from parabot_model.collision import load_collision_model
from parabot_model.geometry import rpy_from_matrix
from parabot_model.trajectory import PlanResult
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from shape_msgs.msg import SolidPrimitive
from visualization_msgs.msg import Marker, MarkerArray

from .conversions import pose_stamped, pose_to_matrix, validate_pose_stamped
from .node_util import declare, StartupError

PRIMITIVES = {SolidPrimitive.BOX: 'box', SolidPrimitive.SPHERE: 'sphere',
              SolidPrimitive.CYLINDER: 'cylinder'}
OPERATIONS = {SceneObjectMsg.ADD: ps.OP_ADD, SceneObjectMsg.REMOVE: ps.OP_REMOVE,
              SceneObjectMsg.MOVE: ps.OP_MOVE}
MARKER_TYPES = {'box': Marker.CUBE, 'sphere': Marker.SPHERE, 'cylinder': Marker.CYLINDER}
SCENE_TOPIC = '/parabot/scene'
# Move.Result error codes of the planner's reasons (others: REJECTED)
ERROR_CODES = {mp.REASON_START_IN_COLLISION: Move.Result.START_IN_COLLISION,
               mp.REASON_GOAL_IN_COLLISION: Move.Result.GOAL_IN_COLLISION,
               mp.REASON_PLANNING_FAILED: Move.Result.PLANNING_FAILED}
SERVICE = '/parabot/apply_scene'


def _pose_fields(msg, where):
    """Return (xyz, rpy) of a geometry_msgs/Pose, or raise SceneError naming the field."""
    stamped = PoseStamped()
    stamped.header.frame_id = 'base_link'
    stamped.pose = msg
    reason = validate_pose_stamped(stamped, where)
    if reason:
        raise ps.SceneError(reason)
    T = pose_to_matrix(msg)
    return tuple(T[:3, 3].tolist()), rpy_from_matrix(T[:3, :3])


def operations_from_msg(objects):
    """Return the planning_scene.Operation list of ApplyScene objects (SceneError: refused)."""
    out = []
    for k, o in enumerate(objects):
        where = f'objects[{k}] {o.id!r}'
        if o.operation not in OPERATIONS:
            raise ps.SceneError(f'{where}: operation: {o.operation} is none of ADD (0), '
                                f'REMOVE (1), MOVE (2)')
        op = OPERATIONS[o.operation]
        if op == ps.OP_REMOVE:
            out.append(ps.Operation(op, o.id))
            continue
        xyz, rpy = _pose_fields(o.pose, where)
        if op == ps.OP_MOVE:
            out.append(ps.Operation(op, o.id, xyz=xyz, rpy=rpy))
            continue
        kind = PRIMITIVES.get(o.primitive.type)
        if kind is None:
            raise ps.SceneError(f'{where}: primitive.type: unknown primitive type '
                                f'{o.primitive.type} (expected BOX (1), SPHERE (2) or '
                                f'CYLINDER (3))')
        dims = list(o.primitive.dimensions)
        if kind == 'cylinder' and len(dims) == 2:
            dims = [dims[SolidPrimitive.CYLINDER_RADIUS], dims[SolidPrimitive.CYLINDER_HEIGHT]]
        out.append(ps.Operation(op, o.id, ps.make_object(o.id, kind, dims, xyz, rpy,
                                                         f'objects[{k}]')))
    return out


def scene_markers(scene, stamp) -> MarkerArray:
    """Return the MarkerArray of a scene: DELETEALL, then one marker per object."""
    msg = MarkerArray()
    clear = Marker()
    clear.action = Marker.DELETEALL
    msg.markers.append(clear)
    for k, o in enumerate(scene.objects):
        m = Marker()
        m.header.frame_id = 'base_link'
        m.header.stamp = stamp
        m.ns = 'planning_scene'
        m.id = k
        m.text = o.name
        m.type = MARKER_TYPES[o.kind]
        m.action = Marker.ADD
        m.pose = pose_stamped(o.T).pose
        if o.kind == 'box':
            m.scale.x, m.scale.y, m.scale.z = o.dimensions
        elif o.kind == 'sphere':
            m.scale.x = m.scale.y = m.scale.z = 2.0 * o.dimensions[0]
        else:
            m.scale.x = m.scale.y = 2.0 * o.dimensions[0]
            m.scale.z = o.dimensions[1]
        m.color.r, m.color.g, m.color.b, m.color.a = 0.55, 0.6, 0.65, 0.7
        msg.markers.append(m)
    return msg


class SceneService:
    """The scene of a node, its service and its publication, and the planner using it."""

    def __init__(self, node, robot):
        self.node = node
        path = declare(node, 'scene_config', '',
                       "Planning scene YAML (objects in base_link); '' = none at start "
                       '(the service can add objects)', read_only=True)
        self.time_budget_s = declare(node, 'planning_time_budget_s', mp.DEFAULT_TIME_BUDGET_S,
                                     'Time for one collision-free planning (OMPL solve and '
                                     'simplification), s', low=1e-3, high=60.0)
        margin = declare(node, 'collision_margin_m', mp.DEFAULT_MARGIN_M,
                         'Padding of every distance while planning, m', read_only=True,
                         low=0.0, high=0.5)
        try:
            self.scene = ps.load_scene(path) if path else None
            self.model = load_collision_model(robot)
        except ps.ConfigError as exc:
            raise StartupError(f'{node.get_name()}: scene_config: {exc}') from None
        self.planner = mp.MotionPlanner(robot, self.model, self.scene, margin_m=margin,
                                        check_margin_m=0.5 * margin)
        self._lock = threading.Lock()
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._pub = node.create_publisher(MarkerArray, SCENE_TOPIC, latched)
        self._srv = node.create_service(ApplyScene, SERVICE, self._on_apply)
        self.publish()

    @property
    def loaded(self) -> bool:
        """Return True once there is a scene (from scene_config or from the service)."""
        return self.scene is not None

    def publish(self):
        scene = self.scene or ps.PlanningScene()
        self._pub.publish(scene_markers(scene, self.node.get_clock().now().to_msg()))

    def _on_apply(self, request, response):
        with self._lock:
            try:
                ops = operations_from_msg(request.objects)
                scene = (self.scene or ps.PlanningScene()).apply(ops)
            except ps.SceneError as exc:
                response.success = False
                response.message = f'refused, scene unchanged: {exc}'
                return response
            self.scene = scene
            self.planner.set_scene(scene)
        self.publish()
        response.success = True
        response.message = (f'{len(ops)} operation(s) applied; scene: '
                            f'{", ".join(scene.ids) or "empty"}')
        return response

    def avoid(self, value: int) -> bool:
        """Whether a goal's avoid_collisions asks for collision-free planning."""
        if value == Move.Goal.COLLISIONS_AVOID:
            return True
        if value == Move.Goal.COLLISIONS_IGNORE:
            return False
        return self.loaded

    def plan(self, state, q_goal, speed_scale, plan_direct) -> PlanResult:
        """
        Return a collision-free plan as a trajectory.PlanResult.

        The goal's own profile (plan_direct(): the plan without the scene) when it is clear of
        the scene and of self-collisions, checked through its 1 kHz samples; else, from a
        state at rest, OMPL and the time-optimal timing (motion_planning.MotionPlanner.plan).
        """
        planner = self.planner
        for q, which in ((state.q, 'start'), (q_goal, 'goal')):
            reason, message, _ = planner.check_state(q, which)
            if reason in ERROR_CODES:
                return PlanResult(False, reason, message)
        direct = plan_direct()
        if not direct.success:
            return direct
        check = self.model.check_plan(direct.plan, planner.scene, planner.check_margin_m)
        if check.ok:
            return direct
        if not state.is_at_rest():
            return PlanResult(False, mp.REASON_PLANNING_FAILED,
                              f'avoid_collisions: the direct move collides ({check.message}) '
                              f'and the arm is moving; a planned detour starts at rest')
        res = planner.plan(state.q, q_goal, self.time_budget_s, speed_scale)
        if not res.success:
            return PlanResult(False, res.reason, res.message)
        return PlanResult(True, '', f'collision-free detour: {res.message}, clearance '
                                    f'{res.clearance_m:.3f} m', res.plan)
