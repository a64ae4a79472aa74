"""
dynamics_node: computed-torque feedforward of the parabot arm's motors from the reference.

Topics (defaults, remappable):
  sub /parabot/reference  trajectory_msgs/JointTrajectory, one point: q, qd, qdd of the motor
                          joints, by name
  pub /parabot/feedforward  sensor_msgs/JointState: joint1, joint2, joint5; effort = torque
                          (N.m at the joint); header stamp copied from the reference
  pub /effort_controller/commands  std_msgs/Float64MultiArray: the same torques, same order
                          (parameter effort_command_topic)
  pub /diagnostics        diagnostic_msgs/DiagnosticArray, every diagnostics_period_s and when
                          a status gets worse

The torques are robot.motor_torques(q, qd, qdd) (inverse dynamics of the closed loop, rotor
inertia and friction included), clamped to each drive's peak torque
(design.drives.<joint>.peak_torque_nm): what the motors must give to follow the reference, never
more than a drive has. A reference outside the joint limits or the parallelogram range, or with
a velocity or acceleration beyond 50 x its limit (parabot_model.command_limits), gets no
command at all. Diagnostic statuses (hardware_id 'parabot'):
  'dynamics_node: motor torque'     WARN when a motor torque exceeds its drive's peak torque:
                                    joints 1, 2, 5 published clamped to it ("clamped"), joint4
                                    (not published here) reported
  'dynamics_node: singularity'      WARN when robot.singularity_measure(q) < singularity_threshold
  'dynamics_node: reference stream' WARN when a reference arrives more than late_periods
                                    expected periods after its stamp; STALE when none arrived
                                    for more than stale_periods periods (or none yet)
  'dynamics_node: reference input'  ERROR when a reference was dropped, malformed or out of
                                    range (names the field and the value); no command for it
A WARN/ERROR holds for the report window in which it happened (the worst case of the window);
a worse level (or a stream back from STALE) is reported at once, a recovery with the next
periodic report.
Scheduling: realtime_priority > 0 (10 in config/dynamics_node.yaml) puts the spinning thread
at SCHED_FIFO: next to the SCHED_FIFO trajectory_node and robot_sim_node a
normal-priority dynamics_node is starved on a loaded machine and drops references.
"""

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from parabot_model.command_limits import peak_torques, saturate, saturation_message, \
    validate_reference
from parabot_model.description import MOTOR_JOINTS
from parabot_model.simulation import FEEDFORWARD_JOINTS
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from .conversions import MotorReferenceReader, time_to_ns
from .node_util import declare, load_node_robot, node_main, robot_config_parameter, \
    set_realtime_priority, spin_node, stream_qos, warn_if_slow_dynamics

FF_INDEX = tuple(MOTOR_JOINTS.index(j) for j in FEEDFORWARD_JOINTS)
OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                          DiagnosticStatus.STALE)
NAME_TORQUE = 'dynamics_node: motor torque'
NAME_SINGULARITY = 'dynamics_node: singularity'
NAME_STREAM = 'dynamics_node: reference stream'
NAME_INPUT = 'dynamics_node: reference input'
CHECK_PERIOD_S = 0.05   # staleness check (publishes only on a level change)


@dataclass(frozen=True)
class DynamicsNodeParams:
    robot_config: str
    effort_command_topic: str
    singularity_threshold: float
    expected_period_s: float
    late_periods: float
    stale_periods: float
    diagnostics_period_s: float
    realtime_priority: int


class _Window:
    """What happened since the last diagnostics report (worst cases)."""

    def __init__(self):
        self.count = 0
        self.peak_abs_tau = np.zeros(4)
        self.over_limit = ''        # first over-peak message of the window
        self.min_measure = float('inf')
        self.near_singular = ''
        self.max_delay_s = 0.0
        self.late = ''
        self.dropped = 0
        self.bad_input = ''


def _build_models(robot):
    """Build the dynamic model and the singularity measure now, not on the first reference."""
    home = np.asarray(robot.home, dtype=float)
    robot.motor_torques(home, np.zeros(4), np.zeros(4))
    robot.singularity_measure(home)


