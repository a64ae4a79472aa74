"""
The closed-loop simulator without ROS: energy, tracking, saturation, inputs, divergence.

Independent expectations: the energy from the body poses (frames from geometry.py, centres of
mass and inertias from the design table, gravity from the config; no dynamics code), the
quintic of thesis eq. 4.45 written here, error bounds derived from the PD gains, the drive's
peak torque read from the config file (and changed there).
"""

from pathlib import Path

import numpy as np
from parabot_model import load_robot
from parabot_model.simulation import AdvanceReport, simulate_plan, SimulationParams, Simulator
import pytest

ROBOT = load_robot()
HOME = np.array(ROBOT.home)
GRAVITY = np.array(ROBOT.description.gravity)
UNFORCED = SimulationParams(kp_nm_rad=(0.0,) * 4, kd_nm_s_rad=(0.0,) * 4,
                            wrist_feedforward=False, include_friction=False)


def body_energy(q, qd):
    """
    Return the kinetic + potential energy (J) of the arm from the body poses only.

    Kinetic + potential energy (J) from the body poses only: body velocities by central
    differences of the frames along qd, 0.5 m v.v + 0.5 w.Ic w per body, -m g.c, and the
    rotors 0.5 Ia qd^2. No Newton-Euler, no mass matrix.
    """
    h = 1e-6
    fp, fm, f0 = ROBOT.frames(q + h * qd), ROBOT.frames(q - h * qd), ROBOT.frames(q)
    e = 0.0
    for j, b in ROBOT.inertial_model.bodies.items():
        c = b.com_m
        R = f0[j][:3, :3]
        pos = f0[j][:3, 3] + R @ c
        vel = ((fp[j][:3, 3] + fp[j][:3, :3] @ c) - (fm[j][:3, 3] + fm[j][:3, :3] @ c)) / (2 * h)
        W = (fp[j][:3, :3] - fm[j][:3, :3]) / (2 * h) @ R.T
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        e += 0.5 * b.mass_kg * vel @ vel + 0.5 * w @ (R @ b.inertia_com_kg_m2 @ R.T) @ w \
            - b.mass_kg * (GRAVITY @ pos)
    return e + 0.5 * np.sum(ROBOT.inertial_model.reflected_inertia * qd * qd)


class Quintic:
    """Thesis eq. 4.45, rest to rest: q = q0 + D s(u), s = 10 u^3 - 15 u^4 + 6 u^5, u = t / T."""

    def __init__(self, q0, q1, duration_s):
        self.q0, self.D, self.duration_s = np.asarray(q0), np.asarray(q1) - q0, duration_s

    def sample_arrays(self, t):
        u = np.clip(np.asarray(t, dtype=float) / self.duration_s, 0.0, 1.0)[:, None]
        T = self.duration_s
        return (self.q0 + self.D * (10 * u ** 3 - 15 * u ** 4 + 6 * u ** 5),
                self.D * (30 * u ** 2 - 60 * u ** 3 + 30 * u ** 4) / T,
                self.D * (60 * u - 180 * u ** 2 + 120 * u ** 3) / T ** 2)


# ----------------------------------------------------------------------- energy
def test_energy_of_the_unforced_frictionless_arm_over_10_s_at_1_ms(record_property):
    """
    Check that the unforced frictionless arm keeps its energy over 10 s at 1 ms steps.

    No torque, no friction: the arm swings and spins under gravity alone (it falls from
    home with the upper arm and crank tilted, joint1 and the wrist turning), so its energy is
    constant. Bound: Runge-Kutta 4's global error, E_scale (omega dt)^4 (omega T), with the
    motion's own rate omega = max |qd| and E_scale its largest kinetic energy.
    """
    sim = Simulator(ROBOT, UNFORCED)
    sim.reset(HOME + np.array([0.0, 0.3, 0.2, 0.0]), np.array([1.0, 0.0, 0.0, 2.0]), t_ns=0)
    energy, kinetic, speed = [], [], []
    for k in range(1001):                      # every 10 ms over 10 s
        e = body_energy(sim.q, sim.qd)
        energy.append(e)
        kinetic.append(e - body_energy(sim.q, np.zeros(4)))
        speed.append(np.max(np.abs(sim.qd)))
        report = sim.advance_to((k + 1) * 10_000_000)
        assert report.steps == 10 and not report.diverged
    energy = np.array(energy)
    drift = np.abs(energy - energy[0])
    dt, T, omega, e_scale = 1e-3, 10.0, max(speed), max(kinetic)
    bound = e_scale * (omega * dt) ** 4 * omega * T
    print(f'\nunforced frictionless arm, 10 s at 1 ms (RK4): energy {energy[0]:.4f} J, largest '
          f'kinetic energy {e_scale:.2f} J, omega {omega:.2f} rad/s, max |E - E0| '
          f'{drift.max():.3e} J (after 1 s {drift[:101].max():.3e} J), bound {bound:.3e} J')
    record_property('energy_drift_j', float(drift.max()))
    assert e_scale > 5.0 and omega > 2.0        # the arm really moved: energy was exchanged
    assert drift.max() < bound


