"""robot_sim_node: a simulated parabot arm publishing /joint_states.

Topics (defaults, remappable):
  pub /joint_states          sensor_msgs/JointState: all seven joints joint1..joint7, positions
                             (rad) and velocities (rad/s) (passive joints from the loop
                             closure), effort = the motor torque applied (N.m) at joint1,
                             joint2, joint5, joint4 and 0.0 at the passive joints 3, 6, 7 (they
                             have no actuator; 0 rather than NaN so that plots and
                             robot_state_publisher take the message as is)
  sub /parabot/reference     trajectory_msgs/JointTrajectory, one point, motor joints by name
  sub /parabot/feedforward   sensor_msgs/JointState: joint1, joint2, joint5 efforts (N.m), from
                             dynamics_node

Modes (parameter `mode`, fixed at start):
  kinematic  the state is the last reference (q, qd) exactly; effort = the feedforward torques
             (latest /parabot/feedforward, joint4 as below), what an ideal drive would apply.
  dynamic    qdd = robot.forward_dynamics(q, qd, tau) (closed loop, rotor inertia and friction)
             integrated by semi-implicit Euler at integration_dt_s (<= 1 ms, several substeps
             per publish period, up to the wall-clock time of the tick) under
             tau = sat(tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd)), saturated at the motors'
             peak torque (design.drives.<joint>.peak_torque_nm of the robot config).
             A reference first advances the simulation to its stamp under the previous one
             (references queued while the process was not scheduled act at their own times).
             q_ref, qd_ref: the last reference, extrapolated (forward or back) to the time of
             each substep with its velocity and acceleration from its header stamp (by at most
             max_extrapolation_s: a late or jittery stream is bridged without lag).
             tau_ff of joints 1, 2, 5: the latest /parabot/feedforward (zero when none arrived
             for feedforward_timeout_s). joint4 (wrist roll): /parabot/feedforward does not
             carry it, so the sim computes it from the reference with robot.motor_torques
             (wrist_feedforward: true, default) or leaves it to the PD (false).
Both modes start at the robot config's home configuration, at rest. /joint_states is stamped
with the simulation time of the state (dynamic) or the publish time (kinematic).
Scheduling: realtime_priority > 0 (10 in config/robot_sim_node.yaml) puts the spinning thread
at SCHED_FIFO, so that the wall-clock simulation keeps 250 Hz on a loaded machine (refused:
a warning, normal scheduling).
"""

from dataclasses import dataclass
import math

import numpy as np
from parabot_model.description import ALL_JOINTS, MOTOR_JOINTS
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .conversions import MotorReferenceReader, time_to_ns
from .node_util import declare, joint_angle_map, load_node_robot, robot_config_parameter, \
    set_realtime_priority, spin_node, warn_if_slow_dynamics

MODES = ('kinematic', 'dynamic')
FEEDFORWARD_JOINTS = ('joint1', 'joint2', 'joint5')
# index in the seven joints joint1..joint7 of each motor-vector entry
MOTOR_IN_ALL = tuple(ALL_JOINTS.index(j) for j in MOTOR_JOINTS)
MAX_SUBSTEPS = 1000           # a tick integrates at most this many steps (then drops time)


@dataclass(frozen=True)
class RobotSimParams:
    robot_config: str
    mode: str
    rate_hz: float
    integration_dt_s: float
    kp_nm_rad: tuple
    kd_nm_s_rad: tuple
    wrist_feedforward: bool
    feedforward_timeout_s: float
    max_extrapolation_s: float
    realtime_priority: int


def _vector4(node, name, value):
    v = tuple(float(x) for x in value)
    if len(v) != 4 or not all(math.isfinite(x) and x >= 0.0 for x in v):
        raise SystemExit(f'robot_sim_node: parameter {name}: expected 4 finite values >= 0 in '
                         f'motor order {MOTOR_JOINTS}, got {list(value)!r}')
    return v


def _build_model(robot):
    """Build the forward dynamic model now, not on the first tick."""
    robot.forward_dynamics(np.asarray(robot.home, dtype=float), np.zeros(4), np.zeros(4))


