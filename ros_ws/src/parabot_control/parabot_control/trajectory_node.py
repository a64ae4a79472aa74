"""
trajectory_node: the motion generator of the parabot arm (an adapter).

Action (default name, remappable):
  /parabot/move  parabot_interfaces/action/Move
      goal: a motor-joint target (JointState naming joint1, joint2, joint5, joint4) or a tool
      pose (PoseStamped in base_link, solved with the IK model seeded by the current
      reference); profile 'quintic' (thesis eq. 4.45), 'jerk_limited' (ruckig) or
      'time_optimal' (under the motor torque limits);
      speed_scale in (0, 1] (0 = unset = 1.0) and >= the lowest scale at which every move
      fits in max_duration_s; duration (0 = shortest within the limits; at most
      max_duration_s).
      Every plan is torque-checked (robot.plan_move, parabot_model.motion) with the
      torque_policy parameter: slow_down (re-timed to fit the motors), reject, ignore;
      result and feedback say how much it was slowed (slowed_by) and its peak torques.
      feedback: progress (0..1) and time left. A new goal preempts the running one from the
      current reference state (jerk-limited: position, velocity, acceleration continuous);
      the preempted goal ends ABORTED with error_code PREEMPTED (so does a goal overtaken by
      a newer one before it was planned: the newest goal wins). A cancel brakes to rest.
      Rejections: rclpy's goal callback can only say accept/reject, without a reason, so every
      request is ACCEPTED and a goal that cannot be executed (target outside the limits,
      unreachable pose, unknown profile, NaN, speed scale or duration outside their bounds,
      too short a duration) is immediately ABORTED with success=false, error_code REJECTED
      and a message naming the field and the value; the running motion is not touched. So is
      a goal that arrives while max_pending_goals goals wait to be planned ('rejected: busy:
      8 goals pending'). Nothing is dropped silently: the action's services queue
      action_queue_depth requests each, and the executor has max_pending_goals + 4 threads,
      so goals waiting to be planned never keep the server from taking the next request.
  /parabot/follow_trajectory  parabot_interfaces/action/FollowTrajectory (follow_trajectory.py):
      a given trajectory (after control_msgs/FollowJointTrajectory, JTC's error codes) as a
      trajectory.SampledPlan on the same timeline; sub /joint_states for its tolerances.
Topics:
  /parabot/reference           trajectory_msgs/JointTrajectory, ONE point (positions,
                               velocities, accelerations of the motor joints), header.stamp =
                               sample time; streamed at rate_hz from a dedicated thread with
                               absolute deadlines (also when idle: holding the last position)
  /parabot/planned_trajectory  trajectory_msgs/JointTrajectory, the whole plan of each accepted
                               goal (transient local): positions, velocities, accelerations and
                               the feedforward effort (robot.motor_torques: the torque the
                               plan was checked with, torque_check.py), final velocity 0,
                               header.stamp = the plan's start time; at most
                               planned_trajectory_max_points points (a long plan at a lower
                               rate: converting the message holds the GIL ~6 us per point)
Cartesian goals (path_type LIN / CIRC, target_type TARGET_SEQUENCE) and the service
/parabot/compute_cartesian_path: cartesian_goals.py (parabot_model.cartesian), on the same
timeline.
Planning scene (scene_service.py): parameter scene_config, service /parabot/apply_scene, topic
/parabot/scene; a goal with avoid_collisions (default: on when a scene is loaded) is planned
by parabot_model.motion_planning (OMPL, then time-optimal) and may end START_IN_COLLISION,
GOAL_IN_COLLISION or PLANNING_FAILED naming the pair or the reason.
The timeline (install, preempt, brake, retry rule) is parabot_model.timeline, the planners and
their checks parabot_model.trajectory; this node turns goals into installs and the timeline
into messages. Planning runs in executor threads, never in the reference thread, which reads
the timeline without a lock.
"""

from dataclasses import dataclass
import sys
import threading

import numpy as np
from parabot_interfaces.action import Move
from parabot_model import motion
from parabot_model import timeline as tl
from parabot_model import trajectory as tj
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from .cartesian_goals import CartesianGoals
from .conversions import duration_to_ns, joint_state_motors, joint_trajectory_msg, \
    motor_vector_from_joint_state, ns_to_duration, pose_to_matrix, reference_msg, \
    validate_pose_stamped
