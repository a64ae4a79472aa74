"""
The /parabot/follow_trajectory action (FollowTrajectory.action) of trajectory_node.

Shaped after control_msgs/FollowJointTrajectory and joint_trajectory_controller's error codes.
A goal's trajectory (motor joints, points with positions and optionally velocities and
accelerations) becomes a parabot_model.trajectory.SampledPlan (parabot_model.follow: quintic
Hermite between the points; without velocities a C2 cubic spline through the positions, at
rest at both ends, gives them) and is installed on the node's timeline like a Move plan: it
preempts the running goal and is preempted by the next one. Checked before anything moves
(INVALID_GOAL, the running motion untouched): the joint names (INVALID_JOINTS), the times,
finite values, the last point at rest, the positions and the parallelogram range on the whole
path (trajectory.check_path), the velocity and acceleration limits on samples every 4 ms, the
header stamp (OLD_HEADER_TIMESTAMP). While it plays, /joint_states is compared with the
reference (path_tolerance: a violation brakes to rest, PATH_TOLERANCE_VIOLATED); after its end
the measured position must come within goal_tolerance within goal_time_tolerance
(GOAL_TOLERANCE_VIOLATED otherwise). A cancel brakes to rest.
"""

import math
from typing import Optional, Tuple

import numpy as np
from parabot_interfaces.action import FollowTrajectory
from parabot_model import timeline as tl
from parabot_model import trajectory as tj
from parabot_model.description import MOTOR_JOINTS
from parabot_model.follow import check_plan_limits, plan_from_points, tolerance_violation
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectoryPoint

from .conversions import duration_to_ns, index_joint_names, motor_vector_from_joint_state, \
    time_to_ns

Result = FollowTrajectory.Result
GOAL_SETTLE_DEFAULT_S = 0.5      # goal_time_tolerance 0: the goal tolerance may take this long


def tolerances(items, field) -> Tuple[Optional[np.ndarray], str]:
    """Read each motor's position tolerance of JointTolerance[] (0: unchecked) into (4,)."""
    out = np.zeros(4)
    for i, tol in enumerate(items):
        if tol.name not in MOTOR_JOINTS:
            return None, f'{field}[{i}].name: {tol.name!r} is not a motor joint'
        if not (math.isfinite(tol.position) and tol.position >= 0.0):
            return None, f'{field}[{i}].position: {tol.position!r} (need >= 0)'
        out[MOTOR_JOINTS.index(tol.name)] = tol.position
    return out, ''


def _point(q, qd=None):
    p = JointTrajectoryPoint()
    p.positions = [float(v) for v in q]
    if qd is not None:
        p.velocities = [float(v) for v in qd]
    return p


def validate_goal(goal, now_ns: int) -> Tuple[int, str, Optional[tuple]]:
    """
    Check a FollowTrajectory goal: (error_code, message, checked) with JTC's codes.

    checked = (t (K,), {'positions', 'velocities', 'accelerations': (K, 4) or None},
    path tolerance (4,), goal tolerance (4,), goal_time_tolerance s) when SUCCESSFUL.
    """
    traj = goal.trajectory
    index, reason = index_joint_names(list(traj.joint_names), 'trajectory.joint_names')
    if reason:
        return Result.INVALID_JOINTS, reason, None
    if len(traj.joint_names) != 4:
        return Result.INVALID_JOINTS, ('trajectory.joint_names: exactly the motor joints '
                                       f'{", ".join(MOTOR_JOINTS)} (got '
                                       f'{list(traj.joint_names)})'), None
    cols = [index[j] for j in MOTOR_JOINTS]
    n = len(traj.points)
    if n == 0:
        return Result.INVALID_GOAL, 'trajectory.points: empty', None
    t = np.array([duration_to_ns(p.time_from_start) * 1e-9 for p in traj.points])
    arrays = {}
    for field in ('positions', 'velocities', 'accelerations'):
        lens = {len(getattr(p, field)) for p in traj.points}
        if lens == {0} and field != 'positions':
            arrays[field] = None
            continue
        if lens != {4}:
            return Result.INVALID_GOAL, (f'trajectory.points[*].{field}: 4 values per point '
                                         f'needed (got lengths {sorted(lens)})'), None
        a = np.array([list(getattr(p, field)) for p in traj.points], dtype=float)[:, cols]
        if not np.isfinite(a).all():
            k, j = (int(v[0]) for v in np.nonzero(~np.isfinite(a)))
            return Result.INVALID_GOAL, (f'trajectory.points[{k}].{field} '
                                         f'({MOTOR_JOINTS[j]}): not finite'), None
        arrays[field] = a
    if (arrays['velocities'] is None) != (arrays['accelerations'] is None):
        return Result.INVALID_GOAL, ('trajectory.points: give both velocities and '
                                     'accelerations, or neither'), None
    stamp_ns = time_to_ns(traj.header.stamp)
    if stamp_ns and stamp_ns + int(t[-1] * 1e9) < now_ns:
        return Result.OLD_HEADER_TIMESTAMP, (
            f'trajectory.header.stamp {stamp_ns * 1e-9:.3f} s: the trajectory ended '
            f'{(now_ns - stamp_ns) * 1e-9 - t[-1]:.3f} s ago'), None
    path_tol, reason = tolerances(goal.path_tolerance, 'path_tolerance')
    if reason:
        return Result.INVALID_GOAL, reason, None
    goal_tol, reason = tolerances(goal.goal_tolerance, 'goal_tolerance')
    if reason:
        return Result.INVALID_GOAL, reason, None
    goal_time_s = duration_to_ns(goal.goal_time_tolerance) * 1e-9
    return Result.SUCCESSFUL, '', (t, arrays, path_tol, goal_tol, goal_time_s)


