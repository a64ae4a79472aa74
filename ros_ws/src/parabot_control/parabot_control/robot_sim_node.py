"""
robot_sim_node: a simulated parabot arm publishing /joint_states.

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
  dynamic    parabot_model.simulation.Simulator, the closed loop of the arm:
             tau = sat(tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd)), saturated at the drives'
             peak torque (design.drives.<joint>.peak_torque_nm of the robot config), held
             over each step of integration_dt_s (<= 1 ms) while Runge-Kutta 4 integrates
             robot.forward_dynamics (closed loop, rotor inertia and friction); several steps
             per publish period, up to the wall-clock time of the tick (at most 1000: then
             time is dropped, with a warning). A reference first advances the simulation to
             its stamp under the previous one (references queued while the process was not
             scheduled act at their own times). q_ref, qd_ref: the last reference,
             extrapolated (forward or back) to each step with its velocity and acceleration
             from its header stamp (by at most max_extrapolation_s: a late or jittery stream
             is bridged without lag). A reference outside the joint limits, or beyond 50 x
             the velocity or acceleration limits (command_limits.validate_reference), is
             dropped with a warning naming the field and the value.
             tau_ff of joints 1, 2, 5: the latest /parabot/feedforward (zero when none arrived
             for feedforward_timeout_s). joint4 (wrist roll): /parabot/feedforward does not
             carry it, so the sim computes it from the reference with robot.motor_torques
             (wrist_feedforward: true, default) or leaves it to the PD (false).
Plant and measurement (the identification's "real arm", make identify):
  plant_config  a robot YAML whose dynamics the dynamic mode integrates ('' = robot_config:
                the model is the plant); robot_config stays the controller's model (limits,
                saturation, the joint4 feedforward). E.g. config/plant_example.yaml.
  effort_noise_nm, position_noise_rad, velocity_noise_rad_s  standard deviations of Gaussian
                noise added to the published motor effort, position and velocity (passive
                joints from the noisy motor angles); the state integrated is not touched.
                noise_seed seeds it (reproducible runs). Defaults 0: exact measurements.
  publish_every_period  (dynamic) a tick that comes late publishes every period it integrates
                at its own stamp, not only the last state (default false).
Both modes start at the robot config's home configuration, at rest. /joint_states is stamped
with the simulation time of the state (dynamic) or the publish time (kinematic).
Scheduling: realtime_priority > 0 (10 in config/robot_sim_node.yaml) puts the spinning thread
at SCHED_FIFO, so that the wall-clock simulation keeps 250 Hz and takes its
reference on time on a loaded machine (refused: a warning, normal scheduling). A bad parameter
stops the node at start with one line naming it, its value and what is allowed (exit status 2).
"""

from dataclasses import dataclass

import numpy as np
from parabot_model.description import ALL_JOINTS, MOTOR_JOINTS
from parabot_model.simulation import FEEDFORWARD_JOINTS, INTEGRATION_DT_RANGE_S, \
    MAX_EXTRAPOLATION_RANGE_S, SimulationParams, Simulator
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from .conversions import MotorReferenceReader, time_to_ns
from .node_util import declare, joint_angle_map, load_node_robot, node_main, refuse, \
    robot_config_parameter, set_realtime_priority, spin_node, stream_qos, \
    warn_if_slow_dynamics

NODE = 'robot_sim_node'
MODES = ('kinematic', 'dynamic')
# index in the seven joints joint1..joint7 of each motor-vector entry
MOTOR_IN_ALL = tuple(ALL_JOINTS.index(j) for j in MOTOR_JOINTS)
MAX_SUBSTEPS = 1000           # a tick integrates at most this many steps (then drops time)
DEFAULTS = SimulationParams()


@dataclass(frozen=True)
class RobotSimParams:
    robot_config: str
    mode: str
    rate_hz: float
    realtime_priority: int
    simulation: SimulationParams
    plant_config: str = ''
    effort_noise_nm: float = 0.0
    position_noise_rad: float = 0.0
    velocity_noise_rad_s: float = 0.0
    noise_seed: int = 0
    publish_every_period: bool = False


def _build_model(robot):
    """Build the forward dynamic model now, not on the first tick."""
    robot.forward_dynamics(np.asarray(robot.home, dtype=float), np.zeros(4), np.zeros(4))