# ----------------------------------------------------------------------- tracking
def test_tracking_of_a_quintic_move_within_the_bound_from_the_gains():
    """
    Check that a quintic move is tracked within the error bound given by the gains.

    Error dynamics A e'' + Kd e' + Kp e = d: for the damping ratios of the default gains
    (0.6-0.7) a bounded disturbance d gives |e| <= (1 + overshoot) max|d| / Kp per joint;
    a factor 2 covers the overshoot and the coupling through A. With the feedforward d is
    what the 250 Hz feedforward misses while held for one period (its change over 4 ms, the
    Coulomb step at the start included); with the PD alone d is the whole torque the move
    needs, and the gravity sag of joint5 is at least half its holding torque over Kp.
    """
    q0 = HOME
    q1 = HOME + np.array([0.6, 0.35, -0.4, 1.2])
    plan = Quintic(q0, q1, 1.5)
    params = SimulationParams()
    kp = np.array(params.kp_nm_rad)
    t = np.arange(0.0, plan.duration_s + 1e-9, 1e-4)
    tau_needed = ROBOT.motor_torques(*plan.sample_arrays(t))
    n = int(round(0.004 / 1e-4))
    held_miss = np.max(np.abs(tau_needed[n:] - tau_needed[:-n]), axis=0)

    with_ff = simulate_plan(ROBOT, plan, params, reference_rate_hz=250.0)
    err = with_ff.max_tracking_error_rad
    print(f'\nquintic, feedforward + PD: max error {np.array2string(err, precision=7)} rad, '
          f'bound {np.array2string(2 * held_miss / kp, precision=5)}')
    assert not with_ff.diverged
    assert np.all(err < 2 * held_miss / kp), err
    assert np.allclose(with_ff.q[-1], q1, atol=1e-4)      # settled on the target

    pd_params = SimulationParams(wrist_feedforward=False)
    pd_only = simulate_plan(ROBOT, plan, pd_params, feedforward=False)
    err_pd = pd_only.max_tracking_error_rad
    print(f'quintic, PD alone: max error {np.array2string(err_pd, precision=5)} rad')
    assert np.all(err_pd < 2 * np.max(np.abs(tau_needed), axis=0) / kp), err_pd
    hold5 = abs(ROBOT.motor_torques(q0, np.zeros(4), np.zeros(4))[2])
    assert err_pd[2] > 0.5 * hold5 / kp[2]
    assert np.all(np.abs(with_ff.tau) < 9.0)      # this move never saturates


# ----------------------------------------------------------------------- saturation
def test_a_step_the_pd_cannot_follow_gets_exactly_the_peak_from_the_config(tmp_path):
    """
    Check that a step the PD cannot follow gets exactly the peak torque of the config.

    A 0.5 rad step on joint1 asks the PD for 400 x 0.5 = 200 N.m: the drive gives its peak
    torque of the config, exactly, and the joint accelerates as the dynamics say under that
    torque (q1 - q1(0) = a t^2 / 2 over the first 20 ms). Changing the peak in the config
    file changes the applied torque.
    """
    text = Path(ROBOT.description.source).read_text()
    assert text.index('joint1: {gear_ratio') < text.index('peak_torque_nm: 9.0') \
        < text.index('joint2: {gear_ratio')       # the first peak is joint1's
    path = tmp_path / 'peak.yaml'
    path.write_text(text.replace('peak_torque_nm: 9.0', 'peak_torque_nm: 5.5', 1))
    for robot, peak in ((ROBOT, 9.0), (load_robot(path), 5.5)):
        sim = Simulator(robot, SimulationParams(), t_ns=0)
        target = HOME + np.array([0.5, 0.0, 0.0, 0.0])
        assert sim.set_reference(target, np.zeros(4), np.zeros(4), 0) == ''
        taus, q1 = [], []
        for k in range(1, 301):               # 0.3 s, 1 ms at a time
            sim.advance_to(k * 1_000_000)
            taus.append(sim.tau.copy())
            q1.append(sim.q[0] - HOME[0])
        taus = np.array(taus)
        assert np.all(np.abs(taus) <= np.array([peak, 9.0, 9.0, 9.0]) + 1e-12)
        assert np.all(taus[:20, 0] == peak)               # clipped, exactly
        a = robot.forward_dynamics(HOME, np.zeros(4), taus[0])[0]
        assert q1[19] == pytest.approx(0.5 * a * 0.02 ** 2, rel=0.05)


