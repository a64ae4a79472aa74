"""
The closed-loop simulator of the arm (what robot_sim_node runs in dynamic mode), pure.

Each fixed step of ``integration_dt_s`` of a :class:`Simulator` (a drive that computes
its torque at that rate and holds it over the step):

    q_ref, qd_ref  the reference (q, qd, qdd at its stamp) extrapolated to the step's start
                   with its velocity and acceleration, by at most max_extrapolation_s
    tau  = saturate(tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd))   at each drive's peak torque
    (q, qd) over the step: qdd = robot.forward_dynamics(q, qd, tau) (closed loop, rotor inertia,
                   friction) integrated by the classical Runge-Kutta 4 under the held tau

Runge-Kutta 4 rather than the semi-implicit Euler robot_sim_node used before: on the unforced,
frictionless arm over 10 s at 1 ms the energy error is ~1e-7 J instead of ~3 J (the
semi-implicit Euler is not symplectic with a configuration-dependent mass matrix), for four
dynamics evaluations per step instead of one (test_simulation.py, benchmarks/RESULTS.md).

tau_ff: joints 1, 2, 5 as given to :meth:`Simulator.set_feedforward` (dynamics_node's computed
torque), zero once older than feedforward_timeout_s; joint4 (not on /parabot/feedforward)
computed here from the reference with robot.motor_torques when wrist_feedforward. A reference
is range-checked (command_limits.validate_reference) before it is taken; a refused one changes
nothing. A state that turns non-finite (the integration diverged) is reset to the reference at
rest and reported. Times are integer nanoseconds on the caller's clock (a node's ROS clock, or
from 0 in a script); :func:`simulate_plan` runs a whole planned move, faster than real time.
"""

from dataclasses import dataclass, fields
import math
from typing import Optional, Tuple

import numpy as np

from .command_limits import peak_torques, REFERENCE_FIELDS, saturate, validate_reference
from .description import MOTOR_JOINTS

FEEDFORWARD_JOINTS = MOTOR_JOINTS[:3]    # joint1, joint2, joint5: what /parabot/feedforward holds
INTEGRATION_DT_RANGE_S = (1e-5, 1e-3)    # <= 1 ms: omega dt << 2 for the default gains
MAX_EXTRAPOLATION_RANGE_S = (0.0, 1.0)
FEEDFORWARD_TIMEOUT_RANGE_S = (0.0, 3600.0)
# Gains beyond these ask the whole 9 N.m peak for an error of 9 urad (Kp) or 0.9 mrad/s (Kd):
# far beyond what a 1 ms integrator resolves (explicit steps are stable for Kp dt^2 / A < 4 and
# Kd dt / A < 2, A >= 0.03 kg m^2 at the wrist: Kp < 1.2e5 N.m/rad, Kd < 60 N.m.s/rad).
KP_MAX_NM_RAD = 1e6
KD_MAX_NM_S_RAD = 1e4
MAX_SIMULATED_S = 600.0     # simulate_plan keeps every sample: 600 s at 250 Hz is ~30 MB