from .follow_trajectory import FollowTrajectoryServer
from .node_util import declare, init_with_stop_flag, load_node_robot, node_main, refuse, \
    robot_config_parameter, stream_qos, warn_if_slow_dynamics
from .realtime import DeadlineLoop, set_fifo_all_threads
from .scene_service import ERROR_CODES as COLLISION_ERROR_CODES, SceneService

NS = tl.NS
SPARE_THREADS = 4     # executor threads beyond max_pending_goals (action server, active goal)


@dataclass(frozen=True)
class TrajectoryNodeParams:
    robot_config: str
    rate_hz: float                      # reference stream
    planned_trajectory_rate_hz: float   # points of /parabot/planned_trajectory
    planned_trajectory_max_points: int
    feedback_rate_hz: float
    default_profile: str
    torque_policy: str                  # slow_down | reject | ignore (motion.TORQUE_POLICIES)
    start_lead_s: float                 # a new plan starts this far ahead of now
    max_duration_s: float               # longest move a goal may ask or produce
    max_pending_goals: int              # goals waiting to be planned; more: REJECTED busy
    action_queue_depth: int             # depth of the action's service queues
    busy_wait_s: float
    gil_switch_interval_s: float
    realtime_priority: int
    executor_priority: int


@dataclass
class _Ticket:
    """A goal's place in line: its arrival order and whether it was admitted."""

    order: int
    admitted: bool
    pending: int


