"""trajectory_node: the motion generator of the parabot arm.

Action (default name, remappable):
  /parabot/move  parabot_interfaces/action/Move
      goal: a motor-joint target (JointState naming joint1, joint2, joint5, joint4) or a tool
      pose (PoseStamped in base_link, solved with the IK model seeded by the current
      reference); profile 'quintic' (thesis eq. 4.45) or 'jerk_limited' (ruckig);
      speed_scale in (0, 1] (0 = unset = 1.0); duration (0 = shortest within the limits).
      feedback: progress (0..1) and time left. A new goal preempts the running one from the
      current reference state (jerk-limited: position, velocity, acceleration continuous);
      the preempted goal ends ABORTED with error_code PREEMPTED. A cancel brakes to rest.
      Rejections: rclpy's goal callback can only say accept/reject, without a reason, so every
      well-formed request is ACCEPTED and a goal that cannot be executed (target outside the
      limits, unreachable pose, unknown profile, NaN, bad speed scale, too short a duration)
      is immediately ABORTED with success=false, error_code REJECTED and a message naming the
      field and the value; the running motion is not touched. The reason is also logged.
Topics:
  /parabot/reference           trajectory_msgs/JointTrajectory, ONE point (positions,
                               velocities, accelerations of the motor joints), header.stamp =
                               sample time; streamed at rate_hz from a dedicated thread with
                               absolute deadlines (also when idle: holding the last position)
  /parabot/planned_trajectory  trajectory_msgs/JointTrajectory, the whole plan of each accepted
                               goal (transient local): positions, velocities, accelerations and
                               the feedforward effort (robot.motor_torques), final velocity 0,
                               header.stamp = the plan's start time
"""

from dataclasses import dataclass
import sys
import threading
import time

import numpy as np
from parabot_interfaces.action import Move
from parabot_model import trajectory as tj
import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from .conversions import duration_to_ns, joint_state_motors, joint_trajectory_msg, \
    motor_vector_from_joint_state, ns_to_duration, pose_to_matrix, reference_msg, \
    validate_pose_stamped
from .node_util import declare, load_node_robot, node_main, robot_config_parameter, \
    warn_if_slow_dynamics
from .realtime import DeadlineLoop, set_fifo_all_threads

NS = 1_000_000_000


@dataclass(frozen=True)
class TrajectoryNodeParams:
    robot_config: str
    rate_hz: float                      # reference stream
    planned_trajectory_rate_hz: float   # points of /parabot/planned_trajectory
    feedback_rate_hz: float
    default_profile: str
    start_lead_s: float                 # a new plan starts this far ahead of now
    busy_wait_s: float
    gil_switch_interval_s: float
    realtime_priority: int
    executor_priority: int