@dataclass(frozen=True)
class SimulationParams:
    """The simulator's settings (robot_sim_node's parameters of the same names; defaults here)."""

    kp_nm_rad: Tuple[float, float, float, float] = (400.0, 400.0, 400.0, 100.0)
    kd_nm_s_rad: Tuple[float, float, float, float] = (16.0, 16.0, 16.0, 2.5)
    integration_dt_s: float = 0.001
    max_extrapolation_s: float = 0.02
    feedforward_timeout_s: float = 0.1
    wrist_feedforward: bool = True
    include_friction: bool = True

    def violation(self) -> Optional[Tuple[str, object, str]]:
        """None when usable, else (field, value, what is allowed) of the first bad field."""
        for name, high in (('kp_nm_rad', KP_MAX_NM_RAD), ('kd_nm_s_rad', KD_MAX_NM_S_RAD)):
            value = getattr(self, name)
            allowed = f'4 numbers in [0, {high:g}] in motor order {", ".join(MOTOR_JOINTS)}'
            try:
                v = [float(x) for x in value]
            except (TypeError, ValueError):
                return name, value, allowed
            if len(v) != 4 or not all(0.0 <= x <= high for x in v):
                return name, value, allowed
        for name, (low, high) in (('integration_dt_s', INTEGRATION_DT_RANGE_S),
                                  ('max_extrapolation_s', MAX_EXTRAPOLATION_RANGE_S),
                                  ('feedforward_timeout_s', FEEDFORWARD_TIMEOUT_RANGE_S)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not low <= value <= high:
                return name, value, f'a number in [{low:g}, {high:g}] (s)'
        for name in ('wrist_feedforward', 'include_friction'):
            if not isinstance(getattr(self, name), bool):
                return name, getattr(self, name), 'true or false'
        return None


PARAMETER_NAMES = tuple(f.name for f in fields(SimulationParams))


@dataclass(frozen=True)
class AdvanceReport:
    """What one :meth:`Simulator.advance_to` did."""

    steps: int = 0              # integration steps taken
    dropped_s: float = 0.0      # time skipped without integrating (more than max_steps due)
    diverged: bool = False      # the state turned non-finite and was reset to the reference


class Simulator:
    """
    The arm under PD + feedforward at its drives' peak torque, integrated at a fixed step.

    State: ``q``, ``qd`` (motor order), ``tau`` (the torque applied in the last step),
    ``t_ns`` (the time of the state). Starts at ``q0`` (default the robot's home) at rest at
    time ``t_ns``, the reference holding that pose, and in equilibrium: while no feedforward
    has arrived (set_feedforward) and the reference still holds the start pose at rest,
    joints 1, 2, 5 get the holding torque of that pose (robot.motor_torques(q0, 0, 0), within
    the peak), as a powered drive holding the arm would, instead of none (gravity pulled the
    arm down while the nodes started: joint5 at -9 N.m for about 0.2 s in the demo). A
    reference that moves before any feedforward came ends it (the PD alone, as without
    dynamics_node). hold_start=False starts without it. ``plant``: the robot whose forward
    dynamics is integrated (default ``robot``: the model is the plant); ``robot`` stays the
    controller's model (limits, saturation, the holding and the wrist feedforward).
    """

    def __init__(self, robot, params: SimulationParams = SimulationParams(), q0=None,
                 t_ns: int = 0, hold_start: bool = True, plant=None):
        bad = params.violation()
        if bad:
            name, value, allowed = bad
            raise ValueError(f'{name}={value!r}: allowed {allowed}')
        self.robot = robot
        self.plant = robot if plant is None else plant
        self.params = params
        self.peak_torque_nm = peak_torques(robot)
        self._kp = np.array(params.kp_nm_rad, dtype=float)
        self._kd = np.array(params.kd_nm_s_rad, dtype=float)
        self._dt_ns = int(round(params.integration_dt_s * 1e9))
        self._max_extra_s = float(params.max_extrapolation_s)
        self._timeout_ns = int(round(params.feedforward_timeout_s * 1e9))
        self._tau_ff = np.zeros(4)
        self._ff_time_ns = None
        self._hold_start = bool(hold_start)
        self._start_hold = np.zeros(3)
        self._start_q = None
        self.tau = np.zeros(4)
        self.reset(robot.home if q0 is None else q0, t_ns=t_ns)

    # ------------------------------------------------------------------ state and inputs
    def reset(self, q, qd=None, t_ns: Optional[int] = None):
        """
        Put the arm at q (and qd, default at rest) at time t_ns (default: unchanged).

        The reference holds q at rest until the next one. Finite values only (ValueError): a
        script may start anywhere, also outside the limits.
        """
        q = np.array(q, dtype=float)
        qd = np.zeros(4) if qd is None else np.array(qd, dtype=float)
        for name, v in (('q', q), ('qd', qd)):
            if v.shape != (4,) or not np.isfinite(v).all():
                raise ValueError(f'{name}: expected 4 finite values in motor order, got {v!r}')
        self.q, self.qd = q, qd
        if t_ns is not None:
            self.t_ns = int(t_ns)
        self._hold(q)
        if self._hold_start and self._ff_time_ns is None:
            # the equilibrium of the start pose, until the first feedforward or motion
            hold = self.robot.motor_torques(q, np.zeros(4), np.zeros(4), include_friction=False)
            self._start_hold = saturate(hold, self.peak_torque_nm)[:3]
            self._start_q = q.copy()

    def _hold(self, q):
        self.q_ref, self.qd_ref, self.qdd_ref = np.array(q, dtype=float), np.zeros(4), np.zeros(4)
        self.ref_stamp_ns = None

    def set_reference(self, q, qd, qdd, stamp_ns: int, fields=REFERENCE_FIELDS) -> str:
        """
        Take the reference (q, qd, qdd) sampled at stamp_ns.

        Return '' when taken, else the reason (command_limits.validate_reference, naming the
        vectors by ``fields``) and nothing changes.
        """
        reason = validate_reference(self.robot.description, q, qd, qdd, fields)
        if reason:
            return reason
        self.q_ref = np.array(q, dtype=float)
        self.qd_ref = np.array(qd, dtype=float)
        self.qdd_ref = np.array(qdd, dtype=float)
        self.ref_stamp_ns = int(stamp_ns)
        if self._start_q is not None and (np.any(self.q_ref != self._start_q)
                                          or np.any(self.qd_ref) or np.any(self.qdd_ref)):
            self._start_q = None            # the reference moves: the start hold ends
        if self.params.wrist_feedforward:
            self._tau_ff[3] = self.robot.motor_torques(self.q_ref, self.qd_ref, self.qdd_ref)[3]
        return ''

    def set_feedforward(self, tau_ff, time_ns: int) -> str:
        """
        Take the feedforward torques of FEEDFORWARD_JOINTS (3,), received at time_ns.

        Return '' when taken, else the reason (non-finite, wrong length) and nothing changes.
        """
        v = np.asarray(tau_ff, dtype=float)
        if v.shape != (3,):
            return f'feedforward: expected 3 values for {", ".join(FEEDFORWARD_JOINTS)}, ' \
                   f'got {v.shape[0] if v.ndim == 1 else v.shape}'
        for joint, x in zip(FEEDFORWARD_JOINTS, v.tolist()):
            if not math.isfinite(x):
                return f'feedforward ({joint}) = {x!r}: not finite'
        self._tau_ff[:3] = v
        self._ff_time_ns = int(time_ns)
        return ''

    def feedforward(self, now_ns: int) -> np.ndarray:
        """
        Return tau_ff (4,) as applied at now_ns.

        Joints 1, 2, 5: the start pose's holding torque until the first feedforward or a
        moving reference (class doc), then the last feedforward, zero when none came for
        feedforward_timeout_s; joint4 from the reference (or zero without wrist_feedforward).
        """
        tau = self._tau_ff.copy()
        if self._ff_time_ns is None:
            tau[:3] = self._start_hold if self._start_q is not None else 0.0
        elif now_ns - self._ff_time_ns > self._timeout_ns:
            tau[:3] = 0.0
        return tau

    def reference_at(self, t_ns: int):
        """
        Return (q_ref, qd_ref) at t_ns.

        The reference extrapolated from its stamp with its velocity and acceleration by at most
        max_extrapolation_s, forward or back.
        """
        if self.ref_stamp_ns is None:
            return self.q_ref, self.qd_ref
        m = self._max_extra_s
        h = min(max((t_ns - self.ref_stamp_ns) * 1e-9, -m), m)
        return (self.q_ref + (self.qd_ref + 0.5 * h * self.qdd_ref) * h,
                self.qd_ref + self.qdd_ref * h)

    # ------------------------------------------------------------------ integration
    def follow(self, t_ns: int):
        """
        Set the state to the reference exactly at t_ns (kinematic mode).

        Kinematic mode: the state becomes the reference (q, qd) exactly at t_ns, the torque
        the feedforward an ideal drive would apply.
        """
        self.q, self.qd = self.q_ref.copy(), self.qd_ref.copy()
        self.tau = self.feedforward(t_ns)
        self.t_ns = int(t_ns)

    def advance_to(self, t_ns: int, max_steps: Optional[int] = None) -> AdvanceReport:
        """
        Integrate whole steps up to t_ns (the state's time ends within one step before it).

        The work is proportional to the time asked for. More than max_steps due (a caller
        that could not keep up with a wall clock): the oldest are skipped, reported in
        dropped_s.
        """
        dt_ns = self._dt_ns
        n = (int(t_ns) - self.t_ns) // dt_ns
        if n <= 0:
            return AdvanceReport()
        dropped = 0
        if max_steps is not None and n > max_steps:
            dropped = n - max_steps
            self.t_ns += dropped * dt_ns
            n = max_steps
        diverged = self._integrate(int(n), self.feedforward(int(t_ns)))
        return AdvanceReport(int(n), dropped * dt_ns * 1e-9, diverged)

    def _integrate(self, n: int, tau_ff) -> bool:
        # Unrolled Python floats for the 4-vectors: numpy's per-call cost dominates at this
        # size. The dynamics and the saturation are the model's own functions.
        fd = self.plant.forward_dynamics
        array = np.array
        friction = self.params.include_friction
        peak = self.peak_torque_nm.tolist()
        p1, p2, p5, p4 = self._kp.tolist()
        d1, d2, d5, d4 = self._kd.tolist()
        f1, f2, f5, f4 = (float(x) for x in tau_ff)
        dt_ns = self._dt_ns
        dt = dt_ns * 1e-9
        half, sixth = 0.5 * dt, dt / 6.0
        x1, x2, x5, x4 = self.q.tolist()
        v1, v2, v5, v4 = self.qd.tolist()
        r1, r2, r5, r4 = self.q_ref.tolist()
        w1, w2, w5, w4 = self.qd_ref.tolist()
        a1, a2, a5, a4 = self.qdd_ref.tolist()
        stamp = self.ref_stamp_ns
        m = self._max_extra_s
        t_ns = self.t_ns
        tau = self.tau.tolist()
        diverged = False
        h = 0.0                 # no stamp: the reference holds a pose at rest
        for _ in range(n):
            if stamp is not None:
                h = min(max((t_ns - stamp) * 1e-9, -m), m)
            hh = 0.5 * h * h
            t_ns += dt_ns
            try:
                # the drive's torque, computed at the start of the step and held over it
                tau = saturate(
                    [f1 + p1 * (r1 + w1 * h + a1 * hh - x1) + d1 * (w1 + a1 * h - v1),
                     f2 + p2 * (r2 + w2 * h + a2 * hh - x2) + d2 * (w2 + a2 * h - v2),
                     f5 + p5 * (r5 + w5 * h + a5 * hh - x5) + d5 * (w5 + a5 * h - v5),
                     f4 + p4 * (r4 + w4 * h + a4 * hh - x4) + d4 * (w4 + a4 * h - v4)], peak)
                u = array(tau)
                # classical Runge-Kutta 4 on (q, qd) under the held torque
                k1, k2, k5, k4 = fd(array((x1, x2, x5, x4)), array((v1, v2, v5, v4)), u,
                                    include_friction=friction).tolist()
                y1, y2, y5, y4 = v1 + half * k1, v2 + half * k2, v5 + half * k5, v4 + half * k4
                l1, l2, l5, l4 = fd(array((x1 + half * v1, x2 + half * v2, x5 + half * v5,
                                           x4 + half * v4)), array((y1, y2, y5, y4)), u,
                                    include_friction=friction).tolist()
                z1, z2, z5, z4 = v1 + half * l1, v2 + half * l2, v5 + half * l5, v4 + half * l4
                m1, m2, m5, m4 = fd(array((x1 + half * y1, x2 + half * y2, x5 + half * y5,
                                           x4 + half * y4)), array((z1, z2, z5, z4)), u,
                                    include_friction=friction).tolist()
                s1, s2, s5, s4 = v1 + dt * m1, v2 + dt * m2, v5 + dt * m5, v4 + dt * m4
                n1, n2, n5, n4 = fd(array((x1 + dt * z1, x2 + dt * z2, x5 + dt * z5,
                                           x4 + dt * z4)), array((s1, s2, s5, s4)), u,
                                    include_friction=friction).tolist()
                x1 += sixth * (v1 + 2.0 * (y1 + z1) + s1)
                x2 += sixth * (v2 + 2.0 * (y2 + z2) + s2)
                x5 += sixth * (v5 + 2.0 * (y5 + z5) + s5)
                x4 += sixth * (v4 + 2.0 * (y4 + z4) + s4)
                v1 += sixth * (k1 + 2.0 * (l1 + m1) + n1)
                v2 += sixth * (k2 + 2.0 * (l2 + m2) + n2)
                v5 += sixth * (k5 + 2.0 * (l5 + m5) + n5)
                v4 += sixth * (k4 + 2.0 * (l4 + m4) + n4)
                ok = math.isfinite(x1 + x2 + x5 + x4 + v1 + v2 + v5 + v4)
            except (ValueError, np.linalg.LinAlgError):     # non-finite state or torque
                ok = False
            if not ok:          # diverged: back to the reference, at rest, no torque
                diverged = True
                x1, x2, x5, x4 = self.reference_at(t_ns)[0].tolist()
                v1 = v2 = v5 = v4 = 0.0
                tau = [0.0] * 4
        self.q, self.qd = np.array([x1, x2, x5, x4]), np.array([v1, v2, v5, v4])
        self.tau, self.t_ns = np.array(tau), t_ns
        return diverged


@dataclass(frozen=True)
class SimulationResult:
    """
    A simulated move.

    Fields: t (K,) s; q, qd (K, 4) the arm; q_ref (K, 4) the reference at the same times;
    tau (K, 4) applied torque; tau_ff (K, 4) feedforward used, N.m.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    diverged: bool

    @property
    def max_tracking_error_rad(self) -> np.ndarray:
        return np.max(np.abs(self.q_ref - self.q), axis=0)

    def saturated(self, peak_torque_nm, tol=1e-12) -> np.ndarray:
        """(K, 4) bool: the drive gave its peak torque (the PD + feedforward asked more)."""
        return np.abs(self.tau) >= np.asarray(peak_torque_nm) - tol


def simulate_plan(robot, plan, params: SimulationParams = SimulationParams(),
                  reference_rate_hz: float = 250.0, feedforward: bool = True,
                  settle_s: float = 0.5, q0=None, plant=None) -> SimulationResult:
    """
    Simulate the product's closed loop on a whole plan, without ROS.

    The closed loop of the product on a whole plan (trajectory.QuinticPlan, RuckigPlan, ...:
    anything with duration_s and sample_arrays), without ROS: the reference sampled at
    reference_rate_hz as trajectory_node streams it, the feedforward of joints 1, 2, 5 from
    each reference as dynamics_node computes it (robot.motor_torques, clamped at the peak;
    feedforward=False: none, as without dynamics_node, not even the start's holding torque;
    joint4's follows
    params.wrist_feedforward), the state recorded at every reference sample (before that
    sample is taken). The reference period must be a whole number of integration steps.
    Starts at the plan's start at rest (or q0), runs settle_s past the end holding the target.
    At most MAX_SIMULATED_S in all (ValueError). ``plant``: as for :class:`Simulator`.
    """
    rate = float(reference_rate_hz)
    dt_ns = int(round(params.integration_dt_s * 1e9))
    period_ns = int(round(1e9 / rate)) if math.isfinite(rate) and rate >= 1e-3 else 0
    if period_ns < dt_ns or period_ns % dt_ns:
        raise ValueError(f'reference_rate_hz: {reference_rate_hz!r}: the period must be a '
                         f'whole number of integration steps of {dt_ns * 1e-9:g} s')
    total_s = plan.duration_s + settle_s
    if not (math.isfinite(settle_s) and settle_s >= 0.0 and total_s <= MAX_SIMULATED_S):
        raise ValueError(f'settle_s: {settle_s!r} and duration_s {plan.duration_s!r}: need '
                         f'settle_s >= 0 and a total of at most {MAX_SIMULATED_S:g} s')
    k_end = int(math.floor(plan.duration_s * 1e9 / period_ns))
    k_all = int(math.ceil((plan.duration_s + settle_s) * 1e9 / period_ns))
    t_ns = np.arange(k_all + 1, dtype=np.int64) * period_ns
    t = np.minimum(t_ns * 1e-9, plan.duration_s)
    q_ref, qd_ref, qdd_ref = (np.array(a, dtype=float) for a in plan.sample_arrays(t))
    q_ref[k_end + 1:], qd_ref[k_end + 1:], qdd_ref[k_end + 1:] = q_ref[-1], 0.0, 0.0
    if feedforward:
        tau_ff = saturate(robot.motor_torques(q_ref, qd_ref, qdd_ref), peak_torques(robot))
    sim = Simulator(robot, params, q_ref[0] if q0 is None else q0, t_ns=0,
                    hold_start=feedforward, plant=plant)
    q, qd, tau, applied_ff = (np.empty_like(q_ref) for _ in range(4))
    diverged = False
    for k in range(k_all + 1):
        q[k], qd[k], tau[k] = sim.q, sim.qd, sim.tau
        reason = sim.set_reference(q_ref[k], qd_ref[k], qdd_ref[k], int(t_ns[k]))
        if reason:
            raise ValueError(f'plan sample {k} (t = {t[k]:.4f} s): {reason}')
        if feedforward:
            sim.set_feedforward(tau_ff[k, :3], int(t_ns[k]))
        applied_ff[k] = sim.feedforward(int(t_ns[k]))
        diverged |= sim.advance_to(int(t_ns[k]) + period_ns).diverged
    return SimulationResult(t_ns * 1e-9, q, qd, q_ref, tau, applied_ff, diverged)