class TrajectoryNode(Node):

    def __init__(self, **kwargs):
        super().__init__('trajectory_node', **kwargs)
        self.params = TrajectoryNodeParams(
            robot_config=robot_config_parameter(self),
            rate_hz=declare(self, 'rate_hz', 250.0,
                            'Rate of the /parabot/reference stream, Hz', read_only=True,
                            low=1.0, high=5000.0),
            planned_trajectory_rate_hz=declare(
                self, 'planned_trajectory_rate_hz', 50.0,
                'Point rate of /parabot/planned_trajectory, Hz', read_only=True,
                low=1.0, high=5000.0),
            planned_trajectory_max_points=declare(
                self, 'planned_trajectory_max_points', 150,
                'Most points in one /parabot/planned_trajectory message (a longer plan is '
                'published at a lower rate): each point costs ~6 us of GIL, 150 fit in one '
                '1 kHz period after a reference tick', read_only=True,
                low=2, high=100000),
            feedback_rate_hz=declare(self, 'feedback_rate_hz', 10.0,
                                     'Rate of the Move action feedback, Hz', low=0.1,
                                     high=1000.0),
            default_profile=declare(self, 'default_profile', tj.PROFILE_QUINTIC,
                                    "Profile of a goal whose profile is '' "
                                    '(quintic, jerk_limited or time_optimal)'),
            torque_policy=declare(self, 'torque_policy', motion.POLICY_SLOW_DOWN,
                                  'What a plan that asks a motor for more than peak_torque_nm '
                                  'x torque_margin becomes: slow_down (re-timed until it fits), '
                                  'reject (the goal is REJECTED naming motor, torque, time) or '
                                  'ignore (planned as it is)'),
            start_lead_s=declare(self, 'start_lead_s', 0.02,
                                 'A new plan starts this long after the goal is planned, s '
                                 '(time to plan; grows automatically if planning is slower)',
                                 low=0.0, high=1.0),
            max_duration_s=declare(
                self, 'max_duration_s', tj.MAX_DURATION_S,
                'Longest move a goal may ask (duration) or produce (speed_scale), s; ruckig '
                f'computes at most {tj.RUCKIG_MAX_DURATION_S:g} s', read_only=True,
                low=1.0, high=tj.RUCKIG_MAX_DURATION_S),
            max_pending_goals=declare(
                self, 'max_pending_goals', 8,
                'Goals that may wait to be planned; one more is REJECTED "busy"',
                read_only=True, low=1, high=64),
            action_queue_depth=declare(
                self, 'action_queue_depth', 100,
                'Depth of the goal, cancel and result request queues of the Move action',
                read_only=True, low=10, high=10000),
            busy_wait_s=declare(self, 'busy_wait_s', 1e-4,
                                'Reference thread: busy-wait this long before each deadline '
                                'instead of sleeping, s', read_only=True, low=0.0, high=0.01),
            gil_switch_interval_s=declare(
                self, 'gil_switch_interval_s', 1e-4,
                'sys.setswitchinterval for this process, s (Python default 0.005: a busy '
                'executor thread could hold the GIL that long)', read_only=True,
                low=1e-5, high=0.1),
            realtime_priority=declare(
                self, 'realtime_priority', 20,
                'SCHED_FIFO priority of the reference thread (1..99; 0 = normal scheduling). '
                'Refused without CAP_SYS_NICE / an rtprio limit: then a warning and normal '
                'scheduling', read_only=True, low=0, high=99),
            executor_priority=declare(
                self, 'executor_priority', 10,
                'SCHED_FIFO priority of the executor threads (0 = normal scheduling; keep it '
                'below realtime_priority). They share the GIL with the reference thread: at '
                'normal priority a loaded machine preempts them while they hold it, and the '
                'reference thread waits (priority inversion)', read_only=True,
                low=0, high=99))
        if self.params.default_profile not in motion.PROFILES:
            refuse('trajectory_node', 'default_profile', self.params.default_profile,
                   ' or '.join(motion.PROFILES))
        if self.params.torque_policy not in motion.TORQUE_POLICIES:
            refuse('trajectory_node', 'torque_policy', self.params.torque_policy,
                   ' or '.join(motion.TORQUE_POLICIES))
        # the dynamics built inside the guarded load: a bad design section is one line too
        self.robot = load_node_robot('trajectory_node', self.params.robot_config,
                                     lambda robot: robot.dynamics)
        warn_if_slow_dynamics(self, self.robot)
        # planning scene, /parabot/apply_scene, /parabot/scene; avoid_collisions goals
        self.scene_service = SceneService(self, self.robot)
        self._desc = self.robot.description
        # build the dynamic model and the IK solver now, not on the first goal
        self.robot.motor_torques(np.array([self.robot.home]), np.zeros((1, 4)),
                                 np.zeros((1, 4)))
        self.robot.ik_solver
        self._lowest_speed_scale = tj.min_speed_scale(self._desc, self.params.max_duration_s)
        sys.setswitchinterval(self.params.gil_switch_interval_s)

        self.timeline = tl.Timeline(self._desc, self.robot.home, self._now_ns,
                                    start_lead_s=self.params.start_lead_s,
                                    guard_s=2.0 / self.params.rate_hz)
        # LIN / CIRC / sequence goals and /parabot/compute_cartesian_path (cartesian_goals.py)
        self._cartesian = CartesianGoals(self, self.robot, self.timeline)
        self._tickets = {}           # goal id -> _Ticket, from acceptance to execution
        self._admit_lock = threading.Lock()
        self._arrivals = 0
        self._pending = 0            # admitted goals not yet planned
        self._closing = threading.Event()   # destroy_node: running goals end at once

        self._ref_pub = self.create_publisher(JointTrajectory, '/parabot/reference',
                                              stream_qos())
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._plan_pub = self.create_publisher(JointTrajectory, '/parabot/planned_trajectory',
                                               latched)
        requests = QoSProfile(depth=self.params.action_queue_depth,
                              history=HistoryPolicy.KEEP_LAST,
                              reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        self._action = ActionServer(
            self, Move, '/parabot/move', execute_callback=self._handle_move,
            goal_callback=self._on_goal, cancel_callback=self._on_cancel,
            handle_accepted_callback=self._on_accepted,
            goal_service_qos_profile=requests, result_service_qos_profile=requests,
            cancel_service_qos_profile=requests, callback_group=ReentrantCallbackGroup())
        # /parabot/follow_trajectory (FollowTrajectory.action): a given trajectory, same timeline
        self._follow_server = FollowTrajectoryServer(self, self.timeline, self._desc,
                                                     self.params.feedback_rate_hz)
        self._stream_errors = 0
        self._stream = DeadlineLoop(1.0 / self.params.rate_hz, self._publish_reference,
                                    self.params.busy_wait_s, name='reference_stream',
                                    on_error=self._on_stream_error,
                                    priority=self.params.realtime_priority).start()
        if self._stream.realtime_error:
            self.get_logger().warning(
                f'reference stream at normal priority: {self._stream.realtime_error} (under '
                f'CPU load it will run late; see benchmarks/RESULTS.md)')
        self.get_logger().info(
            f'trajectory_node ready: /parabot/reference at {self.params.rate_hz:g} Hz'
            f'{" (SCHED_FIFO)" if self._stream.realtime else ""}, action /parabot/move '
            f'(robot {self.params.robot_config})')

    @property
    def executor_threads(self) -> int:
        """Threads the node's MultiThreadedExecutor needs (see the module docstring)."""
        return self.params.max_pending_goals + SPARE_THREADS

    # --- the reference stream (dedicated thread) -------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _publish_reference(self, k, deadline_s):
        if not self.context.ok():    # shutting down (SIGINT): the publisher is gone
            return
        t_ns = self._now_ns()
        st = self.timeline.state_at(t_ns)
        self._ref_pub.publish(reference_msg(st.q, st.qd, st.qdd, t_ns))

    def _on_stream_error(self, exc):
        if not self.context.ok():
            return
        self._stream_errors += 1
        self.get_logger().error(f'reference stream: {exc!r}', throttle_duration_sec=5.0)

    # --- the Move action ---------------------------------------------------------------------
    def _on_goal(self, goal_request):
        # Accept everything: a goal that cannot run is aborted with its reason in the result
        # (a rejection here would reach the client without any reason).
        return GoalResponse.ACCEPT

    def _on_accepted(self, goal_handle):
        # goal requests are taken one at a time: this is their arrival order
        with self._admit_lock:
            self._arrivals += 1
            admitted = self._pending < self.params.max_pending_goals
            self._pending += admitted
            ticket = _Ticket(self._arrivals, admitted, self._pending)
        self._tickets[bytes(goal_handle.goal_id.uuid)] = ticket
        goal_handle.execute()

    def _on_cancel(self, goal_handle):
        self.timeline.notify()       # wake the goal's wait at once
        return CancelResponse.ACCEPT

    def _goal_target(self, goal, seed_q):
        """(q_goal, '') or (None, reason) for a Move goal."""
        if goal.target_type == Move.Goal.TARGET_JOINTS:
            return motor_vector_from_joint_state(goal.joint_target, 'joint_target')
        if goal.target_type != Move.Goal.TARGET_POSE:
            return None, (f'target_type: {goal.target_type} is neither TARGET_JOINTS (0) nor '
                          f'TARGET_POSE (1)')
        reason = validate_pose_stamped(goal.pose_target, 'pose_target',
                                       check_orientation=not goal.position_only)
        if reason:
            return None, reason
        if goal.position_only:
            p = goal.pose_target.pose.position
            res = self.robot.ik(np.array([p.x, p.y, p.z]), seed=seed_q, position_only=True)
        else:
            res = self.robot.ik(pose_to_matrix(goal.pose_target.pose), seed=seed_q)
        if not res.success:
            return None, f'pose_target: no IK solution ({res.reason}): {res.message}'
        return np.asarray(res.q, dtype=float), ''

    def _result(self, goal_handle, error_code, message, q, status, torques=None):
        result = Move.Result()
        for name, value in (torques or {}).items():
            setattr(result, name, value)
        result.success = error_code == Move.Result.SUCCESS
        result.error_code = error_code
        result.message = message
        result.final_state = joint_state_motors(q, self.get_clock().now().to_msg())
        getattr(goal_handle, status)()
        return result

    def _publish_plan(self, plan, start_ns):
        smp = tj.sample(plan, self.params.planned_trajectory_rate_hz,
                        self.params.planned_trajectory_max_points)
        effort = np.asarray(self.robot.motor_torques(smp.q, smp.qd, smp.qdd))
        msg = joint_trajectory_msg(smp.t, smp.q, smp.qd, smp.qdd, effort, start_ns)
        # rclpy converts the message to C holding the GIL (~6 us per point): start right
        # after a reference sample so that the stream does not wait for it
        self._stream.wait_for_tick()
        self._plan_pub.publish(msg)

    def _handle_move(self, goal_handle):
        key = object()   # identity of this goal on the timeline
        ticket = self._tickets.pop(bytes(goal_handle.goal_id.uuid), None)
        try:
            return self._run_move(goal_handle, key, ticket)
        except Exception as exc:  # an exception escaping here would kill the executor
            self.get_logger().error(f'move failed: {exc!r}')
            self.timeline.brake(key)
            return self._result(goal_handle, Move.Result.ABORTED, f'internal error: {exc!r}',
                                self.timeline.state().q, 'abort')
        finally:
            if ticket is not None and ticket.admitted:
                self._done_planning(ticket)

    def _done_planning(self, ticket):
        with self._admit_lock:
            if ticket.admitted:
                ticket.admitted = False      # released once
                self._pending -= 1

    def _reject(self, goal_handle, message):
        message = f'rejected: {message}'
        self.get_logger().warning(f'move goal {message}', throttle_duration_sec=1.0)
        return self._result(goal_handle, Move.Result.REJECTED, message,
                            self.timeline.state().q, 'abort')

    def _run_move(self, goal_handle, key, ticket):
        if ticket is None or not ticket.admitted:
            pending = ticket.pending if ticket is not None else self._pending
            return self._reject(goal_handle, f'busy: {pending} goals pending (at most '
                                             f'{self.params.max_pending_goals} wait to be '
                                             f'planned; try again)')
        goal = goal_handle.request
        profile = goal.profile or self.params.default_profile
        speed_scale = 1.0 if goal.speed_scale == 0.0 else goal.speed_scale
        duration_s = duration_to_ns(goal.duration) / NS or None

        def make_plan(state):
            if self._cartesian.handles(goal):
                res = self._cartesian.plan_goal(goal, state, speed_scale, duration_s,
                                                self.params.max_duration_s)
                if res.success and self.scene_service.avoid(goal.avoid_collisions):
                    return self.scene_service.check_path(res)    # LIN / CIRC: no detour
                return res
            q_goal, reason = self._goal_target(goal, state.q)
            if reason:
                return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)

            def plan_direct():
                return self.robot.plan_move(state, q_goal, profile, speed_scale, duration_s,
                                            self.params.torque_policy,
                                            max_duration_s=self.params.max_duration_s,
                                            lowest_speed_scale=self._lowest_speed_scale)
            if self.scene_service.avoid(goal.avoid_collisions):
                return self.scene_service.plan(state, q_goal, speed_scale, plan_direct)
            return plan_direct()

        done = self.timeline.install(make_plan, key, ticket.order)
        self._done_planning(ticket)
        res = done.result
        if res.reason == tl.REASON_SUPERSEDED:
            return self._result(goal_handle, Move.Result.PREEMPTED, res.message,
                                self.timeline.state().q, 'abort')
        if not res.success and res.reason in COLLISION_ERROR_CODES:
            return self._result(goal_handle, COLLISION_ERROR_CODES[res.reason], res.message,
                                self.timeline.state().q, 'abort')
        if not res.success:
            return self._reject(goal_handle, res.message)
        plan = res.plan
        if res.message:
            self.get_logger().info(res.message)
        self._publish_plan(plan, done.start_ns)
        return self._follow(goal_handle, key, plan, done, res)

    def _follow(self, goal_handle, key, plan, done, res):
        """Feedback until the goal's plan ends, is preempted or the goal is canceled."""
        period_s = 1.0 / self.params.feedback_rate_hz
        feedback = Move.Feedback()
        torques = _torque_fields(res)
        for name, value in torques.items():
            setattr(feedback, name, value)
        # a Cartesian or collision-free plan is a plain PlanResult (torque-limited as planned)
        slowed = f', slowed down {torques["slowed_by"]:.3f}x to fit the motors' \
            if torques['slowed_by'] > 1.0 else ''
        version = None
        while True:
            now = self._now_ns()
            if self._closing.is_set():
                return self._shutting_down(goal_handle)
            if not self.timeline.is_active(key):
                return self._result(goal_handle, Move.Result.PREEMPTED,
                                    'preempted by a new goal', self.timeline.state_at(now).q,
                                    'abort')
            if goal_handle.is_cancel_requested:
                return self._cancel(goal_handle, key)
            if now >= done.end_ns:
                return self._result(goal_handle, Move.Result.SUCCESS,
                                    f'reached the target ({plan.profile}, '
                                    f'{plan.duration_s:.3f} s{slowed})', plan.q_goal, 'succeed',
                                    torques)
            feedback.progress, left_s = tl.progress(done.start_ns, done.end_ns, now)
            feedback.time_left = ns_to_duration(int(left_s * NS))
            goal_handle.publish_feedback(feedback)
            version = self.timeline.wait(min(period_s, left_s + 1e-4), version)

    def _cancel(self, goal_handle, key):
        done = self.timeline.brake(key)
        if done is None:
            return self._result(goal_handle, Move.Result.PREEMPTED, 'preempted',
                                self.timeline.state().q, 'abort')
        note = ''
        end_ns = done.end_ns
        if not done.success:
            # braking would leave the limits: finish the planned move instead
            note = f' (could not brake within the limits: {done.result.message}; finished ' \
                   f'the move)'
            end_ns = self.timeline.end_ns
        version = None
        while self._now_ns() < end_ns and self.timeline.is_active(key):
            if self._closing.is_set():
                return self._shutting_down(goal_handle)
            version = self.timeline.wait(max(0.0, (end_ns - self._now_ns()) / NS) + 1e-4,
                                         version)
        return self._result(goal_handle, Move.Result.CANCELED,
                            f'canceled: braked to rest{note}', self.timeline.state().q,
                            'canceled')

    def _shutting_down(self, goal_handle):
        return self._result(goal_handle, Move.Result.ABORTED, 'aborted: the node shuts down',
                            self.timeline.state().q, 'abort')

    def set_executor_priority(self):
        """
        SCHED_FIFO executor_priority for every other thread of this process.

        Executor, DDS and logging threads, as if started with `chrt -f <executor_priority>`:
        they share the GIL and DDS locks with the reference thread, and a normal-priority
        holder preempted by the rest of the machine would stall it (priority inversion).
        Threads created later inherit the policy from the spinning thread. main() calls this
        before spinning.
        """
        prio = self.params.executor_priority
        refused = set_fifo_all_threads(prio)
        if refused:
            self.get_logger().warning(f'executor threads at normal priority: SCHED_FIFO '
                                      f'priority {prio} refused: {refused}')

    def destroy_node(self):
        self._closing.set()
        self.timeline.notify()           # wake every goal waiting on the timeline
        self._stream.stop()
        stats = self._stream.stats()
        self.get_logger().info(
            f'reference stream: {stats["ticks"]} samples, {stats["late"]} late > half a '
            f'period, {stats["skipped"]} periods skipped, max lateness '
            f'{stats["max_late_s"] * 1e3:.3f} ms, {stats["slow_callbacks"]} publishes longer '
            f'than half a period (max {stats["max_callback_s"] * 1e3:.3f} ms)')
        self._action.destroy()
        self._follow_server.destroy()
        return super().destroy_node()


def _torque_fields(res):
    """Return the Move result/feedback torque fields of a motion.MoveResult."""
    fields = {'slowed_by': float(getattr(res, 'slowed_by', 1.0))}
    for name in ('peak_motor_torques_nm', 'torque_limits_nm'):
        value = getattr(res, 'limits_nm' if name == 'torque_limits_nm' else name, None)
        if value is not None:
            fields[name] = [float(x) for x in value]
    return fields


@node_main
def main(args=None):
    stop = init_with_stop_flag(args)     # the node is destroyed before the context
    node = None
    executor = None
    try:
        node = TrajectoryNode()
        executor = MultiThreadedExecutor(num_threads=node.executor_threads)
        executor.add_node(node)
        node.set_executor_priority()   # before spin: the executor's threads inherit it
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
