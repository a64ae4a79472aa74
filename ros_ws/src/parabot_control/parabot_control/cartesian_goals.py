"""
The Cartesian side of trajectory_node: LIN / CIRC / sequence Move goals, compute_cartesian_path.

An adapter: messages -> parabot_model.cartesian (geometry, joint path, timing) -> messages.
Served by trajectory_node because a Cartesian move starts from the reference timeline's
current, possibly moving state (a LIN preempts a running move from there) and is installed on
that timeline like any Move goal, under the same limits; ik_node only solves single poses.

Service (default name, remappable):
  /parabot/compute_cartesian_path  parabot_interfaces/srv/ComputeCartesianPath
      shaped after MoveIt's GetCartesianPath: straight lines through the waypoints (with an
      optional blend radius at every corner), planned from start_state at rest (empty = the
      current reference position); answers the timed JointTrajectory (positions, velocities,
      accelerations, effort) and MoveIt's `fraction`; on a path failure the achieved part.
      Nothing moves.
Parameters (declared here, listed in config/trajectory_node.yaml): max_cartesian_speed_m_s,
max_cartesian_accel_m_s2 (tool point, at speed scale 1), cartesian_orientation_tolerance_rad,
cartesian_solution_rate_hz.
"""

from dataclasses import dataclass
import math

from geometry_msgs.msg import PoseStamped
import numpy as np
from parabot_interfaces.action import Move
from parabot_interfaces.msg import CartesianWaypoint
from parabot_interfaces.srv import ComputeCartesianPath
from parabot_model import cartesian as ca
from parabot_model import trajectory as tj
from rclpy.callback_groups import ReentrantCallbackGroup

from .conversions import BASE_FRAME, joint_trajectory_msg, motor_vector_from_joint_state, \
    pose_to_matrix, validate_pose_stamped
from .node_util import declare

SRV = ComputeCartesianPath.Response
ERROR_CODES = {ca.REASON_OK: SRV.SUCCESS, ca.REASON_OUT_OF_REACH: SRV.OUT_OF_REACH,
               ca.REASON_JOINT_LIMITS: SRV.JOINT_LIMITS,
               ca.REASON_PARALLELOGRAM: SRV.PARALLELOGRAM_LIMIT,
               ca.REASON_SINGULAR: SRV.SINGULAR,
               ca.REASON_ORIENTATION: SRV.ORIENTATION_UNREACHABLE,
               ca.REASON_INVALID_INPUT: SRV.INVALID_REQUEST, ca.REASON_TIMING: SRV.PLANNING_FAILED}
PATH_TYPES = {Move.Goal.PATH_LIN: ca.PATH_LIN, Move.Goal.PATH_CIRC: ca.PATH_CIRC}
CIRC_TYPES = {Move.Goal.CIRC_VIA: ca.CIRC_VIA, Move.Goal.CIRC_CENTER: ca.CIRC_CENTER}


@dataclass(frozen=True)
class CartesianParams:
    max_speed_m_s: float
    max_accel_m_s2: float
    orientation_tolerance_rad: float
    solution_rate_hz: float


def _point(p):
    return np.array([p.x, p.y, p.z], dtype=float)


def _waypoint(pose, field, position_only, path_type, circ_point=None, circ_type=0,
              blend_radius=0.0):
    """(ca.Waypoint, '') or (None, reason) from a Pose and how to get there."""
    stamped = PoseStamped(pose=pose)
    stamped.header.frame_id = BASE_FRAME
    reason = validate_pose_stamped(stamped, field, check_orientation=not position_only)
    if reason:
        return None, reason
    if path_type not in PATH_TYPES:
        return None, (f'{field}.path_type: {path_type} is not LIN ({Move.Goal.PATH_LIN}) or '
                      f'CIRC ({Move.Goal.PATH_CIRC})')
    if circ_type not in CIRC_TYPES:
        return None, (f'{field}.circ_point_type: {circ_type} is not VIA '
                      f'({Move.Goal.CIRC_VIA}) or CENTER ({Move.Goal.CIRC_CENTER})')
    T = pose_to_matrix(pose)
    return ca.Waypoint(T[:3, 3], None if position_only else T[:3, :3], PATH_TYPES[path_type],
                       None if circ_point is None else _point(circ_point), CIRC_TYPES[circ_type],
                       float(blend_radius)), ''