class DynamicsNode(Node):

    def __init__(self, **kwargs):
        super().__init__('dynamics_node', **kwargs)
        self.params = DynamicsNodeParams(
            robot_config=robot_config_parameter(self),
            effort_command_topic=declare(
                self, 'effort_command_topic', '/effort_controller/commands',
                'std_msgs/Float64MultiArray topic of a ros2_control effort controller: the '
                'feedforward torques (N.m) of joint1, joint2, joint5 in that order',
                read_only=True),
            singularity_threshold=declare(
                self, 'singularity_threshold', 0.05,
                'WARN when robot.singularity_measure(q) (|det J_p| / (d2 L (d2 + L)), '
                'dimensionless, 0 = singular) of the reference falls below this',
                low=0.0, high=1.0),
            expected_period_s=declare(
                self, 'expected_period_s', 0.004,
                'Expected period of /parabot/reference (s); 0.004 = 250 Hz', low=1e-5,
                high=10.0),
            late_periods=declare(
                self, 'late_periods', 2.0,
                'WARN when a reference arrives more than this many expected periods after its '
                'header stamp', low=0.0),
            stale_periods=declare(
                self, 'stale_periods', 25.0,
                'STALE when no reference arrived for more than this many expected periods',
                low=1.0),
            diagnostics_period_s=declare(
                self, 'diagnostics_period_s', 1.0,
                'Period of the /diagnostics report (s); a level change is reported at once',
                low=0.05, high=60.0),
            realtime_priority=declare(
                self, 'realtime_priority', 0,
                'SCHED_FIFO priority (1..99) of the thread that spins this node (the '
                'feedforward path); 0 = normal scheduling. Refused: a warning, normal '
                'scheduling', read_only=True, low=0, high=99))
        p = self.params
        self.realtime_error = set_realtime_priority(self, p.realtime_priority)
        self.robot = load_node_robot('dynamics_node', p.robot_config, _build_models)
        warn_if_slow_dynamics(self, self.robot)
        self.peak_torque_nm = peak_torques(self.robot)
        self._ff_peak_nm = [float(self.peak_torque_nm[i]) for i in FF_INDEX]
        self._reader = MotorReferenceReader('reference')
        self._late_ns = int(p.late_periods * p.expected_period_s * 1e9)
        self._stale_ns = int(p.stale_periods * p.expected_period_s * 1e9)
        self._window = _Window()
        self._levels = {}                 # status name -> last published level
        self._last_rx_ns = None
        self._received = 0
        self._last_report_ns = 0
        # preallocated output messages (publish() serialises them at once)
        self._ff_msg = JointState(name=list(FEEDFORWARD_JOINTS))
        self._cmd_msg = Float64MultiArray()
        qos = QoSProfile(depth=10)
        self._ff_pub = self.create_publisher(JointState, '/parabot/feedforward', stream_qos())
        self._cmd_pub = self.create_publisher(Float64MultiArray, p.effort_command_topic, qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        self._ref_sub = self.create_subscription(JointTrajectory, '/parabot/reference',
                                                 self._on_reference, qos)
        self._check_timer = self.create_timer(CHECK_PERIOD_S, self._on_check_timer)
        self.get_logger().info(
            f'dynamics_node ready (robot {p.robot_config}, commands on '
            f'{p.effort_command_topic})')

    # ------------------------------------------------------------------ the hot path
    def _on_reference(self, msg):
        try:
            q, qd, qdd, reason = self._reader.read(msg)
            if not reason:
                reason = validate_reference(self.robot.description, q, qd, qdd,
                                            self._reader.vector_fields)
            if reason:
                self._on_bad_reference(reason)
                return
            tau = self.robot.motor_torques(q, qd, qdd)
            t = tau.tolist()
            ff = saturate([t[i] for i in FF_INDEX], self._ff_peak_nm)
            self._ff_msg.header.stamp = msg.header.stamp
            self._ff_msg.effort = ff
            self._ff_pub.publish(self._ff_msg)
            self._cmd_msg.data = ff
            self._cmd_pub.publish(self._cmd_msg)
            self._account(msg, q, tau)
        except Exception as exc:  # an exception escaping a callback would stop the node
            self._on_bad_reference(f'internal error: {exc!r}')

    def _account(self, msg, q, tau):
        """Bookkeeping for the diagnostics, after the feedforward is out."""
        now_ns = self.get_clock().now().nanoseconds
        w = self._window
        w.count += 1
        self._received += 1
        self._last_rx_ns = now_ns
        abs_tau = np.abs(tau)
        np.maximum(w.peak_abs_tau, abs_tau, out=w.peak_abs_tau)
        changed = False
        if not w.over_limit and (abs_tau > self.peak_torque_nm).any():
            over = saturation_message(tau, self.peak_torque_nm)
            w.over_limit = over + (': clamped' if over.split()[0] in FEEDFORWARD_JOINTS
                                   else ' (not commanded here)')
            changed = self._worse(NAME_TORQUE, WARN)
        measure = self.robot.singularity_measure(q)
        if measure < w.min_measure:
            w.min_measure = measure
            if not w.near_singular and measure < self.params.singularity_threshold:
                w.near_singular = (f'singularity measure {measure:.4f} below '
                                   f'{self.params.singularity_threshold:.4f} at q = '
                                   f'{np.array2string(q, precision=4)} rad')
                changed = changed or self._worse(NAME_SINGULARITY, WARN)
        delay_s = (now_ns - time_to_ns(msg.header.stamp)) * 1e-9
        if delay_s > w.max_delay_s:
            w.max_delay_s = delay_s
            if not w.late and delay_s * 1e9 > self._late_ns:
                w.late = (f'reference arrived {delay_s * 1e3:.2f} ms after its stamp (more '
                          f'than {self.params.late_periods:g} periods of '
                          f'{self.params.expected_period_s * 1e3:g} ms)')
        if changed or self._worse(NAME_STREAM, self._stream_status(now_ns)[0]):
            self._report(now_ns)

    def _on_bad_reference(self, reason):
        w = self._window
        w.dropped += 1
        if not w.bad_input:
            w.bad_input = f'dropped reference: {reason}'
        self.get_logger().warning(f'dropped reference: {reason}', throttle_duration_sec=1.0)
        if self._worse(NAME_INPUT, ERROR):
            self._report(self.get_clock().now().nanoseconds)

    # ------------------------------------------------------------------ diagnostics
    def _on_check_timer(self):
        try:
            now_ns = self.get_clock().now().nanoseconds
            due = now_ns - self._last_report_ns >= self.params.diagnostics_period_s * 1e9
            if due or self._worse(NAME_STREAM, self._stream_status(now_ns)[0]):
                self._report(now_ns)
        except Exception as exc:
            self.get_logger().error(f'diagnostics failed: {exc!r}', throttle_duration_sec=5.0)

    def _worse(self, name, level) -> bool:
        """
        Return whether the status of `name` at `level` is reported at once.

        Report at once: a first status, a worse level, or a stream back from STALE; a
        recovery from WARN/ERROR waits for the periodic report (the window's worst case).
        """
        old = self._levels.get(name)
        return old is None or level > old or (old == STALE and level != STALE)

    def _stream_status(self, now_ns):
        w = self._window
        if self._last_rx_ns is None:
            return STALE, 'no reference received yet'
        age_ns = now_ns - self._last_rx_ns
        if age_ns > self._stale_ns:
            return STALE, (f'no reference for {age_ns * 1e-9:.3f} s (more than '
                           f'{self.params.stale_periods:g} periods of '
                           f'{self.params.expected_period_s * 1e3:g} ms)')
        if w.late:
            return WARN, w.late
        return OK, 'streaming'

    def _report(self, now_ns):
        w = self._window
        stream_level, stream_msg = self._stream_status(now_ns)
        dt_s = max((now_ns - self._last_report_ns) * 1e-9, 1e-9)
        peak = {j: f'{v:.4f}' for j, v in zip(MOTOR_JOINTS, w.peak_abs_tau)}
        statuses = [
            self._status(NAME_TORQUE, WARN if w.over_limit else OK,
                         w.over_limit or 'within the motor limits',
                         [(f'peak |tau| {j} (N.m)', v) for j, v in peak.items()]
                         + [(f'limit {j} (N.m)', f'{lim:.4f}')
                            for j, lim in zip(MOTOR_JOINTS, self.peak_torque_nm)]),
            self._status(NAME_SINGULARITY, WARN if w.near_singular else OK,
                         w.near_singular or 'away from singularities',
                         [('min measure', f'{w.min_measure:.4f}' if w.count else 'n/a'),
                          ('threshold', f'{self.params.singularity_threshold:.4f}')]),
            self._status(NAME_STREAM, stream_level, stream_msg,
                         [('received in window', str(w.count)),
                          ('rate (Hz)', f'{w.count / dt_s:.1f}'),
                          ('max delay after stamp (ms)', f'{w.max_delay_s * 1e3:.3f}'),
                          ('received total', str(self._received))]),
            self._status(NAME_INPUT, ERROR if w.bad_input else OK,
                         w.bad_input or 'no malformed or out-of-range reference',
                         [('dropped in window', str(w.dropped))]),
        ]
        msg = DiagnosticArray(status=statuses)
        msg.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(msg)
        for s in statuses:
            self._levels[s.name] = s.level
        self._last_report_ns = now_ns
        self._window = _Window()

    @staticmethod
    def _status(name, level, message, values):
        return DiagnosticStatus(level=level, name=name, message=message, hardware_id='parabot',
                                values=[KeyValue(key=k, value=v) for k, v in values])


@node_main
def main(args=None):
    spin_node(DynamicsNode, args)


if __name__ == '__main__':
    main()