# ----------------------------------------------------------------------- inputs
@pytest.mark.parametrize('q,qd,qdd,needle', [
    (HOME, [0.0, 1e200, 0.0, 0.0], np.zeros(4), 'qd (joint2) = 1e+200 rad/s: beyond 50 x'),
    (HOME, np.zeros(4), [1e308, 0.0, 0.0, 0.0], 'qdd (joint1) = 1e+308 rad/s^2: beyond 50 x'),
    (HOME + [10.0, 0, 0, 0], np.zeros(4), np.zeros(4), 'q: joint1 = 10.0 outside its limits'),
    (HOME, [0.0, 0.0, float('nan'), 0.0], np.zeros(4), 'qd (joint5) = nan: not finite'),
])
def test_a_reference_out_of_range_is_refused_and_changes_nothing(q, qd, qdd, needle):
    sim, twin = Simulator(ROBOT, t_ns=0), Simulator(ROBOT, t_ns=0)
    good = (HOME + 0.1, np.full(4, 0.2), np.zeros(4))
    assert sim.set_reference(*good, 0) == '' and twin.set_reference(*good, 0) == ''
    reason = sim.set_reference(q, qd, qdd, 5_000_000)
    assert needle in reason, reason
    sim.advance_to(50_000_000)
    twin.advance_to(50_000_000)
    assert sim.ref_stamp_ns == 0
    np.testing.assert_array_equal(sim.q, twin.q)
    np.testing.assert_array_equal(sim.tau, twin.tau)


def test_feedforward_counts_until_its_timeout_and_bad_values_change_nothing():
    sim = Simulator(ROBOT, SimulationParams(feedforward_timeout_s=0.1), t_ns=0)
    assert sim.set_feedforward([1.0, -2.0, 3.0], 0) == ''
    np.testing.assert_array_equal(sim.feedforward(100_000_000)[:3], [1.0, -2.0, 3.0])
    np.testing.assert_array_equal(sim.feedforward(100_000_001)[:3], [0.0, 0.0, 0.0])
    assert 'feedforward (joint2) = inf: not finite' in sim.set_feedforward(
        [1.0, float('inf'), 0.0], 50_000_000)
    assert 'expected 3 values' in sim.set_feedforward([1.0, 2.0], 50_000_000)
    np.testing.assert_array_equal(sim.feedforward(60_000_000)[:3], [1.0, -2.0, 3.0])


def test_reference_extrapolation_is_the_taylor_polynomial_up_to_its_bound():
    sim = Simulator(ROBOT, SimulationParams(max_extrapolation_s=0.02), t_ns=0)
    q, qd, qdd = HOME + 0.05, np.array([1.0, -0.5, 0.25, 2.0]), np.array([3.0, 0, -1.0, 0])
    assert sim.set_reference(q, qd, qdd, 1_000_000_000) == ''
    for h in (0.01, -0.015, 0.02):
        q_ref, qd_ref = sim.reference_at(1_000_000_000 + int(round(h * 1e9)))
        np.testing.assert_allclose(q_ref, q + qd * h + qdd * h * h / 2, rtol=0, atol=1e-15)
        np.testing.assert_allclose(qd_ref, qd + qdd * h, rtol=0, atol=1e-15)
    far, _ = sim.reference_at(2_000_000_000)           # 1 s later: held at 20 ms
    np.testing.assert_allclose(far, q + qd * 0.02 + qdd * 0.02 ** 2 / 2, rtol=0, atol=1e-15)


@pytest.mark.parametrize('field,value', [
    ('kp_nm_rad', (400.0, 400.0, 400.0)), ('kp_nm_rad', (400.0, -1.0, 400.0, 100.0)),
    ('kd_nm_s_rad', (16.0, 16.0, float('nan'), 2.5)), ('integration_dt_s', 0.01),
    ('max_extrapolation_s', -0.1), ('feedforward_timeout_s', float('inf')),
    ('wrist_feedforward', 'yes')])
