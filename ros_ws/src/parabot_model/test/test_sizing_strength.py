"""Beam internal loads and loop statics against hand calculations (thesis §4.4–4.5)."""

import math

import numpy as np
from parabot_model.inertia import Material
from parabot_model.robot import load_robot
from parabot_model.sizing.beam import BeamLoads, internal_loads, stresses
from parabot_model.sizing.loads import ArmDesign, LoopLoads, plane_pose, solve_loop
from parabot_model.sizing.sections import RoundTube, SquareTube
from parabot_model.sizing.strength import check_pose, minimum_outer_size
import pytest

G = 9.81
ALU = Material('aluminium', 2700.0, 70e9, 250e6)
THESIS_SECTIONS = {'body3': RoundTube(0.064, 0.060), 'body6': SquareTube(0.026, 0.020),
                   'body2': SquareTube(0.074, 0.070), 'body5': SquareTube(0.014, 0.010)}
THESIS = ArmDesign(0.4, 0.2, 0.4, THESIS_SECTIONS, ALU)
HOME = (-math.pi / 2, -math.pi)
K = {'body2': 2.0, 'body6': 1.0}


def test_cantilever_moment_and_stress():
    P, L = 50.0, 0.5
    beam = BeamLoads(length_m=L)
    beam.add_point(0.0, (0.0, P, 0.0), (0.0, 0.0, P * L))   # clamp reaction
    beam.add_point(L, (0.0, -P, 0.0))
    il = internal_loads(beam)
    M = il.bending_nm[:, 1]
    assert np.max(np.abs(M)) == pytest.approx(P * L, rel=1e-9)
    assert np.allclose(np.abs(M), P * (L - il.s_m), atol=1e-9)
    assert np.allclose(np.abs(il.shear_n[:-1, 0]), P)
    sec = RoundTube(0.03, 0.026)
    st = stresses(il, sec)
    second_moment = math.pi / 64 * (0.03 ** 4 - 0.026 ** 4)
    assert st.normal_pa == pytest.approx(P * L * 0.015 / second_moment, rel=1e-9)
    f, m = beam.residual
    assert np.allclose(f, 0.0) and np.allclose(m, 0.0)


def test_simply_supported_uniform_load_ql2_over_8():
    q, L = 120.0, 0.8
    beam = BeamLoads(length_m=L)
    beam.add_point(0.0, (0.0, q * L / 2, 0.0))
    beam.add_point(L, (0.0, q * L / 2, 0.0))
    beam.add_uniform((0.0, -q, 0.0))
    il = internal_loads(beam, n_points=401)
    assert np.max(np.abs(il.bending_nm[:, 1])) == pytest.approx(q * L ** 2 / 8, rel=1e-9)
    # an unbalanced beam leaves a residual
    beam.add_point(L / 2, (0.0, -1.0, 0.0))
    assert beam.residual[0][1] == pytest.approx(-1.0)


def test_axial_sign_tension_positive():
    beam = BeamLoads(length_m=1.0)
    beam.add_point(0.0, (-10.0, 0.0, 0.0))
    beam.add_point(1.0, (10.0, 0.0, 0.0))
    assert np.allclose(internal_loads(beam).axial_n[1:-1], 10.0)


def test_thesis_home_reactions_by_hand():
    """Thesis 4.3–4.5 (with 4.5's double pi removed): body 3 on two supports, at home."""
    P = 1.0 * G
    S3 = math.pi / 4 * (0.064 ** 2 - 0.060 ** 2)
    P3 = 2700 * G * S3 * 0.6
    L1, L2 = 0.2, 0.4
    R2 = (P3 / 2 + P) * (L1 + L2) / L1
    R1 = R2 - P3 - P
    sol = solve_loop(THESIS, *HOME, LoopLoads(gravity_m_s2=G, payload_kg=1.0))
    F23, F63 = sol.pin_forces_n['F23'], sol.pin_forces_n['F63']
    assert F23 == pytest.approx([0.0, R2], abs=1e-9)      # body 2 pushes the elbow up
    assert F63 == pytest.approx([0.0, -R1], abs=1e-9)     # body 6 pulls the rear end down
    assert R2 == pytest.approx(38.716, abs=1e-3) and R1 == pytest.approx(22.715, abs=1e-3)
    # upper arm vertical: no motor-2 torque; crank: coupler (tension R1 minus its weight)
    # lifts the tip at d3 behind O2, its own weight acts at d3/2
    P6 = 2700 * G * (0.026 ** 2 - 0.020 ** 2) * 0.4
    P5 = 2700 * G * (0.014 ** 2 - 0.010 ** 2) * 0.2
    assert sol.tau2_nm == pytest.approx(0.0, abs=1e-9)
    assert abs(sol.tau5_nm) == pytest.approx((R1 - P6) * 0.2 - P5 * 0.1, rel=1e-9)
    # largest bending moment of body 3 at the elbow: P L2 + q L2^2 / 2 (front overhang)
    il = internal_loads(sol.beams['body3'])
    q = P3 / 0.6
    assert np.max(np.abs(il.bending_nm[:, 1])) == pytest.approx(P * L2 + q * L2 ** 2 / 2,
                                                                rel=1e-7)
    # body 2 compression at its base: R2 + own weight (thesis 4.21)
    P2 = 2700 * G * (0.074 ** 2 - 0.070 ** 2) * 0.4
    il2 = internal_loads(sol.beams['body2'])
    assert -np.min(il2.axial_n) == pytest.approx(R2 + P2, rel=1e-9)