@dataclass(frozen=True)
class _Segment:
    """A plan on the reference timeline: it applies from start_ns (node clock) on."""

    start_ns: int
    plan: object
    goal_key: object = None

    @property
    def end_ns(self) -> int:
        return self.start_ns + int(round(self.plan.duration_s * NS))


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
            feedback_rate_hz=declare(self, 'feedback_rate_hz', 10.0,
                                     'Rate of the Move action feedback, Hz', low=0.1,
                                     high=1000.0),
            default_profile=declare(self, 'default_profile', tj.PROFILE_QUINTIC,
                                    "Profile of a goal whose profile is '' "
                                    '(quintic or jerk_limited)'),
            start_lead_s=declare(self, 'start_lead_s', 0.02,
                                 'A new plan starts this long after the goal is planned, s '
                                 '(time to plan; grows automatically if planning is slower)',
                                 low=0.0, high=1.0),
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
                'scheduling', read_only=True),
            executor_priority=declare(
                self, 'executor_priority', 10,
                'SCHED_FIFO priority of the executor threads (0 = normal scheduling; keep it '
                'below realtime_priority). They share the GIL with the reference thread: at '
                'normal priority a loaded machine preempts them while they hold it, and the '
                'reference thread waits (priority inversion)', read_only=True))
        if self.params.default_profile not in tj.PROFILES:
            raise SystemExit(f'trajectory_node: default_profile: unknown '
                             f'{self.params.default_profile!r} (expected one of '
                             f'{", ".join(tj.PROFILES)})')
        self.robot = load_node_robot('trajectory_node', self.params.robot_config)
        warn_if_slow_dynamics(self, self.robot)
        self._desc = self.robot.description
        # build the dynamic model and the IK solver now, not on the first goal
        self.robot.motor_torques(np.array([self.robot.home]), np.zeros((1, 4)),
                                 np.zeros((1, 4)))
        self.robot.ik_solver
        self._stop_limits = tj.KinematicLimits.from_description(self._desc)
        sys.setswitchinterval(self.params.gil_switch_interval_s)

        # The reference timeline: an immutable tuple of segments, replaced whole under
        # _plan_lock (the planners); the streaming thread only reads it (no lock there).
        self._plan_lock = threading.Lock()
        self._timeline = (_Segment(0, tj.HoldPlan(self.robot.home)),)
        self._active_goal = None     # key of the goal whose plan is last on the timeline

        self._ref_pub = self.create_publisher(JointTrajectory, '/parabot/reference',
                                              QoSProfile(depth=10))
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._plan_pub = self.create_publisher(JointTrajectory, '/parabot/planned_trajectory',
                                               latched)
        self._action = ActionServer(
            self, Move, '/parabot/move', execute_callback=self._handle_move,
            goal_callback=self._on_goal, cancel_callback=self._on_cancel,
            callback_group=ReentrantCallbackGroup())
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

    # --- the reference stream (dedicated thread) -------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _state_at(self, t_ns, timeline=None) -> tj.MotionState:
        timeline = self._timeline if timeline is None else timeline
        seg = timeline[0]
        for s in timeline[1:]:
            if s.start_ns <= t_ns:
                seg = s
        return seg.plan.evaluate((t_ns - seg.start_ns) / NS)

    def _publish_reference(self, k, deadline_s):
        if not self.context.ok():    # shutting down (SIGINT): the publisher is gone
            return
        t_ns = self._now_ns()
        st = self._state_at(t_ns)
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

    def _on_cancel(self, goal_handle):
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

    def _result(self, goal_handle, error_code, message, q, status):
        result = Move.Result()
        result.success = error_code == Move.Result.SUCCESS
        result.error_code = error_code
        result.message = message
        result.final_state = joint_state_motors(q, self.get_clock().now().to_msg())
        getattr(goal_handle, status)()
        return result

    def _install(self, make_plan, goal_key):
        """Plan from the reference state at the start time and put the plan on the timeline.

        make_plan(start_state) -> PlanResult. The start is now + start_lead_s; if planning took
        longer than that, the start time is pushed back and the plan redone from the new start
        state (not needed when the timeline is at rest by then). Returns (PlanResult, start_ns).
        """
        lead_ns = int(self.params.start_lead_s * NS)
        guard_ns = int(2 * NS / self.params.rate_hz)
        with self._plan_lock:
            for _ in range(6):
                t0 = self._now_ns()
                start_ns = t0 + lead_ns
                timeline = self._timeline
                state = self._state_at(start_ns, timeline)
                res = make_plan(state)
                if not res.success:
                    return res, start_ns
                t1 = self._now_ns()
                settled = timeline[-1].end_ns <= start_ns   # the state stays put from there on
                if t1 + guard_ns > start_ns and settled:
                    start_ns = t1 + guard_ns
                if t1 + guard_ns <= start_ns:
                    # keep what applies before start_ns: the segment running now and any
                    # pending one that starts before start_ns (the start state came from it)
                    keep = [s for s in timeline if s.start_ns <= start_ns]
                    first = max([i for i, s in enumerate(keep) if s.start_ns <= t1] or [0])
                    self._timeline = tuple(keep[first:]) + (
                        _Segment(start_ns, res.plan, goal_key),)
                    self._active_goal = goal_key
                    return res, start_ns
                lead_ns = 2 * (t1 - t0) + lead_ns
            return tj.PlanResult(False, tj.REASON_PLANNER,
                                 'planning kept overrunning its start time'), start_ns

    def _publish_plan(self, plan, start_ns):
        smp = tj.sample(plan, self.params.planned_trajectory_rate_hz)
        effort = np.asarray(self.robot.motor_torques(smp.q, smp.qd, smp.qdd))
        msg = joint_trajectory_msg(smp.t, smp.q, smp.qd, smp.qdd, effort, start_ns)
        # rclpy converts the message to C holding the GIL (~6 us per point): start right
        # after a reference sample so that the stream does not wait for it
        self._stream.wait_for_tick()
        self._plan_pub.publish(msg)

    def _handle_move(self, goal_handle):
        key = object()   # identity of this goal on the timeline
        try:
            return self._run_move(goal_handle, key)
        except Exception as exc:  # an exception escaping here would kill the executor
            self.get_logger().error(f'move failed: {exc!r}')
            q = self._state_at(self._now_ns()).q
            if self._active_goal is key:
                self._brake(key)
            return self._result(goal_handle, Move.Result.ABORTED, f'internal error: {exc!r}',
                                q, 'abort')

    def _run_move(self, goal_handle, key):
        goal = goal_handle.request
        profile = goal.profile or self.params.default_profile
        speed_scale = 1.0 if goal.speed_scale == 0.0 else goal.speed_scale
        duration_s = duration_to_ns(goal.duration) / NS or None
        target = {}

        def make_plan(state):
            q_goal, reason = self._goal_target(goal, state.q)
            if reason:
                return tj.PlanResult(False, tj.REASON_INVALID_INPUT, reason)
            target['q'] = q_goal
            return tj.plan_move(self._desc, state, q_goal, profile, speed_scale, duration_s)

        res, start_ns = self._install(make_plan, key)
        if not res.success:
            message = f'rejected: {res.message}'
            self.get_logger().warning(f'move goal {message}')
            q_now = self._state_at(self._now_ns()).q
            return self._result(goal_handle, Move.Result.REJECTED, message, q_now, 'abort')
        plan = res.plan
        if res.message:
            self.get_logger().info(res.message)
        self._publish_plan(plan, start_ns)
        end_ns = start_ns + int(round(plan.duration_s * NS))
        period_s = 1.0 / self.params.feedback_rate_hz
        feedback = Move.Feedback()
        while True:
            now = self._now_ns()
            if self._active_goal is not key:
                return self._result(goal_handle, Move.Result.PREEMPTED,
                                    'preempted by a new goal', self._state_at(now).q, 'abort')
            if goal_handle.is_cancel_requested:
                return self._cancel(goal_handle, key)
            if now >= end_ns:
                return self._result(goal_handle, Move.Result.SUCCESS,
                                    f'reached the target ({plan.profile}, '
                                    f'{plan.duration_s:.3f} s)', plan.q_goal, 'succeed')
            feedback.progress = min(1.0, max(0.0, (now - start_ns) / max(end_ns - start_ns, 1)))
            feedback.time_left = ns_to_duration(max(0, end_ns - now))
            goal_handle.publish_feedback(feedback)
            time.sleep(min(period_s, max((end_ns - now) / NS, 0.0) + 1e-4))

    def _brake(self, key):
        """Replace the goal's plan by a stop as fast as the limits allow (if still active)."""
        def make_stop(state):
            if state.is_at_rest():
                return tj.PlanResult(True, '', '', tj.HoldPlan(state.q))
            res = tj.stop_plan(state, self._stop_limits)
            if res.success:
                reason, message = tj.check_path(self._desc, res.plan)
                if reason:
                    return tj.PlanResult(False, reason, message)
            return res
        if self._active_goal is not key:
            return None, None
        return self._install(make_stop, key)

    def _cancel(self, goal_handle, key):
        res, start_ns = self._brake(key)
        if res is None:
            q = self._state_at(self._now_ns()).q
            return self._result(goal_handle, Move.Result.PREEMPTED, 'preempted', q, 'abort')
        note = ''
        if not res.success:
            # braking would leave the limits: finish the planned move instead
            note = f' (could not brake within the limits: {res.message}; finished the move)'
            end_ns = self._timeline[-1].end_ns
        else:
            end_ns = start_ns + int(round(res.plan.duration_s * NS))
        while self._now_ns() < end_ns and self._active_goal is key:
            time.sleep(0.005)
        q = self._state_at(self._now_ns()).q
        return self._result(goal_handle, Move.Result.CANCELED,
                            f'canceled: braked to rest{note}', q, 'canceled')

    def set_executor_priority(self):
        """SCHED_FIFO executor_priority for every other thread of this process (executor,
        DDS, logging; as if started with `chrt -f <executor_priority>`): they share the GIL and
        DDS locks with the reference thread, and a normal-priority holder preempted by the
        rest of the machine would stall it (priority inversion). Threads created later
        inherit the policy from the spinning thread. main() calls this before spinning."""
        prio = self.params.executor_priority
        refused = set_fifo_all_threads(prio)
        if refused:
            self.get_logger().warning(f'executor threads at normal priority: SCHED_FIFO '
                                      f'priority {prio} refused: {refused}')

    def destroy_node(self):
        self._stream.stop()
        stats = self._stream.stats()
        self.get_logger().info(
            f'reference stream: {stats["ticks"]} samples, {stats["late"]} late > half a '
            f'period, {stats["skipped"]} periods skipped, max lateness '
            f'{stats["max_late_s"] * 1e3:.3f} ms, {stats["slow_callbacks"]} publishes longer '
            f'than half a period (max {stats["max_callback_s"] * 1e3:.3f} ms)')
        self._action.destroy()
        return super().destroy_node()


@node_main
def main(args=None):
    rclpy.init(args=args)
    node = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        node = TrajectoryNode()
        executor.add_node(node)
        node.set_executor_priority()   # before spin: the executor's threads inherit it
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
