"""
ik_node: the kinematics services of the parabot arm.

Services (defaults, remappable):
  /parabot/solve_ik    parabot_interfaces/srv/SolveIK     tool0 pose -> motor angles, all branches
  /parabot/compute_fk  parabot_interfaces/srv/ComputeFK   motor angles -> tool0 pose, all joints

SolveIK is shaped after moveit_msgs/srv/GetPositionIK. Differences a MoveIt user should know:
  * the pose must be in base_link (no TF lookup): another frame -> FRAME_TRANSFORM_FAILURE;
  * the seed may name any subset of the motor joints (joint1, joint2, joint5, joint4); the
    missing ones, and an empty seed, take the home configuration of the robot config; passive
    joints (joint3, joint6, joint7) are accepted and ignored, as are velocity and effort;
  * the timeout is honoured to the nanosecond (sec + nanosec; MoveIt drops the nanoseconds):
    the solve is analytic, but when the time spent in the handler (from the moment it gets
    the request, deserialised, to the answer) exceeds the timeout, the answer is TIMED_OUT;
    0 means no limit. Queueing and (de)serialisation, about 0.1 ms each way, are not counted:
    rclpy hands the handler no arrival time;
  * the arm has 4 degrees of freedom: with position_only=false the orientation is reached up
    to the roll-only freedom left once the position is fixed; a closest reachable orientation
    farther than the parameter orientation_tolerance_rad is ORIENTATION_UNREACHABLE (with the
    distance in orientation_error, and the closest branches in solution and solutions);
    position_only=true ignores the quaternion (it may be unset);
  * solution and solutions carry the stamp of the requested pose (pose_stamped.header.stamp).

Request queues: both services keep up to `request_queue_depth` (1000) requests that arrived
while the node was busy (reliable, KEEP_LAST; rclpy's default is 10, which a burst of
concurrent clients overflows: DDS then overwrites the oldest request and its client never
hears back). A solve takes well under a millisecond, so a full queue drains in about a
second; a burst beyond the depth loses its oldest requests, so clients call with a timeout
(`client_util.call`). A client that may meet a burst also needs a deep response queue
(`request_queue_qos(1000)`): in Fast DDS every client of a service reads every response on
its reply topic and keeps its own, so a depth-10 client loses its answer among the others'.
"""

import array
from dataclasses import dataclass
import math
import time

import numpy as np
from parabot_interfaces.srv import ComputeFK, SolveIK
from parabot_model import ik as ik_model
from parabot_model.description import ALL_JOINTS, MOTOR_JOINTS
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from .conversions import BASE_FRAME, duration_to_ns, index_joint_names, joint_state_all, \
    motor_vector_from_joint_state, pose_stamped, pose_to_matrix, validate_pose_stamped
from .node_util import declare, joint_angle_map, load_node_robot, node_main, \
    robot_config_parameter, spin_node

NS_PER_S = 1_000_000_000

# IkResult.reason (parabot_model.ik) -> SolveIK error_code
ERROR_CODE_OF_REASON = {
    ik_model.REASON_OK: SolveIK.Response.SUCCESS,
    ik_model.REASON_OUT_OF_REACH: SolveIK.Response.OUT_OF_REACH,
    ik_model.REASON_JOINT_LIMITS: SolveIK.Response.JOINT_LIMITS,
    ik_model.REASON_PARALLELOGRAM: SolveIK.Response.PARALLELOGRAM_LIMIT,
    ik_model.REASON_SINGULAR: SolveIK.Response.SINGULAR,
    ik_model.REASON_INVALID_INPUT: SolveIK.Response.INVALID_REQUEST,
    ik_model.REASON_ORIENTATION: SolveIK.Response.ORIENTATION_UNREACHABLE,
}

FRAME_FIELD = 'pose_stamped.header.frame_id'