def test_bad_parameters_are_named_with_what_is_allowed(field, value):
    params = SimulationParams(**{field: value})
    name, got, allowed = params.violation()
    assert name == field and got == value and allowed
    with pytest.raises(ValueError, match=f'^{field}='):
        Simulator(ROBOT, params)
    assert SimulationParams().violation() is None


# ----------------------------------------------------------------------- time and divergence
def test_more_steps_than_allowed_drop_the_oldest_time():
    sim = Simulator(ROBOT, t_ns=0)
    report = sim.advance_to(5_000_000_000, max_steps=10)
    assert report == AdvanceReport(steps=10, dropped_s=pytest.approx(4.99), diverged=False)
    assert sim.t_ns == 5_000_000_000
    assert sim.advance_to(5_000_000_999) == AdvanceReport()      # less than a step due


def test_a_diverging_state_is_reset_to_the_reference_at_rest():
    """A velocity of 1e160 rad/s makes the centrifugal terms overflow in the first step."""
    sim = Simulator(ROBOT, t_ns=0)
    sim.reset(HOME, np.array([0.0, 1e160, 0.0, 0.0]))
    report = sim.advance_to(3_000_000)
    assert report.diverged and report.steps == 3
    assert np.isfinite(sim.q).all() and np.isfinite(sim.qd).all()
    assert np.max(np.abs(sim.q - HOME)) < 1e-3          # at the reference, barely moved since
    assert sim.advance_to(10_000_000).diverged is False


def test_simulate_plan_refuses_a_rate_that_is_not_whole_steps_and_too_long_a_plan():
    plan = Quintic(HOME, HOME + 0.1, 0.5)
    with pytest.raises(ValueError, match='reference_rate_hz'):
        simulate_plan(ROBOT, plan, reference_rate_hz=300.0)
    with pytest.raises(ValueError, match='reference_rate_hz'):
        simulate_plan(ROBOT, plan, reference_rate_hz=float('nan'))
    with pytest.raises(ValueError, match='at most 600 s'):
        simulate_plan(ROBOT, Quintic(HOME, HOME + 0.1, 1e9))


def test_the_sim_starts_in_equilibrium_until_the_first_feedforward():
    """
    Check that the arm left alone at home before any feedforward stays put (issue 15).

    With the start's holding torque the arm is in static equilibrium: over 0.3 s it neither
    moves nor saturates (the drives' PD has nothing to correct). Without it (hold_start=False,
    as before) gravity pulls the forearm and joint5 leaves home by millirads, the demo's
    start-up transient. The first feedforward then takes over.
    """
    held = Simulator(ROBOT, SimulationParams(), t_ns=0)
    loose = Simulator(ROBOT, SimulationParams(), t_ns=0, hold_start=False)
    for sim in (held, loose):
        sim.advance_to(300_000_000)
    home = np.array(ROBOT.home)
    assert np.max(np.abs(held.q - home)) < 1e-9 and np.max(np.abs(held.qd)) < 1e-8
    assert np.all(np.abs(held.tau) < 9.0)
    assert np.max(np.abs(loose.q - home)) > 1e-3
    assert held.set_feedforward([0.5, -0.5, 0.25], 300_000_000) == ''
    np.testing.assert_array_equal(held.feedforward(300_000_000)[:3], [0.5, -0.5, 0.25])
    np.testing.assert_array_equal(held.feedforward(500_000_000)[:3], [0.0, 0.0, 0.0])


def test_the_start_hold_ends_with_a_moving_reference_without_feedforward():
    # the PD alone, as without dynamics_node: the hold ends when the reference moves
    sim = Simulator(ROBOT, SimulationParams(), t_ns=0)
    home = np.array(ROBOT.home)
    assert sim.set_reference(home, np.zeros(4), np.zeros(4), 0) == ''      # holds home
    assert np.any(sim.feedforward(1_000_000)[:3] != 0.0)
    assert sim.set_reference(home + [0.0, 0.0, 1e-3, 0.0], np.zeros(4), np.zeros(4), 0) == ''
    np.testing.assert_array_equal(sim.feedforward(1_000_000)[:3], [0.0, 0.0, 0.0])
    assert sim.set_reference(home, np.zeros(4), np.zeros(4), 0) == ''      # back: still off
    np.testing.assert_array_equal(sim.feedforward(1_000_000)[:3], [0.0, 0.0, 0.0])