def test_static_torques_are_the_gradient_of_gravity_potential():
    """Virtual work: tau_j = dU/dq_j, U from the masses' heights computed here by hand."""
    d = THESIS.replace(wrist_mass_kg=0.6)
    m = {b: 2700 * d.sections[b].area_m2 * d.length_m(b) for b in THESIS_SECTIONS}

    def U(t2, t5):
        e2 = np.array([math.cos(t2), -math.sin(t2)])
        e5 = np.array([math.cos(t5), -math.sin(t5)])
        O3 = 0.4 * e2
        mids = {'body2': 0.2 * e2, 'body5': 0.1 * e5, 'body6': 0.2 * e5 + 0.2 * e2,
                'body3': O3 + 0.1 * (-e5)}     # rear end O3 + 0.2 e5, wrist O3 - 0.4 e5
        h = sum(m[b] * mids[b][1] for b in m)
        return G * (h + (1.0 + 0.6) * (O3 - 0.4 * e5)[1])

    loads = LoopLoads(gravity_m_s2=G, payload_kg=1.0)
    h = 1e-6
    for t2, t5 in [HOME, (-1.0, -2.5), (-2.6, -4.2), (-0.5, -2.2)]:
        sol = solve_loop(d, t2, t5, loads)
        assert sol.tau2_nm == pytest.approx((U(t2 + h, t5) - U(t2 - h, t5)) / (2 * h),
                                            abs=1e-6)
        assert sol.tau5_nm == pytest.approx((U(t2, t5 + h) - U(t2, t5 - h)) / (2 * h),
                                            abs=1e-6)


def test_plane_pose_matches_the_robot_fk():
    robot = load_robot()
    rng = np.random.default_rng(3)
    d = THESIS.replace(d2_m=robot.geometry.d2, d3_m=robot.geometry.d3,
                       d4_m=robot.geometry.d4, tool_z_m=robot.geometry.tool_z)
    for _ in range(5):
        t2, t5 = rng.uniform(-2.5, -0.5), rng.uniform(-4.0, -2.2)
        T = robot.fk([0.0, t2, t5, 0.0])
        p = plane_pose(d, t2, t5).points['T']
        assert p == pytest.approx([T[0, 3], T[2, 3]], abs=1e-12)


def test_thesis_minimum_sections():
    """
    Check the minimum sections of bodies 3 and 6 against thesis §4.5.

    Thesis §4.5: with d = 60 mm, D >= 0.06002 m (we get 60.022 mm); body 6 with b = 20 mm,
    a >= 20.005 mm.
    By hand (thin wall, own weight negligible at the minimum): body 3 needs
    pi/32 (D^4 - d^4)/D >= M / (sigma_e/Fs) with M = P L2 = 3.924 N.m.
    """
    loads = LoopLoads(gravity_m_s2=G, payload_kg=1.0)
    D = minimum_outer_size(THESIS, 'body3', 0.060, *HOME, loads, 2.0, K)
    Z = 3.924 / 125e6
    # (D^4 - d^4)/D ~ 4 d^2 (D - d) for a thin wall
    assert D - 0.060 == pytest.approx(Z * 32 / math.pi / (4 * 0.060 ** 2), rel=0.01)
    assert D == pytest.approx(0.06002, abs=5e-6)
    a6 = minimum_outer_size(THESIS, 'body6', 0.020, *HOME, loads, 2.0, K)
    R1 = 22.715
    assert a6 == pytest.approx(math.sqrt(0.020 ** 2 + R1 / 125e6), rel=1e-6)


def thesis_home_r1_r2():
    """R1, R2 of thesis 4.3–4.4 (one pi in 4.5), by hand."""
    P = 1.0 * G
    P3 = 2700 * G * math.pi / 4 * (0.064 ** 2 - 0.060 ** 2) * 0.6
    R2 = (P3 / 2 + P) * 0.6 / 0.2
    return R2 - P3 - P, R2