class RobotSimNode(Node):

    def __init__(self, **kwargs):
        super().__init__(NODE, **kwargs)
        mode = declare(self, 'mode', 'kinematic',
                       "'kinematic' (follow /parabot/reference exactly) or 'dynamic' "
                       '(integrate the forward dynamics under feedforward + PD torques)',
                       read_only=True)
        if mode not in MODES:
            refuse(NODE, 'mode', mode, "'kinematic' or 'dynamic'")
        robot_config = robot_config_parameter(self)
        rate_hz = declare(self, 'rate_hz', 250.0, 'Publish rate of /joint_states (Hz)',
                          read_only=True, low=1.0, high=2000.0)
        motor_order = ', '.join(MOTOR_JOINTS)
        simulation = SimulationParams(
            integration_dt_s=declare(
                self, 'integration_dt_s', DEFAULTS.integration_dt_s,
                'dynamic mode: fixed integration step (s), at most 1 ms (>= 1 kHz)',
                read_only=True, low=INTEGRATION_DT_RANGE_S[0], high=INTEGRATION_DT_RANGE_S[1]),
            kp_nm_rad=tuple(declare(
                self, 'kp_nm_rad', list(DEFAULTS.kp_nm_rad),
                f'dynamic mode: PD stiffness (N.m/rad), motor order {motor_order}',
                read_only=True)),
            kd_nm_s_rad=tuple(declare(
                self, 'kd_nm_s_rad', list(DEFAULTS.kd_nm_s_rad),
                f'dynamic mode: PD damping (N.m.s/rad), motor order {motor_order}',
                read_only=True)),
            wrist_feedforward=declare(
                self, 'wrist_feedforward', DEFAULTS.wrist_feedforward,
                'joint4 feedforward computed in the sim from the reference (robot.motor_torques)'
                '; false: the PD alone drives the wrist roll', read_only=True),
            feedforward_timeout_s=declare(
                self, 'feedforward_timeout_s', DEFAULTS.feedforward_timeout_s,
                'dynamic mode: a /parabot/feedforward older than this (s, receive time) counts '
                'as none (zero)', low=0.0, high=3600.0),
            max_extrapolation_s=declare(
                self, 'max_extrapolation_s', DEFAULTS.max_extrapolation_s,
                'dynamic mode: the reference is extrapolated from its stamp with its velocity '
                'and acceleration by at most this (s), forward or back (0 = held as is)',
                low=MAX_EXTRAPOLATION_RANGE_S[0], high=MAX_EXTRAPOLATION_RANGE_S[1]))
        bad = simulation.violation()
        if bad:
            name, value, allowed = bad
            refuse(NODE, name, list(value) if isinstance(value, tuple) else value, allowed)
        realtime_priority = declare(
            self, 'realtime_priority', 0,
            'SCHED_FIFO priority (1..99) of the thread that spins this node, so that the '
            'wall-clock simulation keeps its rate on a loaded machine; 0 = normal '
            'scheduling. Refused (no CAP_SYS_NICE / rtprio limit): a warning, normal '
            'scheduling', read_only=True, low=0, high=99)
        plant_config = declare(
            self, 'plant_config', '',
            "Robot YAML whose dynamics the dynamic mode integrates ('' = robot_config)",
            read_only=True)
        noise = [declare(self, name, 0.0, text, read_only=True, low=0.0, high=high)
                 for name, text, high in (
                     ('effort_noise_nm', 'Std deviation of the noise on the published motor '
                      'effort, N.m (0 = exact)', 10.0),
                     ('position_noise_rad', 'Std deviation of the noise on the published '
                      'positions, rad (0 = exact)', 0.1),
                     ('velocity_noise_rad_s', 'Std deviation of the noise on the published '
                      'velocities, rad/s (0 = exact)', 1.0))]
        noise_seed = declare(self, 'noise_seed', 0, 'Seed of the measurement noise',
                             read_only=True, low=0, high=2**31 - 1)
        every = declare(self, 'publish_every_period', False,
                        'dynamic mode: a late tick publishes every period it integrates, each '
                        'at its own stamp (a complete record for the identification), instead '
                        'of the last state only', read_only=True)
        self.params = p = RobotSimParams(robot_config, mode, rate_hz, realtime_priority,
                                         simulation, plant_config, *noise, noise_seed, every)
        self.mode = mode
        self.realtime_error = set_realtime_priority(self, realtime_priority)
        self.robot = load_node_robot(NODE, robot_config, _build_model)
        warn_if_slow_dynamics(self, self.robot)
        # all seven joint angles theta = theta0 + G q (the loop closure is affine)
        self.theta0, self.G = joint_angle_map(self.robot)
        self.plant = self.robot
        if p.plant_config:
            self.plant = load_node_robot(NODE + ': plant_config', p.plant_config, _build_model)
            warn_if_slow_dynamics(self, self.plant)
        self._noise = np.array([p.position_noise_rad, p.velocity_noise_rad_s,
                                p.effort_noise_nm])
        self._rng = np.random.default_rng(p.noise_seed)
        self.sim = Simulator(self.robot, p.simulation, t_ns=self.get_clock().now().nanoseconds,
                             plant=self.plant)
        self._reader = MotorReferenceReader('reference')
        self._published_ns = None
        self._msg = JointState(name=list(ALL_JOINTS))
        self._lag_s = 0.0
        qos = QoSProfile(depth=10)
        self._pub = self.create_publisher(JointState, '/joint_states', stream_qos())
        self._ref_sub = self.create_subscription(JointTrajectory, '/parabot/reference',
                                                 self._on_reference, qos)
        self._ff_sub = self.create_subscription(JointState, '/parabot/feedforward',
                                                self._on_feedforward, qos)
        self._timer = self.create_timer(1.0 / p.rate_hz, self._on_timer)
        self.get_logger().info(
            f'robot_sim_node ready: mode {p.mode}, {p.rate_hz:g} Hz'
            + (f', integration step {simulation.integration_dt_s * 1e3:g} ms (RK4)'
               if p.mode == 'dynamic' else '')
            + (f', SCHED_FIFO {p.realtime_priority}'
               if p.realtime_priority > 0 and not self.realtime_error else '')
            + f' (robot {p.robot_config}'
            + (f', plant {p.plant_config}' if p.plant_config else '')
            + (f', noise q {p.position_noise_rad:g} rad qd {p.velocity_noise_rad_s:g} rad/s '
               f'effort {p.effort_noise_nm:g} N.m' if self._noise.any() else '') + ')')

    # ------------------------------------------------------------------ inputs
    def _on_reference(self, msg):
        try:
            q, qd, qdd, reason = self._reader.read(msg)
            if not reason:
                stamp_ns = time_to_ns(msg.header.stamp)
                if self.mode == 'dynamic':
                    # the previous reference holds until this one's sample time: integrate up
                    # to it first, so that references queued while this process was not
                    # scheduled still act at their own times (never beyond the wall clock)
                    self._advance(min(stamp_ns, self.get_clock().now().nanoseconds))
                reason = self.sim.set_reference(q, qd, qdd, stamp_ns,
                                                self._reader.vector_fields)
            if reason:
                self.get_logger().warning(f'dropped reference: {reason}',
                                          throttle_duration_sec=1.0)
            elif self.mode == 'kinematic':
                self.sim.follow(self.get_clock().now().nanoseconds)
        except Exception as exc:  # an exception escaping a callback would stop the node
            self.get_logger().error(f'reference: {exc!r}', throttle_duration_sec=1.0)

    def _on_feedforward(self, msg):
        try:
            if len(msg.name) != len(msg.effort):
                reason = (f'name has {len(msg.name)} entries but effort has '
                          f'{len(msg.effort)}')
            else:
                values = dict(zip(msg.name, msg.effort))
                missing = [j for j in FEEDFORWARD_JOINTS if j not in values]
                reason = (f'missing {", ".join(missing)} (needs {FEEDFORWARD_JOINTS})'
                          if missing else self.sim.set_feedforward(
                              [values[j] for j in FEEDFORWARD_JOINTS],
                              self.get_clock().now().nanoseconds))
            if reason:
                self.get_logger().warning(f'dropped feedforward: {reason}',
                                          throttle_duration_sec=1.0)
        except Exception as exc:
            self.get_logger().error(f'feedforward: {exc!r}', throttle_duration_sec=1.0)

    # ------------------------------------------------------------------ simulation
    def _on_timer(self):
        try:
            now_ns = self.get_clock().now().nanoseconds
            if self.mode == 'dynamic':
                self._advance(now_ns)
            else:
                self.sim.follow(now_ns)
            if self.sim.t_ns != self._published_ns:
                self._publish()
        except Exception as exc:
            self.get_logger().error(f'simulation step failed: {exc!r}',
                                    throttle_duration_sec=1.0)

    def _advance(self, t_ns):
        if self.params.publish_every_period:
            # a late tick (the process was not scheduled): the states it integrates are
            # published one period apart, each at its own stamp, instead of the last one only
            period_ns = int(round(1e9 / self.params.rate_hz))
            while self._published_ns is not None and \
                    self._published_ns + 2 * period_ns <= t_ns:
                self._advance_to(self._published_ns + period_ns)
                self._publish()
        self._advance_to(t_ns)

    def _advance_to(self, t_ns):
        report = self.sim.advance_to(t_ns, max_steps=MAX_SUBSTEPS)
        if report.dropped_s:    # could not keep up (or the process was stopped)
            self._lag_s += report.dropped_s
            self.get_logger().warning(
                f'simulation behind the wall clock: dropped {self._lag_s:.3f} s so far',
                throttle_duration_sec=5.0)
        if report.diverged:
            self.get_logger().error('simulation diverged (non-finite state): reset to the '
                                    'reference at rest', throttle_duration_sec=1.0)

    def _publish(self):
        sim, msg = self.sim, self._msg
        self._published_ns = sim.t_ns
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(sim.t_ns, 1_000_000_000)
        q, qd, tau = sim.q, sim.qd, sim.tau
        if self._noise.any():
            dq, dqd, dtau = self._rng.normal(size=(3, 4)) * self._noise[:, None]
            q, qd, tau = q + dq, qd + dqd, tau + dtau
        msg.position = (self.theta0 + self.G @ q).tolist()
        msg.velocity = (self.G @ qd).tolist()
        effort = [0.0] * 7
        for i, k in enumerate(MOTOR_IN_ALL):
            effort[k] = float(tau[i])
        msg.effort = effort
        self._pub.publish(msg)


@node_main
def main(args=None):
    spin_node(RobotSimNode, args)


if __name__ == '__main__':
    main()
