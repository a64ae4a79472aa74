"""
Dynamics: checks that do not trust the Newton–Euler code.

Expected values come from hand statics (potential energy of the planar parallelogram written
out below), the principle of virtual work, energy balance with the kinetic energy computed from
the body poses (finite-differenced frames), and algebraic identities (round trips, symmetry).
"""

import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
from parabot_model import load_robot
from parabot_model.trajectory import quintic_time_law as quintic
import pytest

ROBOT = load_robot()
DYN = ROBOT.dynamics
G = 9.81
Z4 = np.zeros(4)


def random_states(n, seed=0):
    """Motor states inside the joint limits and the parallelogram range."""
    rng = np.random.default_rng(seed)
    desc = ROBOT.description
    lo = np.array([desc.limits[j].lower for j in ROBOT.motor_joints])
    hi = np.array([desc.limits[j].upper for j in ROBOT.motor_joints])
    pmin, pmax = desc.parallelogram_range
    out = []
    while len(out) < n:
        q = rng.uniform(lo, hi)
        if pmin <= q[1] - q[2] <= pmax:
            out.append(q)
    q = np.array(out)
    return q, rng.normal(size=(n, 4)), rng.normal(size=(n, 4)) * 3.0


# ----------------------------------------------------------------------- hand statics
def hand_holding_torques(q):
    """
    Gravity torques tau = dU/dq written out by hand for the planar parallelogram.

    In the arm plane (positive angles down, heights z): upper arm point at s from O2:
    z = -s sin t2; forearm point at s along body 3 from O3 (towards the wrist):
    z = -d2 sin t2 + s sin t5; crank: z = -s sin t5; coupler (parallel to the upper arm,
    from O6): z = -d3 sin t5 - s sin t2. With the first moments along each body (MX2, MY3,
    MX5, MX6; the payload at L = d4 + tool_z on the forearm):
        tau2 = -g cos t2 (MX2 + (M3 + M4) d2 + MX6)
        tau5 =  g cos t5 (MY3 + M4 L - MX5 - M6 d3)
    joint 1 (vertical axis) and joint 4 (payload on the roll axis) hold nothing.
    """
    b = ROBOT.inertial_model.bodies
    d2, d3, L = DYN.geometry.d2, DYN.geometry.d3, DYN.geometry.L
    t2, t5 = q[1], q[2]
    tau2 = -G * math.cos(t2) * (b[2].first_moment_kg_m[0] + (b[3].mass_kg + b[4].mass_kg) * d2
                                + b[6].first_moment_kg_m[0])
    tau5 = G * math.cos(t5) * (b[3].first_moment_kg_m[1] + b[4].mass_kg * L
                               - b[5].first_moment_kg_m[0] - b[6].mass_kg * d3)
    return np.array([0.0, tau2, tau5, 0.0])


def test_holding_torques_at_home_by_hand():
    """
    Home: upper arm vertical (joint 2 holds nothing), forearm horizontal.

    Joint 5 holds the forearm moment about the elbow, 9.81 * (0.631*0.1 + 0.6*0.4 + 1.0*0.4) =
    6.897 N.m, less what the crank and the translating coupler balance behind O2, 9.81 *
    (0.0518*0.1 + 0.298*0.2) = 0.636 N.m: 6.26 N.m.
    """
    tau = ROBOT.motor_torques(ROBOT.home, Z4, Z4, include_friction=False)
    by_hand = 9.81 * (0.6311 * 0.1 + 0.24 + 0.4 - 0.05184 * 0.1 - 0.29808 * 0.2)
    assert abs(tau[2]) == pytest.approx(by_hand, abs=2e-3)
    np.testing.assert_allclose(tau, hand_holding_torques(ROBOT.home), atol=1e-12)
    assert tau[1] == pytest.approx(0.0, abs=1e-12)