class FollowTrajectoryServer:
    """The action server, on the node's timeline (see the module doc)."""

    def __init__(self, node, timeline, desc, feedback_rate_hz: float = 10.0):
        self.node = node
        self.timeline = timeline
        self.desc = desc
        self.feedback_rate_hz = feedback_rate_hz
        self._last_js = None           # the last /joint_states message
        group = ReentrantCallbackGroup()
        self._sub = node.create_subscription(JointState, '/joint_states', self._on_joint_states,
                                             QoSProfile(depth=10), callback_group=group)
        self._action = ActionServer(
            node, FollowTrajectory, '/parabot/follow_trajectory',
            execute_callback=self._execute, goal_callback=lambda g: GoalResponse.ACCEPT,
            cancel_callback=self._on_cancel, callback_group=group)

    def destroy(self):
        self._action.destroy()

    def _on_joint_states(self, msg):
        # kept as is (this runs at the sim's rate beside the reference thread): read when used
        self._last_js = msg

    def _measured_state(self):
        """(q, qd or None) of the last /joint_states naming the motor joints, or None."""
        msg = self._last_js
        if msg is None:
            return None
        q, reason = motor_vector_from_joint_state(msg, '/joint_states')
        if reason:
            return None
        qd = None
        if len(msg.velocity) == len(msg.name):
            qd = np.array([msg.velocity[list(msg.name).index(j)] for j in MOTOR_JOINTS])
        return q, qd

    def _on_cancel(self, goal_handle):
        self.timeline.notify()
        return CancelResponse.ACCEPT

    def _end(self, goal_handle, code, text, status='abort'):
        result = Result()
        result.error_code = code
        result.error_string = text
        if code != Result.SUCCESSFUL:
            self.node.get_logger().warning(f'follow_trajectory: {text}',
                                           throttle_duration_sec=1.0)
        getattr(goal_handle, status)()
        return result

    def _execute(self, goal_handle):
        try:
            return self._run(goal_handle)
        except Exception as exc:  # an exception escaping here would kill the executor
            self.node.get_logger().error(f'follow_trajectory failed: {exc!r}')
            return self._end(goal_handle, Result.INVALID_GOAL, f'internal error: {exc!r}')

    def _run(self, goal_handle):
        now = self.timeline.now_ns()
        code, text, checked = validate_goal(goal_handle.request, now)
        if code != Result.SUCCESSFUL:
            return self._end(goal_handle, code, text)
        t, arrays, path_tol, goal_tol, goal_time_s = checked
        key = object()
        problem = []

        def make_plan(state):
            plan, reason = plan_from_points(t, arrays['positions'], arrays['velocities'],
                                            arrays['accelerations'], start=state)
            if plan is None:
                problem.append(Result.INVALID_GOAL)
                return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)
            reason = check_plan_limits(self.desc, plan)
            if reason:
                problem.append(Result.INVALID_GOAL)
                return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)
            return tj.PlanResult(True, '', '', plan)

        done = self.timeline.install(make_plan, key)
        if not done.result.success:
            return self._end(goal_handle, Result.INVALID_GOAL, done.result.message)
        return self._follow(goal_handle, key, done, path_tol, goal_tol, goal_time_s)

    def _follow(self, goal_handle, key, done, path_tol, goal_tol, goal_time_s):
        period_s = 1.0 / self.feedback_rate_hz
        fb = FollowTrajectory.Feedback()
        fb.joint_names = list(MOTOR_JOINTS)
        version = None
        plan = done.result.plan
        while True:
            now = self.timeline.now_ns()
            if not self.timeline.is_active(key):
                return self._end(goal_handle, Result.INVALID_GOAL, 'preempted by a new goal')
            if goal_handle.is_cancel_requested:
                self.timeline.brake(key)
                return self._end(goal_handle, Result.SUCCESSFUL, 'canceled: braked to rest',
                                 'canceled')
            if now >= done.end_ns:
                break
            st = self.timeline.state_at(now)
            measured = self._measured_state()
            if measured is not None:
                j, err = tolerance_violation(st.q, measured[0], path_tol)
                if j >= 0 and now >= done.start_ns:
                    self.timeline.brake(key)
                    return self._end(goal_handle, Result.PATH_TOLERANCE_VIOLATED, (
                        f'{MOTOR_JOINTS[j]}: |reference - measured| = {abs(err[j]):.4g} rad > '
                        f'path_tolerance {path_tol[j]:g} at t = '
                        f'{(now - done.start_ns) * 1e-9:.3f} s; braked to rest'))
                fb.desired = _point(st.q, st.qd)
                fb.actual = _point(measured[0], measured[1])
                fb.error = _point(err)
                goal_handle.publish_feedback(fb)
            version = self.timeline.wait(min(period_s, (done.end_ns - now) * 1e-9 + 1e-4),
                                         version)
        settle_s = goal_time_s if goal_time_s > 0.0 else GOAL_SETTLE_DEFAULT_S
        deadline = done.end_ns + int(settle_s * tl.NS)
        while True:
            measured = self._measured_state()
            j, err = tolerance_violation(plan.q_goal, plan.q_goal if measured is None
                                         else measured[0], goal_tol)
            if j < 0:
                return self._end(goal_handle, Result.SUCCESSFUL,
                                 f'reached the goal ({plan.duration_s:.3f} s)', 'succeed')
            if self.timeline.now_ns() >= deadline:
                return self._end(goal_handle, Result.GOAL_TOLERANCE_VIOLATED, (
                    f'{MOTOR_JOINTS[j]}: |goal - measured| = {abs(err[j]):.4g} rad > '
                    f'goal_tolerance {goal_tol[j]:g} {settle_s:g} s after the end'))
            version = self.timeline.wait(0.01, version)