def test_thesis_minimum_section_body2_compression_by_hand():
    """
    Check by hand the minimum section of body 2 in pure compression (thesis 4.38).

    Thesis 4.38, body 2 (square tube, b = 70 mm) at home: the upper arm is vertical and
    both forces on it (elbow, and through the two-force coupler) are vertical, so it is in
    pure compression, largest at its base: Fc = R2 + P2 with P2 = rho g (a^2 - b^2) d2.
    Fs Fc / (a^2 - b^2) = sigma_e gives
        a_min^2 = b^2 + (Fs R2 / sigma_e) / (1 - Fs rho g d2 / sigma_e)  -> 70.0022 mm.
    Without Fs (sigma <= sigma_e): 70.0011 mm, the thesis's printed 0.070001 m.
    """
    _, R2 = thesis_home_r1_r2()
    b, rho_g_l, sig = 0.070, 2700 * G * 0.4, 250e6
    a_hand = math.sqrt(b ** 2 + (2.0 * R2 / sig) / (1.0 - 2.0 * rho_g_l / sig))
    a2 = minimum_outer_size(THESIS, 'body2', b, *HOME,
                            LoopLoads(gravity_m_s2=G, payload_kg=1.0), 2.0, K)
    assert a2 == pytest.approx(a_hand, abs=2e-8)
    assert a2 * 1e3 == pytest.approx(70.0022, abs=1e-4)
    a_no_fs = math.sqrt(b ** 2 + (R2 / sig) / (1.0 - rho_g_l / sig))
    assert round(a_no_fs, 6) == pytest.approx(0.070001, abs=1e-12)     # the printed value
    assert round(a2, 6) == pytest.approx(0.070002, abs=1e-12)


def test_thesis_minimum_section_body5_bending_by_hand():
    """
    Check by hand the minimum section of body 5 in bending (thesis 4.39 corrected).

    Thesis 4.39 corrected, body 5 (square tube, b = 10 mm, length d3 = 0.2 m) at home: a
    horizontal cantilever from the motor-5 shaft, its tip lifted by the coupler's tension at
    its lower end, R1 - P6 (P6 the coupler weight), its own weight q = rho g (a^2 - b^2) down.
    At the shaft M = (R1 - P6) d3 - q d3^2 / 2 and V = (R1 - P6) - q d3 (no axial force: the
    coupler is vertical). Bending about an axis parallel to a side: sigma = M (a/2) / I5,
    I5 = (a^4 - b^4) / 12. a_min solves 6 M(a) a / (a^4 - b^4) = sigma_e / Fs (one root:
    the left side falls with a); bisection on this formula alone -> 10.46 mm. The shear at
    a_min, even at 3x its mean V / (a^2 - b^2), is far below sigma_e / (sqrt(3) Fs), so bending
    governs.
    """
    R1, _ = thesis_home_r1_r2()
    P6 = 2700 * G * (0.026 ** 2 - 0.020 ** 2) * 0.4
    b, d3, allow = 0.010, 0.2, 125e6

    def sigma(a):
        q = 2700 * G * (a ** 2 - b ** 2)
        return 6.0 * ((R1 - P6) * d3 - q * d3 ** 2 / 2) * a / (a ** 4 - b ** 4)

    lo, hi = 0.0101, 0.02
    assert sigma(lo) > allow > sigma(hi)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sigma(mid) > allow else (lo, mid)
    a5 = minimum_outer_size(THESIS, 'body5', b, *HOME,
                            LoopLoads(gravity_m_s2=G, payload_kg=1.0), 2.0, K)
    assert a5 == pytest.approx(hi, abs=2e-8)
    assert a5 * 1e3 == pytest.approx(10.46, abs=5e-3)
    V = (R1 - P6) - 2700 * G * (a5 ** 2 - b ** 2) * d3
    assert 3.0 * V / (a5 ** 2 - b ** 2) < 0.1 * 250e6 / (math.sqrt(3.0) * 2.0)


def test_checks_pass_for_thesis_design_and_fail_when_overloaded():
    ok = check_pose(THESIS, *HOME, LoopLoads(gravity_m_s2=G, payload_kg=1.0), 2.0, K)
    assert all(c.utilisation < 1.0 for c in ok.values())
    bad = check_pose(THESIS, *HOME, LoopLoads(gravity_m_s2=G, payload_kg=200.0), 2.0, K)
    # crank: M ~ R1 d3 with R1 ~ 200 g d4/d3: sigma ~ 785 N.m * 7 mm / 2.37e-9 m^4 >> 125 MPa
    assert bad['body5'].utilisation > 1.0 and bad['body5'].margin < 0.0


def test_parallelogram_decouples_gravity_torques():
    """
    Check that the parallelogram decouples the gravity torques of motors 2 and 5.

    A parallelogram arm's potential splits U(q2, q5) = f(q2) + g(q5): the static torque of
    motor 2 does not depend on q5 and that of motor 5 not on q2.
    """
    d = THESIS.replace(wrist_mass_kg=0.6)
    loads = LoopLoads(gravity_m_s2=G, payload_kg=1.0)
    a = solve_loop(d, -1.0, -2.5, loads)
    b = solve_loop(d, -1.0, -3.9, loads)
    c = solve_loop(d, -2.2, -2.5, loads)
    assert a.tau2_nm == pytest.approx(b.tau2_nm, abs=1e-12)
    assert a.tau5_nm == pytest.approx(c.tau5_nm, abs=1e-12)
    assert a.tau2_nm != pytest.approx(c.tau2_nm)