def validate_solve_ik_request(req) -> str:
    """
    '' if a SolveIK request is usable, else the reason naming the field and the value.

    Checks: pose_stamped (frame base_link, finite position; unless position_only a finite unit
    quaternion), seed (name and position of equal length, known joint names, no duplicate,
    finite positions), timeout (not negative, nanosec below 1e9).
    """
    reason = validate_pose_stamped(req.pose_stamped, 'pose_stamped', BASE_FRAME,
                                   check_orientation=not req.position_only)
    if reason:
        return reason
    names, positions = list(req.seed.name), list(req.seed.position)
    if len(names) != len(positions):
        return f'seed: name has {len(names)} entries but position has {len(positions)}'
    _, reason = index_joint_names(names, 'seed.name', require_motors=False)
    if reason:
        return reason
    for i, (name, value) in enumerate(zip(names, positions)):
        if not math.isfinite(value):
            return f'seed.position[{i}] ({name}): not finite ({value!r})'
    sec, nanosec = int(req.timeout.sec), int(req.timeout.nanosec)
    if nanosec >= NS_PER_S:
        return f'timeout.nanosec: {nanosec} is not below 1000000000'
    if sec < 0:
        return f'timeout: negative (sec={sec}, nanosec={nanosec})'
    return ''


def error_code_of_invalid(req, reason: str) -> int:
    """FRAME_TRANSFORM_FAILURE for a pose in another (non-empty) frame, else INVALID_REQUEST."""
    if reason.startswith(FRAME_FIELD) and req.pose_stamped.header.frame_id:
        return SolveIK.Response.FRAME_TRANSFORM_FAILURE
    return SolveIK.Response.INVALID_REQUEST


def seed_vector(seed, home):
    """
    Return the motor vector of a validated seed.

    Motor vector (joint1, joint2, joint5, joint4) from a validated seed; missing motor
    joints take the home value.
    """
    values = dict(zip(seed.name, seed.position))
    return [float(values.get(j, h)) for j, h in zip(MOTOR_JOINTS, home)]