def test_holding_torques_upper_arm_horizontal_by_hand():
    """
    Check by hand the holding torques with the upper arm horizontal, the forearm hanging down.

    Upper arm horizontal forward (t2 = 0), forearm hanging down (t5 = -pi/2): joint 2 holds
    everything at its lever arm, joint 5 nothing.
    """
    q = np.array([0.3, 0.0, -0.5 * math.pi, 1.0])
    tau = ROBOT.motor_torques(q, Z4, Z4, include_friction=False)
    b = ROBOT.inertial_model.bodies
    by_hand = -G * (b[2].mass_kg * 0.2 + (b[3].mass_kg + b[4].mass_kg) * 0.4
                    + b[6].mass_kg * 0.2)
    np.testing.assert_allclose(tau, [0.0, by_hand, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(tau, hand_holding_torques(q), atol=1e-12)


def test_holding_torques_random_configurations_by_hand():
    q, _, _ = random_states(50, seed=3)
    tau = ROBOT.motor_torques(q, np.zeros_like(q), np.zeros_like(q), include_friction=False)
    expected = np.array([hand_holding_torques(x) for x in q])
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_tool_wrench_is_jacobian_transpose_by_virtual_work():
    """
    Check that the torques of a static tool wrench are J^T w, by virtual work.

    A static wrench w exerted by the tool: tau . dq = w . (dx, dphi) for any small dq, with
    the tool displacement taken from fk (finite differences), not from the dynamics.
    """
    q, _, _ = random_states(5, seed=4)
    rng = np.random.default_rng(5)
    h = 1e-6
    for x in q:
        w = rng.normal(size=6) * 10.0
        tau = (ROBOT.motor_torques(x, Z4, Z4, wrench=w, include_friction=False)
               - ROBOT.motor_torques(x, Z4, Z4, include_friction=False))
        for i in range(4):
            e = np.eye(4)[i] * h
            Tp, Tm = ROBOT.fk(x + e), ROBOT.fk(x - e)
            dx = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ ROBOT.fk(x)[:3, :3].T
            dphi = np.array([dR[2, 1], dR[0, 2], dR[1, 0]])
            assert tau[i] == pytest.approx(w[:3] @ dx + w[3:] @ dphi, abs=1e-6)


# ----------------------------------------------------------------------- projection
def test_closure_jacobian_is_constant_and_matches_geometry():
    """G = d theta / d q by central differences of geometry.joint_angles at random q."""
    q, _, _ = random_states(20, seed=6)
    h = 1e-6
    for x in q:
        num = np.stack([(ROBOT.joint_angles(x + h * e) - ROBOT.joint_angles(x - h * e)) / (2 * h)
                        for e in np.eye(4)], axis=1)
        np.testing.assert_allclose(num, DYN.G, atol=1e-8)
    # thesis 3.101 (their 3-motor version): theta3 = theta5 + pi/2 - theta2, theta6 = theta2 -
    # theta5 -> rows 3 and 6 of G in (q1, q2, q5, q4) order
    np.testing.assert_array_equal(DYN.G[2], [0, -1, 1, 0])
    np.testing.assert_array_equal(DYN.G[5], [0, 1, -1, 0])


def test_projection_by_virtual_work_on_gravity():
    """
    Check the holding torques against dU/dq by virtual work, independently of NE and G.

    Holding torques = dU/dq with U from body poses (geometry frames + centres of mass),
    finite-differenced in the motor coordinates: independent of both NE and G.
    """
    q, _, _ = random_states(10, seed=7)
    h = 1e-6

    def potential(x):
        f = ROBOT.frames(x)
        u = 0.0
        for j, b in ROBOT.inertial_model.bodies.items():
            c = f[j][:3, 3] + f[j][:3, :3] @ b.com_m
            u += b.mass_kg * G * c[2]
        return u

    for x in q:
        dU = np.array([(potential(x + h * e) - potential(x - h * e)) / (2 * h)
                       for e in np.eye(4)])
        tau = ROBOT.motor_torques(x, Z4, Z4, include_friction=False)
        np.testing.assert_allclose(tau, dU, atol=1e-7)


def test_reactions_close_the_loop_consistently_with_projection():
    """
    Check that the closure reactions and the projection G^T give the same motor torques.

    Two routes to the motor torques: G^T tau_tree (projection) and the tree torques at
    joints 2 and 5 once the constraint force at O7 makes the passive torques vanish.
    """
    q, qd, qdd = random_states(20, seed=8)
    r = ROBOT.joint_reactions(q, qd, qdd)
    np.testing.assert_allclose(r.tree_torque[:, [2, 5, 6]], 0.0, atol=1e-10)
    tau = ROBOT.motor_torques(q, qd, qdd, include_friction=False) - DYN.Ia * qdd
    np.testing.assert_allclose(r.tree_torque[:, [0, 1, 4, 3]], tau, atol=1e-10)
    # joint 7 carries an in-plane force only
    np.testing.assert_allclose(r.force[7][:, 2], 0.0, atol=1e-12)


def test_static_coupler_force_at_home_by_hand():
    """
    Check by hand the static coupler force at home.

    Home: the coupler (body 6) is vertical; the forearm moment about the elbow is carried by
    the vertical coupler force at O7, 0.2 m behind the elbow, pulling that rear end down
    (coupler in tension): F = -6.897 / 0.2 = -34.5 N along z0. Its horizontal part is zero:
    the coupler has no torque at O6 and its own weight acts along its axis.
    """
    r = ROBOT.joint_reactions(ROBOT.home, Z4, Z4)
    b = ROBOT.inertial_model.bodies
    moment = G * (b[3].first_moment_kg_m[1] + b[4].mass_kg * 0.4)
    F7 = DYN.geometry.frames(ROBOT.home)['7c'][:3, :3] @ r.force[7]
    np.testing.assert_allclose(F7, [0.0, 0.0, -moment / 0.2], atol=1e-9)


# ----------------------------------------------------------------------- algebra
def test_mass_matrix_symmetric_positive_definite_over_the_limits():
    """
    Check that the mass matrix is symmetric positive definite over the joint limits.

    Symmetry is checked on a matrix nothing symmetrises: column i is the reference
    Newton–Euler's motor torques for qdd = e_i at rest without gravity (the generated A is
    mirrored in codegen and mass_matrix_reference averages A with its transpose, so neither
    could show an asymmetry). The recursion's response is symmetric only if the chains, the
    closure projection G^T and the rotor inertias are consistent (A = d^2 T / dqd^2).
    """
    q, _, _ = random_states(300, seed=9)
    n = len(q)
    qs = np.repeat(q, 4, axis=0)
    unit = np.tile(np.eye(4), (n, 1))
    cols = DYN.motor_torques_reference(qs, np.zeros_like(qs), unit, include_friction=False,
                                       gravity=np.zeros(3))
    A = cols.reshape(n, 4, 4).transpose(0, 2, 1)        # A[:, :, i] = tau(qdd = e_i)
    scale = np.abs(A).max()
    off = ~np.eye(4, dtype=bool)
    assert np.abs(A[:, off]).max() > 1e-3 * scale        # the coupling terms are not all 0
    np.testing.assert_allclose(A, A.transpose(0, 2, 1), rtol=0, atol=1e-12 * scale)
    M = ROBOT.mass_matrix(q)
    np.testing.assert_allclose(M, A, rtol=0, atol=1e-12 * scale)
    assert np.linalg.eigvalsh(A).min() > 0.0


def test_mass_matrix_is_the_acceleration_part_of_the_torques():
    """tau(q, 0, qdd) - tau(q, 0, 0) = A(q) qdd with gravity included (linear in qdd)."""
    q, _, qdd = random_states(20, seed=10)
    z = np.zeros_like(q)
    lhs = (ROBOT.motor_torques(q, z, qdd, include_friction=False)
           - ROBOT.motor_torques(q, z, z, include_friction=False))
    np.testing.assert_allclose(lhs, np.einsum('nij,nj->ni', ROBOT.mass_matrix(q), qdd),
                               atol=1e-12)


def test_inverse_forward_round_trip():
    q, qd, qdd = random_states(100, seed=11)
    w = np.random.default_rng(12).normal(size=(100, 6))
    tau = ROBOT.motor_torques(q, qd, qdd, wrench=w)
    np.testing.assert_allclose(ROBOT.forward_dynamics(q, qd, tau, wrench=w), qdd, atol=1e-9)
    # and the other way: tau -> qdd -> tau
    tau2 = np.random.default_rng(13).normal(size=(100, 4)) * 5.0
    qdd2 = ROBOT.forward_dynamics(q, qd, tau2)
    np.testing.assert_allclose(ROBOT.motor_torques(q, qd, qdd2), tau2, atol=1e-9)


def test_friction_and_rotor_inertia_terms():
    q, qd, qdd = random_states(10, seed=14)
    md = ROBOT.inertial_model
    with_f = ROBOT.motor_torques(q, qd, qdd)
    without = ROBOT.motor_torques(q, qd, qdd, include_friction=False)
    fs = md.drive_vector('coulomb_friction_nm')
    fv = md.drive_vector('viscous_friction_nm_s_rad')
    np.testing.assert_allclose(with_f - without, fs * np.sign(qd) + fv * qd, atol=1e-13)
    ratio = md.drive_vector('gear_ratio')
    rotor = md.drive_vector('rotor_inertia_kg_m2')
    M = ROBOT.mass_matrix(ROBOT.home)
    # joint 4 carries only the point payload on its axis: A44 = rotor * ratio^2
    assert M[3, 3] == pytest.approx(rotor[3] * ratio[3] ** 2, rel=1e-12)


def test_batch_equals_single_calls():
    q, qd, qdd = random_states(7, seed=15)
    batch = ROBOT.motor_torques(q, qd, qdd)
    single = np.array([ROBOT.motor_torques(a, b, c) for a, b, c in zip(q, qd, qdd)])
    np.testing.assert_allclose(batch, single, atol=1e-13)
    assert ROBOT.mass_matrix(q).shape == (7, 4, 4)
    assert ROBOT.mass_matrix(q[0]).shape == (4, 4)
    assert ROBOT.forward_dynamics(q[0], qd[0], batch[0]).shape == (4,)


@pytest.mark.parametrize('args, name', [
    (((3,), (4,), (4,)), 'q'),
    (((4,), (2, 5), (4,)), 'qd'),
    (((4,), (4,), (4, 1)), 'qdd'),
])
def test_wrong_shapes_raise_naming_the_argument(args, name):
    arrays = [np.zeros(s) for s in args]
    with pytest.raises(ValueError, match=f'^{name}: expected shape'):
        ROBOT.motor_torques(*arrays)


def test_wrong_wrench_shape_raises():
    with pytest.raises(ValueError, match='^wrench: expected shape'):
        ROBOT.motor_torques(ROBOT.home, Z4, Z4, wrench=np.zeros(3))


def test_quintic_matches_thesis_4_45_peaks():
    """
    Check the quintic's peak rate and peak acceleration against thesis 4.46 and 4.47.

    Thesis 4.46: peak rate 15 D / (8 t_f) at mid-time; 4.47: peak acceleration
    10 D / (sqrt(3) t_f^2) at s = 1/2 -/+ sqrt(3)/6.
    """
    tf = 2.0
    t = np.linspace(0.0, tf, 200001)
    r, rd, rdd = quintic(t, tf)
    assert r[0] == 0.0 and r[-1] == pytest.approx(1.0)
    assert rd.max() == pytest.approx(15.0 / (8.0 * tf), rel=1e-9)
    assert np.abs(rdd).max() == pytest.approx(10.0 / (math.sqrt(3.0) * tf ** 2), rel=1e-6)
    # derivatives consistent with r (finite differences)
    np.testing.assert_allclose(np.gradient(r, t), rd, atol=1e-6)


# ----------------------------------------------------------------------- energy balance
def body_energy(q, qd):
    """
    Return the total energy of the arm from the body poses only.

    Total energy from the body poses only: frames from geometry.py, body velocities by
    central differences of the frames along qd (dq = h qd), the centre of mass and inertia
    about it from the inertial table; rotors 0.5 Ia qd^2. No Newton–Euler involved.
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
        Ic = R @ b.inertia_com_kg_m2 @ R.T
        e += 0.5 * b.mass_kg * vel @ vel + 0.5 * w @ Ic @ w + b.mass_kg * G * pos[2]
    return e + 0.5 * np.sum(DYN.Ia * qd * qd)


def trajectory(t, seed):
    """Smooth motor trajectory q(t) around a random state, analytic qd, qdd."""
    rng = np.random.default_rng(seed)
    q0, _, _ = random_states(1, seed=seed)
    a = rng.uniform(-0.3, 0.3, 4)
    w = rng.uniform(0.5, 3.0, 4)
    p = rng.uniform(0.0, 2 * math.pi, 4)
    q = q0[0] + a * np.sin(w * t + p)
    qd = a * w * np.cos(w * t + p)
    qdd = -a * w * w * np.sin(w * t + p)
    return q, qd, qdd


@pytest.mark.parametrize('seed', range(6))
def test_power_balance_along_random_trajectories(seed):
    """
    Check the power balance along random trajectories.

    Without friction, sum tau . qd = dE/dt (+ the power the tool gives the environment),
    E from the body poses and velocities only.
    """
    w = np.random.default_rng(100 + seed).normal(size=6) * (5.0 if seed % 2 else 0.0)
    dt = 1e-4
    for t in (0.1, 0.7, 1.3):
        q, qd, qdd = trajectory(t, seed)
        tau = ROBOT.motor_torques(q, qd, qdd, wrench=w, include_friction=False)
        qp, qdp, _ = trajectory(t + dt, seed)
        qm, qdm, _ = trajectory(t - dt, seed)
        dEdt = (body_energy(qp, qdp) - body_energy(qm, qdm)) / (2 * dt)
        # power delivered by the tool to the environment: w . (v_tool, omega_tool)
        Tp, Tm, T0 = ROBOT.fk(qp), ROBOT.fk(qm), ROBOT.fk(q)
        v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * dt)
        Wm = (Tp[:3, :3] - Tm[:3, :3]) / (2 * dt) @ T0[:3, :3].T
        om = np.array([Wm[2, 1], Wm[0, 2], Wm[1, 0]])
        power_out = w[:3] @ v + w[3:] @ om
        assert tau @ qd == pytest.approx(dEdt + power_out, abs=2e-6 + 1e-7 * abs(tau @ qd))


def test_kinetic_energy_from_poses_equals_half_qd_A_qd():
    q, qd, _ = random_states(10, seed=20)
    for x, v in zip(q, qd):
        e_pose = body_energy(x, v) - body_energy(x, np.zeros(4))
        assert e_pose == pytest.approx(0.5 * v @ ROBOT.mass_matrix(x) @ v, rel=1e-7, abs=1e-10)


# ----------------------------------------------------------------------- generated code
def test_generated_code_is_in_use_and_equals_reference_newton_euler():
    assert DYN.uses_generated_code, DYN.fast_path_reason
    rng = np.random.default_rng(30)
    q = rng.uniform(-4.0, 4.0, size=(200, 4))
    qd = rng.normal(size=(200, 4)) * 3.0
    qdd = rng.normal(size=(200, 4)) * 10.0
    w = rng.normal(size=(200, 6)) * 20.0
    for wrench in (None, w):
        ref = DYN.motor_torques_reference(q, qd, qdd, wrench)
        np.testing.assert_allclose(DYN.motor_torques(q, qd, qdd, wrench), ref, rtol=0,
                                   atol=1e-12 * (1.0 + np.abs(ref).max()))
        for i in range(0, 200, 40):
            single = DYN.motor_torques(q[i], qd[i], qdd[i],
                                       None if wrench is None else wrench[i])
            np.testing.assert_allclose(single, ref[i], rtol=0,
                                       atol=1e-12 * (1 + abs(ref).max()))
    np.testing.assert_allclose(DYN.mass_matrix(q), DYN.mass_matrix_reference(q), atol=1e-13)
    np.testing.assert_allclose(DYN.mass_matrix(q[3]), DYN.mass_matrix_reference(q[3]),
                               atol=1e-13)
    np.testing.assert_allclose(DYN.bias_torques(q, qd), DYN.bias_torques_reference(q, qd),
                               atol=1e-12)


def test_batch_larger_than_one_chunk():
    from parabot_model.dynamics import BATCH_CHUNK
    n = BATCH_CHUNK + 17
    q, qd, qdd = (np.random.default_rng(31).normal(size=(n, 4)) for _ in range(3))
    tau = DYN.motor_torques(q, qd, qdd)
    np.testing.assert_allclose(tau[-5:], DYN.motor_torques_reference(q[-5:], qd[-5:],
                                                                     qdd[-5:]), atol=1e-12)


def test_committed_generated_file_is_what_the_generator_writes():
    from parabot_model import codegen_dynamics
    desc = ROBOT.description
    text = codegen_dynamics.generate(desc, ROBOT.inertial_model)
    assert codegen_dynamics.OUT_PATH.read_text() == text, \
        'regenerate: python -m parabot_model.codegen_dynamics'


def test_parameters_outside_the_generated_pattern_fall_back_to_reference():
    """
    Check that parameters outside the generated pattern fall back to the reference.

    An identified body 3 with a product of inertia (generated as a structural zero): the
    robot says why it does not use the generated code and the torques include the term.
    """
    import copy
    import yaml
    from parabot_model.description import default_config_path, parse_description
    from parabot_model.robot import Robot
    raw = yaml.safe_load(default_config_path().read_text())
    raw = copy.deepcopy(raw)
    raw['design']['standard_parameters'] = {'body3': {
        'mass_kg': 1.2, 'first_moment_kg_m': [0.0, 0.3, 0.0],
        'inertia_kg_m2': [0.12, 0.001, 0.0, 0.01, 0.0, 0.12]}}
    robot = Robot(parse_description(raw))
    assert not robot.dynamics.uses_generated_code
    assert 'XY3 = 0.001' in robot.dynamics.fast_path_reason
    q, qd, qdd = random_states(3, seed=32)
    np.testing.assert_allclose(robot.motor_torques(q, qd, qdd),
                               robot.dynamics.motor_torques_reference(q, qd, qdd), atol=0)
    # the product of inertia matters (so the fallback is needed)
    raw['design']['standard_parameters']['body3']['inertia_kg_m2'][1] = 0.0
    other = Robot(parse_description(raw))
    assert other.dynamics.uses_generated_code
    assert np.abs(other.motor_torques(q, qd, qdd) - robot.motor_torques(q, qd, qdd)).max() > 1e-4


def test_fallback_reason_gives_the_command_that_restores_the_fast_path(tmp_path, monkeypatch):
    """
    Check that the fallback reason gives the command that restores the fast path.

    An identified config (product of inertia XY3) loaded from a file: fast_path_reason
    ends with the exact command to run; running that command's arguments through the
    generator's CLI (written to a temporary file instead of the package) gives a module that
    fits the config and equals the reference Newton–Euler.
    """
    import importlib.util
    import shlex
    import yaml
    from parabot_model import codegen_dynamics, load_robot
    from parabot_model.description import default_config_path
    from parabot_model.dynamics import pattern_matches
    raw = yaml.safe_load(default_config_path().read_text())
    raw['design']['standard_parameters'] = {'body3': {
        'mass_kg': 1.2, 'first_moment_kg_m': [0.0, 0.3, 0.0],
        'inertia_kg_m2': [0.12, 0.001, 0.0, 0.01, 0.0, 0.12]}}
    cfg = tmp_path / 'identified robot.yaml'
    cfg.write_text(yaml.safe_dump(raw))
    robot = load_robot(cfg)
    dyn = robot.dynamics
    assert not dyn.uses_generated_code
    reason = dyn.fast_path_reason
    assert reason.startswith('generated dynamics assume these parameters are 0: XY3 = 0.001')
    assert f'`{dyn.regenerate_command}`' in reason
    argv = shlex.split(dyn.regenerate_command)
    assert argv[:3] == ['python', '-m', 'parabot_model.codegen_dynamics']
    assert argv[3:] == [str(cfg.resolve())]
    out = tmp_path / 'generated.py'
    monkeypatch.setattr(codegen_dynamics, 'OUT_PATH', out)
    assert codegen_dynamics.main(argv[3:]) == 0
    spec = importlib.util.spec_from_file_location('gen_identified', out)
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    assert pattern_matches(robot.description, robot.inertial_model, gen) == ''
    from parabot_model.dynamics import parameter_values
    tau = gen.make_tau_batch(parameter_values(robot.description, robot.inertial_model))
    q, qd, qdd = random_states(5, seed=33)
    got = np.stack(tau(*q.T, *qd.T, *qdd.T), axis=1)
    ref = dyn.motor_torques_reference(q, qd, qdd, include_friction=False)
    np.testing.assert_allclose(got, ref, atol=1e-12)
    # the default config is on the fast path: no reason
    assert DYN.fast_path_reason == ''


@pytest.mark.parametrize('field, index', [('q', 1), ('qd', 3), ('qdd', 0)])
def test_non_finite_input_names_the_field(field, index):
    args = {'q': np.array(ROBOT.home), 'qd': np.zeros(4), 'qdd': np.zeros(4)}
    args[field] = args[field].copy()
    args[field][index] = math.nan
    with pytest.raises(ValueError, match=rf'^{field}\[{index}\] \(joint\d\): non-finite'):
        ROBOT.motor_torques(args['q'], args['qd'], args['qdd'])
    batch = {k: np.tile(v, (3, 1)) for k, v in args.items()}
    with pytest.raises(ValueError, match=rf'^{field}\[0, {index}\] \(joint\d\): non-finite'):
        ROBOT.motor_torques(batch['q'], batch['qd'], batch['qdd'])


def test_list_inputs_accepted():
    tau = ROBOT.motor_torques(list(ROBOT.home), [0.0] * 4, (0.0,) * 4)
    np.testing.assert_allclose(tau, ROBOT.motor_torques(np.array(ROBOT.home), Z4, Z4))


# ----------------------------------------------------------------------- §4.7 report
def test_report_move_respects_limits_and_files_written(tmp_path):
    from parabot_model import dynamics_report as rep
    tf = rep.fastest_duration(ROBOT, rep.Q_A, rep.Q_B)
    t, q, qd, qdd = rep.sample_move(rep.Q_A, rep.Q_B, tf, n=2001)
    lim = ROBOT.description.limits
    vmax = np.array([lim[j].velocity for j in ROBOT.motor_joints])
    amax = np.array([lim[j].acceleration for j in ROBOT.motor_joints])
    assert (np.abs(qd).max(axis=0) <= vmax * (1 + 1e-9)).all()
    assert (np.abs(qdd).max(axis=0) <= amax * (1 + 1e-6)).all()
    # the limiting joint is at its limit (the duration is the shortest one)
    assert max(np.max(np.abs(qd).max(axis=0) / vmax), np.max(np.abs(qdd).max(axis=0) / amax)) \
        == pytest.approx(1.0, abs=1e-4)
    psi = q[:, 1] - q[:, 2]
    pmin, pmax = ROBOT.description.parallelogram_range
    assert psi.min() >= pmin and psi.max() <= pmax
    assert rep.main(['--out', str(tmp_path), '--tf', '2.5']) == 0
    text = (tmp_path / 'dynamics_report.md').read_text()
    assert 'Most loaded motor' in text and 't_f = 2.500 s' in text
    assert (tmp_path / 'motor_torques.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_report_rejects_bad_duration(tmp_path, capsys):
    from parabot_model import dynamics_report as rep
    assert rep.main(['--out', str(tmp_path), '--tf', 'nan']) == 2
    assert '--tf must be a positive number of seconds, got nan' in capsys.readouterr().err
    assert not (tmp_path / 'dynamics_report.md').exists()


# ----------------------------------------------------------------------- thesis expressions
# Cross-checks of the thesis's expanded Newton–Euler expressions (docs/seed-errata.md, chapter
# 3) against the numeric tree recursion on random *independent* tree states. The thesis's g is
# the signed vertical component of gravity: its V0dot = (0, 0, -g) equals ours (-gravity) for
# g = -9.81 with z0 up.
G_T = -9.81


def _thesis_robot(pattern, seed, drop=()):
    """
    Return a random-parameter Dynamics, its bodies, a random tree state and its tree torques.

    A Dynamics on random standard parameters: pattern[j] = axis of MS_j (None: full MS),
    diagonal inertia tensors (thesis 3.2); bodies in `drop` are massless.
    """
    import dataclasses
    from parabot_model.dynamics import Dynamics
    from parabot_model.inertia import BodyParameters
    rng = np.random.default_rng(seed)
    bodies = {}
    for j in range(1, 7):
        ms = rng.normal(size=3) * 0.3
        if pattern.get(j) is not None:
            ms = np.zeros(3)
            ms[pattern[j]] = rng.uniform(0.1, 0.5)
        mass = rng.uniform(0.5, 2.0)
        J = np.diag(rng.uniform(0.1, 0.3, 3))
        if j in drop or j == 4:
            mass, ms, J = 0.0, np.zeros(3), np.zeros((3, 3))
        bodies[j] = BodyParameters(body=j, mass_kg=mass, first_moment_kg_m=ms,
                                   inertia_kg_m2=J, source='test')
    model = dataclasses.replace(ROBOT.inertial_model, bodies=bodies)
    dyn = Dynamics(ROBOT.description, ROBOT.geometry, model)
    th, thd, thdd = rng.uniform(-3, 3, 7), rng.normal(size=7), rng.normal(size=7)
    return dyn, bodies, th, thd, thdd, dyn.tree_newton_euler(th, thd, thdd)


def _ms(b, j):
    return (b[j].mass_kg,) + tuple(b[j].first_moment_kg_m) + tuple(np.diag(b[j].inertia_kg_m2))


@pytest.mark.parametrize('seed', range(3))
def test_thesis_bodies_1_and_2_forward_pass(seed):
    """
    Check the thesis's forward-pass equations of bodies 1 and 2, with corrections.

    3.23, 3.25–3.27, 3.29, 3.30, 3.32, 3.34 hold as printed; 3.33 with theta1d theta2d for
    the printed theta1d theta2dd; 3.35 z with (C2 MX2 - S2 MY2) theta1dd for the printed
    (C2 MX2 - C2 MY2); 3.36 x with -g C2 MZ2 for the printed +g C2 MZ2.
    """
    _, b, th, thd, thdd, k = _thesis_robot({}, seed)
    g = G_T
    S2, C2 = math.sin(th[1]), math.cos(th[1])
    d1, d2 = thd[0], thd[1]
    a1, a2 = thdd[0], thdd[1]
    M1, MX1, MY1, MZ1, XX1, YY1, ZZ1 = _ms(b, 1)
    M2, MX2, MY2, MZ2, XX2, YY2, ZZ2 = _ms(b, 2)
    np.testing.assert_allclose(k['w'][1][0], [0, 0, d1], atol=1e-14)                  # 3.23
    np.testing.assert_allclose(k['wd'][1][0], [0, 0, a1], atol=1e-14)                 # 3.25
    np.testing.assert_allclose(k['vd'][1][0], [0, 0, -g], atol=1e-14)                 # 3.26
    np.testing.assert_allclose(k['F'][1][0], [-MY1 * a1 - MX1 * d1 ** 2,              # 3.27
                                              -MY1 * d1 ** 2 + MX1 * a1, -M1 * g], atol=1e-12)
    np.testing.assert_allclose(k['N'][1][0], [-MY1 * g, MX1 * g, ZZ1 * a1], atol=1e-12)  # 3.29
    np.testing.assert_allclose(k['w'][2][0], [-S2 * d1, -C2 * d1, d2], atol=1e-14)     # 3.32
    np.testing.assert_allclose(k['wd'][2][0], [-C2 * d1 * d2 - S2 * a1,                # 3.33c
                                               S2 * d1 * d2 - C2 * a1, a2], atol=1e-14)
    np.testing.assert_allclose(k['vd'][2][0], [S2 * g, C2 * g, 0.0], atol=1e-13)       # 3.34
    F2 = [g * M2 * S2 - C2 ** 2 * MX2 * d1 ** 2 + C2 * (MY2 * S2 * d1 ** 2 - MZ2 * a1)
          - MX2 * d2 ** 2 - MY2 * a2,
          g * M2 * C2 + C2 * S2 * MX2 * d1 ** 2 + MX2 * a2 - MY2 * (S2 ** 2 * d1 ** 2 + d2 ** 2)
          + MZ2 * S2 * a1,
          -MZ2 * d1 ** 2 + (C2 * MX2 - S2 * MY2) * a1 - 2 * (MY2 * C2 + MX2 * S2) * d1 * d2]
    np.testing.assert_allclose(k['F'][2][0], F2, atol=1e-12)                          # 3.35c
    N2 = [-g * C2 * MZ2 + C2 * (YY2 - ZZ2 - XX2) * d1 * d2 - S2 * XX2 * a1,
          g * MZ2 * S2 - C2 * YY2 * a1 - S2 * (XX2 - YY2 - ZZ2) * d1 * d2,
          g * (C2 * MX2 - S2 * MY2) + C2 * S2 * d1 ** 2 * (YY2 - XX2) + ZZ2 * a2]
    np.testing.assert_allclose(k['N'][2][0], N2, atol=1e-12)                          # 3.36c
    # and the printed 3.33 / 3.35z / 3.36x do NOT hold (so the corrections are needed)
    assert abs(k['wd'][2][0][0] - (-C2 * d1 * a2 - S2 * a1)) > 1e-6
    assert abs(k['F'][2][0][2] - (-MZ2 * d1 ** 2 + (C2 * MX2 - C2 * MY2) * a1
                                  - 2 * (MY2 * C2 + MX2 * S2) * d1 * d2)) > 1e-6
    assert abs(k['N'][2][0][0] - (g * C2 * MZ2 + C2 * (YY2 - ZZ2 - XX2) * d1 * d2
                                  - S2 * XX2 * a1)) > 1e-6


@pytest.mark.parametrize('seed', range(3))
def test_thesis_annex_c_tree_torques(seed):
    """
    Check the tree torques of thesis Annex C, with corrections.

    Annex C pattern (MS1 on z, MS2 on x, MS3 on y, MS5, MS6 on x, diagonal J, no wrist
    body). A3.19 holds with d2 S3 MY3 (printed S3 MY3) and theta2d^2 (printed theta2d);
    A3.20 corrected (theta1d^2 bracket regrouped, theta2d theta3d term doubled into
    -(theta3d^2 + 2 theta2d theta3d) d2 C3 MY3, missing -g MY3 S23 added); A3.21 corrected
    and, like 3.68–3.71, for the chain 1-2-3 only: the thesis's body-1 balance omits the second
    child (body 5).
    """
    pattern = {1: 2, 2: 0, 3: 1, 5: 0, 6: 0}
    dyn, b, th, thd, thdd, k = _thesis_robot(pattern, 10 + seed)
    g, L2 = G_T, ROBOT.geometry.d2
    S2, C2, S3, C3 = math.sin(th[1]), math.cos(th[1]), math.sin(th[2]), math.cos(th[2])
    S23, C23 = math.sin(th[1] + th[2]), math.cos(th[1] + th[2])
    d1, d2, d3 = thd[:3]
    a1, a2, a3 = thdd[:3]
    M2, MX2, _, _, XX2, YY2, ZZ2 = _ms(b, 2)
    M3, _, MY3, _, XX3, YY3, ZZ3 = _ms(b, 3)
    ZZ1 = b[1].inertia_kg_m2[2, 2]
    tau = {j: k['m'][j][0][2] for j in (1, 2, 3)}
    a319 = (a2 * (-L2 * S3 * MY3 + ZZ3) + ZZ3 * a3 - g * MY3 * S23
            + (L2 * C2 * C23 * MY3 + C23 * S23 * (YY3 - XX3)) * d1 ** 2 + d2 ** 2 * L2 * C3 * MY3)
    assert tau[3] == pytest.approx(a319, abs=1e-12)
    a320 = (d1 ** 2 * (L2 * C2 * C23 * MY3 + L2 ** 2 * C2 * S2 * M3 + C2 * S2 * (YY2 - XX2)
                       - C23 * S23 * (XX3 - YY3) - L2 * S2 * S23 * MY3)
            - (d3 ** 2 + 2 * d2 * d3) * MY3 * C3 * L2
            + a2 * (L2 ** 2 * M3 - 2 * L2 * MY3 * S3 + ZZ3 + ZZ2) + a3 * (ZZ3 - L2 * MY3 * S3)
            + g * (L2 * C2 * M3 + C2 * MX2 - MY3 * S23))
    assert tau[2] == pytest.approx(a320, abs=1e-12)
    a321 = (a1 * (L2 ** 2 * C2 ** 2 * M3 - 2 * L2 * C2 * S23 * MY3 + ZZ1 + S23 ** 2 * XX3
                  + S2 ** 2 * XX2 + YY3 * C23 ** 2 + YY2 * C2 ** 2)
            + 2 * d1 * (d2 + d3) * (C23 * S23 * (XX3 - YY3) - L2 * C2 * C23 * MY3)
            + 2 * d1 * d2 * (-L2 ** 2 * C2 * S2 * M3 + L2 * S2 * S23 * MY3
                             + S2 * C2 * (XX2 - YY2)))
    _, _, _, _, _, k123 = _thesis_robot(pattern, 10 + seed, drop=(5, 6))
    assert k123['m'][1][0][2] == pytest.approx(a321, abs=1e-12)
    # with the second chain present, joint 1 carries more than A3.21
    assert abs(tau[1] - a321) > 1e-6


def _limit_box():
    desc = ROBOT.description
    return [(desc.limits[j].lower, desc.limits[j].upper) for j in ROBOT.motor_joints]


_angles = st.tuples(*[st.floats(lo, hi) for lo, hi in _limit_box()])
_rates = st.tuples(*[st.floats(-5.0, 5.0)] * 4)


@settings(max_examples=60, deadline=None)
@given(_angles, _rates, _rates)
def test_property_round_trip_and_positive_inertia_over_the_limits(q, qd, qdd):
    pmin, pmax = ROBOT.description.parallelogram_range
    assume(pmin <= q[1] - q[2] <= pmax)
    q, qd, qdd = np.array(q), np.array(qd), np.array(qdd)
    tau = ROBOT.motor_torques(q, qd, qdd)
    np.testing.assert_allclose(ROBOT.forward_dynamics(q, qd, tau), qdd, atol=1e-9)
    M = ROBOT.mass_matrix(q)
    assert np.linalg.eigvalsh(M).min() > 0.0
    # kinetic energy 0.5 qd^T A qd from the body poses (independent of A)
    e = body_energy(q, qd) - body_energy(q, np.zeros(4))
    assert e == pytest.approx(0.5 * qd @ M @ qd, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize('seed', range(3))
def test_base_reaction_is_rate_of_momentum(seed):
    """
    Check that the base reaction force is the rate of change of the arm's momentum.

    Newton for the whole arm: the force of the base on body 1 equals
    sum m_j (a_Gj - gravity) + the tool force on the environment, with the accelerations of
    the centres of mass from second differences of the body poses along a trajectory.
    """
    w = np.random.default_rng(200 + seed).normal(size=6) * 10.0
    dt = 1e-4
    t = 0.4
    q, qd, qdd = trajectory(t, seed)
    r = ROBOT.joint_reactions(q, qd, qdd, wrench=w)
    gvec = np.array(ROBOT.description.gravity)

    def centres(x):
        f = ROBOT.frames(x)
        return {j: f[j][:3, 3] + f[j][:3, :3] @ b.com_m
                for j, b in ROBOT.inertial_model.bodies.items()}

    cp, c0, cm = (centres(trajectory(t + s, seed)[0]) for s in (dt, 0.0, -dt))
    expected = w[:3].copy()
    for j, b in ROBOT.inertial_model.bodies.items():
        a = (cp[j] - 2 * c0[j] + cm[j]) / dt ** 2
        expected += b.mass_kg * (a - gvec)
    R1 = ROBOT.frames(q)[1][:3, :3]
    np.testing.assert_allclose(R1 @ r.force[1], expected, atol=2e-5 * (1 + abs(expected).max()))


@pytest.mark.parametrize('seed', range(3))
def test_base_reaction_moment_is_rate_of_angular_momentum(seed):
    """
    Check that the base reaction moment is the rate of change of the arm's angular momentum.

    Euler for the whole arm about the base origin O1: the moment of the base on body 1 is
    d/dt sum (r_G x m v_G + I_G w) - sum r_G x m g + (r_tool x f + m) of the tool on the
    environment; momenta from body poses only (differences along the trajectory).
    """
    w = np.random.default_rng(300 + seed).normal(size=6) * 10.0
    dt, h = 1e-4, 1e-6
    t = 0.9
    q, qd, qdd = trajectory(t, seed)
    r = ROBOT.joint_reactions(q, qd, qdd, wrench=w)
    gvec = np.array(ROBOT.description.gravity)
    bodies = ROBOT.inertial_model.bodies

    def momentum(s):
        x, xd, _ = trajectory(s, seed)
        fp, f0, fm = ROBOT.frames(x + h * xd), ROBOT.frames(x), ROBOT.frames(x - h * xd)
        total = np.zeros(3)
        for j, b in bodies.items():
            c0 = f0[j][:3, 3] + f0[j][:3, :3] @ b.com_m
            v = ((fp[j][:3, 3] + fp[j][:3, :3] @ b.com_m)
                 - (fm[j][:3, 3] + fm[j][:3, :3] @ b.com_m)) / (2 * h)
            W = (fp[j][:3, :3] - fm[j][:3, :3]) / (2 * h) @ f0[j][:3, :3].T
            om = np.array([W[2, 1], W[0, 2], W[1, 0]])
            Ic = f0[j][:3, :3] @ b.inertia_com_kg_m2 @ f0[j][:3, :3].T
            total += b.mass_kg * np.cross(c0, v) + Ic @ om
        return total

    dH = (momentum(t + dt) - momentum(t - dt)) / (2 * dt)
    f = ROBOT.frames(q)
    grav = sum(b.mass_kg * np.cross(f[j][:3, 3] + f[j][:3, :3] @ b.com_m, gvec)
               for j, b in bodies.items())
    p_tool = ROBOT.fk(q)[:3, 3]
    expected = dH - grav + np.cross(p_tool, w[:3]) + w[3:]
    np.testing.assert_allclose(f[1][:3, :3] @ r.moment[1], expected,
                               atol=2e-5 * (1 + abs(expected).max()))


@pytest.mark.parametrize('seed', range(3))
def test_inner_reactions_balance_each_subsystem(seed):
    """
    Check that the inner joint reactions balance each subsystem cut at the joints.

    Newton on subsystems cut at the joints, accelerations of the centres of mass from the
    body poses: {forearm 3 + wrist 4} receives f3 (from body 2 at O3) and F7 (from body 6 at
    O7); the coupler 6 receives f6 (from body 5) and -F7; the crank 5 receives f5 and -f6.
    """
    w = np.random.default_rng(400 + seed).normal(size=6) * 10.0
    dt = 1e-4
    t = 1.1
    q, qd, qdd = trajectory(t, seed)
    r = ROBOT.joint_reactions(q, qd, qdd, wrench=w)
    gvec = np.array(ROBOT.description.gravity)
    bodies = ROBOT.inertial_model.bodies
    f = ROBOT.frames(q)

    def com(x, j):
        fr = ROBOT.frames(x)
        return fr[j][:3, 3] + fr[j][:3, :3] @ bodies[j].com_m

    def ma(j):
        c = [com(trajectory(t + s, seed)[0], j) for s in (dt, 0.0, -dt)]
        return bodies[j].mass_kg * ((c[0] - 2 * c[1] + c[2]) / dt ** 2 - gvec)

    base = {j: f[j][:3, :3] @ r.force[j] for j in range(1, 7)}
    F7 = f['7c'][:3, :3] @ r.force[7]
    tol = 2e-5 * (1 + abs(F7).max())
    np.testing.assert_allclose(base[3] + F7 - w[:3], ma(3) + ma(4), atol=tol)
    np.testing.assert_allclose(base[6] - F7, ma(6), atol=tol)
    np.testing.assert_allclose(base[5] - base[6], ma(5), atol=tol)


def test_zero_rotor_inertia_on_the_roll_axis_is_rejected():
    """
    Check that a zero rotor inertia on the roll axis (joint 4) is refused.

    The payload is a point mass on the roll axis z4 (body 4 has no inertia about it), so
    the only inertia joint 4 moves is its rotor's: A44 = Ia4 = rotor inertia * 65.5^2. With
    rotor_inertia_kg_m2 = 0, A(q) is singular at every pose and forward dynamics has no
    solution: the config is refused, naming the key and the value. Joint 2's rotor inertia
    may be 0 (the upper arm, forearm and coupler have inertia about z2).
    """
    import yaml
    from parabot_model import ConfigError
    from parabot_model.description import default_config_path, parse_description
    from parabot_model.robot import Robot
    raw = yaml.safe_load(default_config_path().read_text())
    ia4 = raw['design']['drives']['joint4']
    assert ROBOT.mass_matrix(ROBOT.home)[3, 3] == pytest.approx(
        ia4['rotor_inertia_kg_m2'] * ia4['gear_ratio'] ** 2, rel=1e-12)
    raw['design']['drives']['joint4']['rotor_inertia_kg_m2'] = 0
    with pytest.raises(ConfigError, match=r'^design\.drives\.joint4\.rotor_inertia_kg_m2 = 0\.0: '
                                          r'the mass matrix A\(q\) is singular'):
        Robot(parse_description(raw)).dynamics
    raw['design']['drives']['joint4']['rotor_inertia_kg_m2'] = 7.1e-6
    raw['design']['drives']['joint2']['rotor_inertia_kg_m2'] = 0.0
    robot = Robot(parse_description(raw))
    assert np.linalg.eigvalsh(robot.mass_matrix(ROBOT.home)).min() > 0.0
    tau = np.array([0.1, 0.2, 0.3, 0.4])
    qdd = robot.forward_dynamics(ROBOT.home, Z4, tau)
    np.testing.assert_allclose(robot.motor_torques(ROBOT.home, Z4, qdd), tau, atol=1e-12)


@pytest.mark.parametrize('seed', range(3))
def test_thesis_annex_c_second_chain_tree_torques(seed):
    """
    Check A3.22 (Gamma5) and A3.23 (Gamma6) term by term, with corrections.

    Chain 0-1-5-6 (MS5, MS6 on x, diagonal J), derived by Lagrange in the arm plane (KE of
    body 6 about O6 = d3 x5, its rotation theta5 + theta6, the base spin theta1 about the
    vertical) and compared with the tree Newton-Euler. A3.23 holds as printed in
    d3 MX6 (C6 theta5dd + S6 theta5d^2) and in d3 C5 MX6 (C5 S6 + C6 S5) theta1d^2 (printed
    expanded); corrected: +g C56 MX6 (printed -g, against A3.20's own +g C2 MX2), the
    C56 S56 (YY6 - XX6) term needs theta1d^2 (missing), ZZ6 multiplies theta5dd + theta6dd
    (printed theta5d + theta6d). A3.22 holds in g (C5 (C6 MX6 + MX5) - S5 S6 MX6), g d3 C5 M6,
    -C5 S5 (XX5 - YY5) theta1d^2, ZZ5 theta5dd + ZZ6 (theta5dd + theta6dd) and
    d3 MX6 (C6 (2 theta5dd + theta6dd) - S6 theta6d (2 theta5d + theta6d)); corrected: the
    M6 term is M6 d3^2 (theta5dd + C5 S5 theta1d^2) (printed without d3^2 and with theta6d),
    the MX6 centrifugal term is d3 MX6 (S5 C56 + C5 S56) theta1d^2 (printed garbled: C6^3,
    S6^2 + 1, S5 twice), and -C56 S56 (XX6 - YY6) needs theta1d^2.
    """
    pattern = {1: 2, 2: 0, 3: 1, 5: 0, 6: 0}
    _, b, th, thd, thdd, k = _thesis_robot(pattern, 20 + seed)
    g, L3 = G_T, ROBOT.geometry.d3
    S5, C5 = math.sin(th[4]), math.cos(th[4])
    S6, C6 = math.sin(th[5]), math.cos(th[5])
    S56, C56 = math.sin(th[4] + th[5]), math.cos(th[4] + th[5])
    v1, v5, v6 = thd[0], thd[4], thd[5]
    a5, a6 = thdd[4], thdd[5]
    _, MX5, _, _, XX5, YY5, ZZ5 = _ms(b, 5)
    M6, MX6, _, _, XX6, YY6, ZZ6 = _ms(b, 6)
    a323 = (L3 * MX6 * (C6 * a5 + S6 * v5 ** 2) + ZZ6 * (a5 + a6) + g * C56 * MX6
            + v1 ** 2 * (L3 * C5 * MX6 * (C5 * S6 + C6 * S5) + C56 * S56 * (YY6 - XX6)))
    assert k['m'][6][0][2] == pytest.approx(a323, abs=1e-12)
    a322 = ((ZZ5 + M6 * L3 ** 2) * a5 + ZZ6 * (a5 + a6)
            + L3 * MX6 * (C6 * (2 * a5 + a6) - S6 * v6 * (2 * v5 + v6))
            + g * (C5 * (C6 * MX6 + MX5) - MX6 * S6 * S5) + g * L3 * C5 * M6
            + v1 ** 2 * (-C5 * S5 * (XX5 - YY5) + M6 * L3 ** 2 * C5 * S5
                         + L3 * MX6 * (S5 * C56 + C5 * S56) - C56 * S56 * (XX6 - YY6)))
    assert k['m'][5][0][2] == pytest.approx(a322, abs=1e-12)
    # the printed signs fail: -g C56 MX6 in A3.23, C56 S56 (YY6 - XX6) without theta1d^2
    printed = a323 - 2 * g * C56 * MX6
    assert abs(k['m'][6][0][2] - printed) > 1e-6


def test_thesis_3_26_gravity_sign_with_chapter_4_positive_g():
    """
    Show that the printed V0dot = -g (3.15, 3.16, 3.22, 3.26) makes gravity point up for g > 0.

    Chapter 4 uses a positive g (P = rho g S, g = 9.81). Luh's trick needs V0dot = -gravity =
    (0, 0, +9.81) with z0 up; the printed 3.26 V1dot = (0, 0, -g) with g = +9.81 is the robot
    whose gravity vector is (0, 0, +9.81). That robot's holding torques are -dU/dq, U the
    potential under true gravity from the body poses: gravity pointing up. The corrected
    reading, V0dot = (0, 0, +g), is ours: holding torques +dU/dq.
    """
    from parabot_model.description import default_config_path, parse_description
    from parabot_model.robot import Robot
    from parabot_model.sizing.optimise import load_raw_config
    raw = load_raw_config(default_config_path())
    g_pos = 9.81
    raw['gravity'] = [0.0, 0.0, g_pos]          # V0dot = -gravity = (0, 0, -g): as printed
    printed = Robot(parse_description(raw))
    assert printed.dynamics.gravity[2] == pytest.approx(g_pos)
    q, _, _ = random_states(5, seed=11)
    h = 1e-6

    def potential(x):
        f = ROBOT.frames(x)
        return sum(b.mass_kg * g_pos * (f[j][:3, 3] + f[j][:3, :3] @ b.com_m)[2]
                   for j, b in ROBOT.inertial_model.bodies.items())

    for x in q:
        dU = np.array([(potential(x + h * e) - potential(x - h * e)) / (2 * h)
                       for e in np.eye(4)])
        assert np.abs(dU).max() > 0.5
        np.testing.assert_allclose(printed.motor_torques(x, Z4, Z4, include_friction=False),
                                   -dU, atol=1e-6)
        np.testing.assert_allclose(ROBOT.motor_torques(x, Z4, Z4, include_friction=False),
                                   dU, atol=1e-6)