class CartesianGoals:
    """The Cartesian planner of one trajectory_node (see the module docstring)."""

    def __init__(self, node, robot, timeline) -> None:
        self._node = node
        self._robot = robot
        self._timeline = timeline
        self.params = CartesianParams(
            max_speed_m_s=declare(node, 'max_cartesian_speed_m_s', 0.5,
                                  'Tool-point speed limit of LIN / CIRC moves at speed scale 1, '
                                  'm/s (x speed_scale)', low=1e-3, high=10.0),
            max_accel_m_s2=declare(node, 'max_cartesian_accel_m_s2', 2.5,
                                   'Tool-point acceleration limit of LIN / CIRC moves at speed '
                                   'scale 1, m/s^2 (x speed_scale^2)', low=1e-3, high=100.0),
            orientation_tolerance_rad=declare(
                node, 'cartesian_orientation_tolerance_rad', 1e-5,
                'Largest distance (rad) of a waypoint orientation to the closest reachable one',
                low=0.0, high=math.pi),
            solution_rate_hz=declare(node, 'cartesian_solution_rate_hz', 100.0,
                                     'Point rate of compute_cartesian_path solutions, Hz',
                                     low=1.0, high=5000.0))
        self.limits = ca.CartesianLimits(self.params.max_speed_m_s, self.params.max_accel_m_s2)
        self.planner = ca.CartesianPlanner(robot)
        self._service = node.create_service(
            ComputeCartesianPath, '/parabot/compute_cartesian_path', self._handle_compute,
            callback_group=ReentrantCallbackGroup())

    # --- Move goals ---------------------------------------------------------------------------
    @staticmethod
    def handles(goal) -> bool:
        """Return True for a goal this module plans (LIN, CIRC or a sequence)."""
        return goal.target_type == Move.Goal.TARGET_SEQUENCE or \
            goal.path_type != Move.Goal.PATH_PTP

    def goal_waypoints(self, goal):
        """([ca.Waypoint], '') or (None, reason naming the field) for a Move goal."""
        position_only = goal.position_only
        if goal.target_type == Move.Goal.TARGET_SEQUENCE:
            frame = goal.waypoints_frame_id
            if frame != BASE_FRAME:
                return None, (f'waypoints_frame_id: {frame!r} is not {BASE_FRAME!r} (no TF '
                              f'lookup here: express the waypoints in {BASE_FRAME})')
            out = []
            for k, w in enumerate(goal.waypoints):
                wp, reason = _waypoint(w.pose, f'waypoints[{k}]', position_only, w.path_type,
                                       w.circ_point, w.circ_point_type, w.blend_radius)
                if reason:
                    return None, reason
                out.append(wp)
            return out, ''
        if goal.path_type not in PATH_TYPES:
            return None, (f'path_type: {goal.path_type} is not PTP (0), LIN (1) or CIRC (2)')
        if goal.waypoints:
            return None, ('waypoints: given, but target_type is not TARGET_SEQUENCE '
                          f'({Move.Goal.TARGET_SEQUENCE})')
        circ = goal.circ_point if goal.path_type == Move.Goal.PATH_CIRC else None
        if goal.target_type == Move.Goal.TARGET_JOINTS:
            q, reason = motor_vector_from_joint_state(goal.joint_target, 'joint_target')
            if reason:
                return None, reason
            check = self._robot.check_limits(q)
            if not check.ok:
                return None, f'joint_target: {check.message}'
            T = self._robot.fk(q)
            return [ca.Waypoint(T[:3, 3], None if position_only else T[:3, :3],
                                PATH_TYPES[goal.path_type],
                                None if circ is None else _point(circ),
                                CIRC_TYPES.get(goal.circ_point_type, ''))], ''
        if goal.target_type != Move.Goal.TARGET_POSE:
            return None, (f'target_type: {goal.target_type} is neither TARGET_JOINTS (0), '
                          f'TARGET_POSE (1) nor TARGET_SEQUENCE (2)')
        reason = validate_pose_stamped(goal.pose_target, 'pose_target',
                                       check_orientation=not position_only)
        if reason:
            return None, reason
        wp, reason = _waypoint(goal.pose_target.pose, 'pose_target', position_only,
                               goal.path_type, circ, goal.circ_point_type)
        return ([wp], '') if wp is not None else (None, reason)

    def plan_goal(self, goal, state, speed_scale, duration_s, max_duration_s) -> tj.PlanResult:
        """Plan a LIN / CIRC / sequence Move goal from the timeline's state (a PlanResult)."""
        if duration_s:
            return tj.PlanResult(False, tj.REASON_INVALID_INPUT, (
                f'duration: {duration_s!r} s: a LIN / CIRC move is timed time-optimally '
                f'(leave duration 0, slow it with speed_scale)'))
        reason = tj.validate_speed_scale(speed_scale)
        if reason:
            return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)
        waypoints, reason = self.goal_waypoints(goal)
        if reason:
            return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)
        res = self.planner.plan(state, waypoints, self.limits, speed_scale=speed_scale,
                                position_only=goal.position_only,
                                orientation_tolerance=self.params.orientation_tolerance_rad)
        if not res.success:
            message = res.message
            if goal.target_type != Move.Goal.TARGET_SEQUENCE:    # one segment: the goal's names
                for old, new in (('waypoints[0].circ_point', 'circ_point'),
                                 ('waypoints[0].position', 'pose_target.pose.position'),
                                 ('waypoints[0]', 'pose_target')):
                    message = message.replace(old, new)
            return tj.PlanResult(False, res.reason,
                                 f'{message} (fraction {res.fraction:.4f} of the path)')
        if res.plan.duration_s > max_duration_s:
            return tj.PlanResult(False, tj.REASON_TOO_LONG, (
                f'speed_scale: {speed_scale!r} makes this path last {res.plan.duration_s:.6g} '
                f's, longer than the longest allowed, {max_duration_s:g} s'))
        return res.plan_result()

    # --- compute_cartesian_path -----------------------------------------------------------------
    def _handle_compute(self, request, response):
        try:
            code, message, fraction, plan = self._compute(request)
        except Exception as exc:   # a service always answers; the node keeps running
            self._node.get_logger().error(f'compute_cartesian_path failed: {exc!r}')
            code, message, fraction, plan = SRV.INVALID_REQUEST, f'internal error: {exc!r}', \
                0.0, None
        response.error_code = code
        response.message = message
        response.fraction = float(fraction)
        if plan is not None:
            smp = tj.sample(plan, self.params.solution_rate_hz)
            effort = np.asarray(self._robot.motor_torques(smp.q, smp.qd, smp.qdd))
            response.solution = joint_trajectory_msg(smp.t, smp.q, smp.qd, smp.qdd, effort)
            response.solution.header.frame_id = BASE_FRAME
        if code != SRV.SUCCESS:
            self._node.get_logger().warning(f'compute_cartesian_path: {message}',
                                            throttle_duration_sec=1.0)
        return response

    def _compute(self, request):
        """(error_code, message, fraction, plan or None) for a ComputeCartesianPath request."""
        frame = request.header.frame_id
        if frame != BASE_FRAME:
            code = SRV.INVALID_REQUEST if frame == '' else SRV.FRAME_TRANSFORM_FAILURE
            return code, (f'header.frame_id: {frame!r} is not {BASE_FRAME!r} (no TF lookup '
                          f'here: express the waypoints in {BASE_FRAME})'), 0.0, None
        if not request.waypoints:
            return SRV.INVALID_REQUEST, 'waypoints: empty (at least one pose is needed)', \
                0.0, None
        factors = []
        for name in ('max_velocity_scaling_factor', 'max_acceleration_scaling_factor'):
            f = getattr(request, name)
            if not (math.isfinite(f) and 0.0 <= f <= 1.0):
                return SRV.INVALID_REQUEST, f'{name}: {f!r} is not in [0, 1] (0 = 1)', 0.0, None
            factors.append(f if f > 0.0 else 1.0)
        scale = min(factors[0], math.sqrt(factors[1]))
        for name in ('max_step', 'blend_radius'):
            v = getattr(request, name)
            if not (math.isfinite(v) and v >= 0.0):
                return SRV.INVALID_REQUEST, f'{name}: {v!r} m must be finite and >= 0', 0.0, \
                    None
        if request.start_state.name or request.start_state.position:
            q0, reason = motor_vector_from_joint_state(request.start_state, 'start_state')
            if reason:
                return SRV.INVALID_REQUEST, reason, 0.0, None
        else:
            q0 = self._timeline.state().q
        waypoints = []
        n = len(request.waypoints)
        for k, pose in enumerate(request.waypoints):
            wp, reason = _waypoint(pose, f'waypoints[{k}]', request.position_only,
                                   CartesianWaypoint.PATH_LIN,
                                   blend_radius=request.blend_radius if k < n - 1 else 0.0)
            if reason:
                return SRV.INVALID_REQUEST, reason, 0.0, None
            waypoints.append(wp)
        res = self.planner.plan(tj.MotionState.at_rest(q0), waypoints, self.limits,
                                speed_scale=scale, max_step_m=request.max_step,
                                position_only=request.position_only,
                                orientation_tolerance=self.params.orientation_tolerance_rad,
                                allow_partial=True)
        return ERROR_CODES.get(res.reason, SRV.PLANNING_FAILED), res.message, res.fraction, \
            res.plan