class RobotSimNode(Node):

    def __init__(self, **kwargs):
        super().__init__('robot_sim_node', **kwargs)
        mode = declare(self, 'mode', 'kinematic',
                       "'kinematic' (follow /parabot/reference exactly) or 'dynamic' "
                       '(integrate the forward dynamics under feedforward + PD torques)',
                       read_only=True)
        if mode not in MODES:
            raise SystemExit(f"robot_sim_node: parameter mode: {mode!r} is not 'kinematic' "
                             f"or 'dynamic'")
        self.params = RobotSimParams(
            robot_config=robot_config_parameter(self),
            mode=mode,
            rate_hz=declare(self, 'rate_hz', 250.0, 'Publish rate of /joint_states (Hz)',
                            read_only=True, low=1.0, high=2000.0),
            integration_dt_s=declare(
                self, 'integration_dt_s', 0.001,
                'dynamic mode: fixed integration step (s), at most 1 ms (>= 1 kHz)',
                read_only=True, low=1e-5, high=1e-3),
            kp_nm_rad=_vector4(self, 'kp_nm_rad', declare(
                self, 'kp_nm_rad', [400.0, 400.0, 400.0, 100.0],
                'dynamic mode: PD stiffness (N.m/rad), motor order joint1, joint2, joint5, '
                'joint4', read_only=True)),
            kd_nm_s_rad=_vector4(self, 'kd_nm_s_rad', declare(
                self, 'kd_nm_s_rad', [16.0, 16.0, 16.0, 2.5],
                'dynamic mode: PD damping (N.m.s/rad), motor order joint1, joint2, joint5, '
                'joint4', read_only=True)),
            wrist_feedforward=declare(
                self, 'wrist_feedforward', True,
                'joint4 feedforward computed in the sim from the reference (robot.motor_torques)'
                '; false: the PD alone drives the wrist roll', read_only=True),
            feedforward_timeout_s=declare(
                self, 'feedforward_timeout_s', 0.1,
                'dynamic mode: a /parabot/feedforward older than this (s, receive time) counts '
                'as none (zero)', low=0.0),
            max_extrapolation_s=declare(
                self, 'max_extrapolation_s', 0.02,
                'dynamic mode: the reference is extrapolated from its stamp with its velocity '
                'and acceleration by at most this (s), forward or back (0 = held as is)',
                low=0.0, high=1.0),
            realtime_priority=declare(
                self, 'realtime_priority', 0,
                'SCHED_FIFO priority (1..99) of the thread that spins this node, so that the '
                'wall-clock simulation keeps its rate on a loaded machine; 0 = normal '
                'scheduling. Refused (no CAP_SYS_NICE / rtprio limit): a warning, normal '
                'scheduling', read_only=True))
        p = self.params
        self.realtime_error = set_realtime_priority(self, p.realtime_priority)
        self.robot = load_node_robot('robot_sim_node', p.robot_config, _build_model)
        warn_if_slow_dynamics(self, self.robot)
        self.peak_torque_nm = np.asarray(
            self.robot.inertial_model.drive_vector('peak_torque_nm'), dtype=float)
        # all seven joint angles theta = theta0 + G q (the loop closure is affine)
        self.theta0, self.G = joint_angle_map(self.robot)
        self.q = np.asarray(self.robot.home, dtype=float).copy()
        self.qd = np.zeros(4)
        self.tau = np.zeros(4)              # applied (dynamic) or feedforward (kinematic)
        self.kp = np.array(p.kp_nm_rad)
        self.kd = np.array(p.kd_nm_s_rad)
        # the reference: home at rest until one arrives
        self.q_ref = self.q.copy()
        self.qd_ref = np.zeros(4)
        self.qdd_ref = np.zeros(4)
        self.ref_stamp_ns = None
        self.tau_ff = np.zeros(4)           # joints 1, 2, 5 from the topic; joint4 computed
        self.ff_rx_ns = None
        self._reader = MotorReferenceReader('reference')
        self._period_ns = int(round(1e9 / p.rate_hz))
        self._dt_ns = int(round(p.integration_dt_s * 1e9))
        self._t_ns = self.get_clock().now().nanoseconds     # simulation time of the state
        self._msg = JointState(name=list(ALL_JOINTS))
        self._lag_ns = 0
        qos = QoSProfile(depth=10)
        self._pub = self.create_publisher(JointState, '/joint_states', qos)
        self._ref_sub = self.create_subscription(JointTrajectory, '/parabot/reference',
                                                 self._on_reference, qos)
        self._ff_sub = self.create_subscription(JointState, '/parabot/feedforward',
                                                self._on_feedforward, qos)
        self._timer = self.create_timer(1.0 / p.rate_hz, self._on_timer)
        self.get_logger().info(
            f'robot_sim_node ready: mode {p.mode}, {p.rate_hz:g} Hz'
            + (f', integration step {p.integration_dt_s * 1e3:g} ms' if p.mode == 'dynamic'
               else '')
            + (f', SCHED_FIFO {p.realtime_priority}'
               if p.realtime_priority > 0 and not self.realtime_error else '')
            + f' (robot {p.robot_config})')

    # ------------------------------------------------------------------ inputs
    def _on_reference(self, msg):
        try:
            q, qd, qdd, reason = self._reader.read(msg)
            if reason:
                self.get_logger().warning(f'dropped reference: {reason}',
                                          throttle_duration_sec=1.0)
                return
            stamp_ns = time_to_ns(msg.header.stamp)
            if self.params.mode == 'dynamic':
                # the previous reference holds until this one's sample time: integrate up to
                # it first, so that references queued while this process was not scheduled
                # still act at their own times (never beyond the wall clock)
                self._integrate_to(min(stamp_ns, self.get_clock().now().nanoseconds))
            self.q_ref, self.qd_ref, self.qdd_ref = q, qd, qdd
            self.ref_stamp_ns = stamp_ns
            if self.params.wrist_feedforward:
                self.tau_ff[3] = float(self.robot.motor_torques(q, qd, qdd)[3])
            if self.params.mode == 'kinematic':
                self.q, self.qd = q.copy(), qd.copy()
        except Exception as exc:  # an exception escaping a callback would stop the node
            self.get_logger().error(f'reference: {exc!r}', throttle_duration_sec=1.0)

    def _on_feedforward(self, msg):
        try:
            if len(msg.name) != len(msg.effort):
                self.get_logger().warning(
                    f'dropped feedforward: name has {len(msg.name)} entries but effort has '
                    f'{len(msg.effort)}', throttle_duration_sec=1.0)
                return
            values = dict(zip(msg.name, msg.effort))
            ff = [values.get(j) for j in FEEDFORWARD_JOINTS]
            if any(v is None or not math.isfinite(v) for v in ff):
                self.get_logger().warning(
                    f'dropped feedforward: needs finite efforts for {FEEDFORWARD_JOINTS}, got '
                    f'{values!r}', throttle_duration_sec=1.0)
                return
            self.tau_ff[0], self.tau_ff[1], self.tau_ff[2] = ff
            self.ff_rx_ns = self.get_clock().now().nanoseconds
        except Exception as exc:
            self.get_logger().error(f'feedforward: {exc!r}', throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ simulation
    def _on_timer(self):
        try:
            now_ns = self.get_clock().now().nanoseconds
            if self.params.mode == 'dynamic':
                self._integrate_to(now_ns)
            else:
                self._t_ns = now_ns
                self.tau = self._feedforward(now_ns)
            self._publish()
        except Exception as exc:
            self.get_logger().error(f'simulation step failed: {exc!r}',
                                    throttle_duration_sec=1.0)

    def _feedforward(self, now_ns):
        tau = self.tau_ff.copy()
        stale = (self.ff_rx_ns is None
                 or now_ns - self.ff_rx_ns > self.params.feedforward_timeout_s * 1e9)
        if stale:
            tau[:3] = 0.0
        return tau

    def _integrate_to(self, now_ns):
        dt_ns = self._dt_ns
        n = (now_ns - self._t_ns) // dt_ns
        if n <= 0:
            return
        if n > MAX_SUBSTEPS:     # could not keep up (or the process was stopped): drop time
            self._lag_ns += (n - MAX_SUBSTEPS) * dt_ns
            self.get_logger().warning(
                f'simulation behind the wall clock: dropped {self._lag_ns * 1e-9:.3f} s so far',
                throttle_duration_sec=5.0)
            self._t_ns += (n - MAX_SUBSTEPS) * dt_ns
            n = MAX_SUBSTEPS
        dt = dt_ns * 1e-9
        tau_ff = self._feedforward(now_ns)
        robot, kp, kd, peak = self.robot, self.kp, self.kd, self.peak_torque_nm
        q, qd = self.q, self.qd
        t_ns = self._t_ns
        max_extra_s = self.params.max_extrapolation_s
        for _ in range(int(n)):
            t_ns += dt_ns
            if self.ref_stamp_ns is None:
                q_ref, qd_ref = self.q_ref, self.qd_ref
            else:
                h = min(max((t_ns - self.ref_stamp_ns) * 1e-9, -max_extra_s), max_extra_s)
                qd_ref = self.qd_ref + self.qdd_ref * h
                q_ref = self.q_ref + (self.qd_ref + 0.5 * h * self.qdd_ref) * h
            tau = tau_ff + kp * (q_ref - q) + kd * (qd_ref - qd)
            np.clip(tau, -peak, peak, out=tau)
            qdd = robot.forward_dynamics(q, qd, tau)
            qd = qd + qdd * dt          # semi-implicit (symplectic) Euler
            q = q + qd * dt
        if not (np.isfinite(q).all() and np.isfinite(qd).all()):
            self.get_logger().error('simulation diverged (non-finite state): reset to the '
                                    'reference at rest', throttle_duration_sec=1.0)
            q, qd = self.q_ref.copy(), np.zeros(4)
        self.q, self.qd, self.tau = q, qd, tau
        self._t_ns = t_ns

    def _publish(self):
        msg = self._msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(self._t_ns, 1_000_000_000)
        msg.position = (self.theta0 + self.G @ self.q).tolist()
        msg.velocity = (self.G @ self.qd).tolist()
        effort = [0.0] * 7
        for i, k in enumerate(MOTOR_IN_ALL):
            effort[k] = float(self.tau[i])
        msg.effort = effort
        self._pub.publish(msg)


def main(args=None):
    spin_node(RobotSimNode, args)


if __name__ == '__main__':
    main()