def request_queue_qos(depth: int) -> QoSProfile:
    """
    Return the QoS profile of the services' request queue.

    The services' request queue: reliable, volatile, the last `depth` requests kept.
    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


@dataclass(frozen=True)
class IkNodeParams:
    robot_config: str
    orientation_tolerance_rad: float
    request_queue_depth: int


class IkNode(Node):

    def __init__(self, **kwargs):
        super().__init__('ik_node', **kwargs)
        self.params = IkNodeParams(
            robot_config=robot_config_parameter(self),
            orientation_tolerance_rad=declare(
                self, 'orientation_tolerance_rad', 1e-5,
                'SolveIK: largest accepted angle (rad) between the requested orientation and '
                'the closest reachable one (4-DOF arm: only the roll is free once the position '
                'is fixed); position_only requests ignore it', low=0.0, high=math.pi),
            request_queue_depth=declare(
                self, 'request_queue_depth', 1000,
                'SolveIK and ComputeFK: requests kept while the node is busy (count); beyond '
                'it the oldest waiting request is dropped', read_only=True, low=1, high=100000))
        self.robot = load_node_robot('ik_node', self.params.robot_config)
        self._home = [float(v) for v in self.robot.home]
        self._theta0, self._G = joint_angle_map(self.robot)
        self._all_joints = list(ALL_JOINTS)
        self.robot.ik(self.robot.fk(self._home))   # build the solver before the first request
        qos = request_queue_qos(self.params.request_queue_depth)
        self._ik_srv = self.create_service(SolveIK, '/parabot/solve_ik',
                                           self._handle_solve_ik, qos_profile=qos)
        self._fk_srv = self.create_service(ComputeFK, '/parabot/compute_fk',
                                           self._handle_compute_fk, qos_profile=qos)
        self.get_logger().info(f'ik_node ready (robot {self.params.robot_config})')

    def _handle_solve_ik(self, request, response):
        t0_ns = time.monotonic_ns()
        try:
            self._solve_ik(request, response, t0_ns)
        except Exception as exc:  # a service always answers; the node keeps running
            self.get_logger().error(f'solve_ik failed: {exc!r}')
            response.success = False
            response.error_code = SolveIK.Response.INVALID_REQUEST
            response.message = f'internal error: {exc!r}'
            response.solution = type(response.solution)()
            response.solutions = []
        return response

    def _solve_ik(self, req, resp, t0_ns):
        nan = math.nan
        resp.position_error = resp.orientation_error = resp.singularity_measure = nan
        reason = validate_solve_ik_request(req)
        if reason:
            resp.success, resp.error_code = False, error_code_of_invalid(req, reason)
            resp.message = reason
            return
        if req.position_only:       # the quaternion is ignored (it may be unset)
            p = req.pose_stamped.pose.position
            T = np.array([p.x, p.y, p.z])
        else:
            T = pose_to_matrix(req.pose_stamped.pose)
        seed = seed_vector(req.seed, self._home)
        tol = None if req.position_only else self.params.orientation_tolerance_rad
        result = self.robot.ik(T, seed=seed, position_only=req.position_only,
                               orientation_tolerance=tol)
        timeout_ns = duration_to_ns(req.timeout)
        elapsed_ns = time.monotonic_ns() - t0_ns
        if timeout_ns > 0 and elapsed_ns > timeout_ns:
            resp.success, resp.error_code = False, SolveIK.Response.TIMED_OUT
            resp.message = (f'timeout: the solve took {elapsed_ns} ns, more than the requested '
                            f'{timeout_ns} ns (sec={req.timeout.sec}, '
                            f'nanosec={req.timeout.nanosec})')
            return
        resp.success = bool(result.success)
        resp.error_code = ERROR_CODE_OF_REASON.get(result.reason,
                                                   SolveIK.Response.INVALID_REQUEST)
        resp.message = result.message
        resp.position_error = float(result.position_error)
        resp.orientation_error = float(result.orientation_error)
        resp.singularity_measure = float(result.singularity_measure)
        if not result.success and result.reason != ik_model.REASON_ORIENTATION:
            return
        # success: only those that reach the pose; ORIENTATION_UNREACHABLE: the closest
        # branches (closest orientation first), as the README says
        solutions = result.solutions
        stamp = req.pose_stamped.header.stamp     # the solutions are of the pose at that time
        best = self._joint_state(solutions[0], stamp, resp.solution)   # filled in place
        resp.solutions = [best] + [self._joint_state(q, stamp) for q in solutions[1:]]

    def _joint_state(self, q, stamp, msg=None):
        """All seven joints from the motor angles (loop closure theta0 + G q)."""
        if msg is None:
            msg = JointState()
        msg.name = self._all_joints
        msg.position = array.array('d', (self._theta0 + self._G @ q).tolist())
        msg.header.stamp = stamp
        return msg

    def _handle_compute_fk(self, request, response):
        try:
            q, reason = motor_vector_from_joint_state(request.robot_state, 'robot_state')
            if reason:
                response.success, response.message = False, reason
                return response
            lim_reason = self._limit_reason(q)
            try:
                T = self.robot.fk(q)
            except ValueError as exc:    # the model refuses the angles (range), naming them
                response.success, response.message = False, f'robot_state: {exc}'
                return response
            stamp = self.get_clock().now().to_msg()
            response.pose_stamped = pose_stamped(T, stamp, BASE_FRAME)
            response.joint_state = joint_state_all(self.robot.joint_angles(q), stamp)
            response.success = True
            response.message = lim_reason
        except Exception as exc:  # a service always answers; the node keeps running
            self.get_logger().error(f'compute_fk failed: {exc!r}')
            response.success, response.message = False, f'internal error: {exc!r}'
        return response

    def _limit_reason(self, q) -> str:
        """Return a warning (not an error) when the configuration is outside the limits."""
        found = self.robot.check_limits(q)
        return f'warning: robot_state {found.message}' if found.reason else ''


@node_main
def main(args=None):
    spin_node(IkNode, args)


if __name__ == '__main__':
    main()
