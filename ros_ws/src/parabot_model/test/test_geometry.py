"""Geometry: MDH rows, loop closure (2.7–2.8), direct model (2.9–2.16), RPY (2.17–2.21)."""

import math
from pathlib import Path

from hypothesis import given, settings, strategies as st
import numpy as np
from parabot_model import load_robot
from parabot_model.geometry import mdh_matrix, rotation_angle, rpy_from_matrix, rpy_matrix
import pytest

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
GEO = ROBOT.geometry
D2, D3, D4 = 0.4, 0.2, 0.4

angles = st.floats(-math.pi, math.pi)
any_config = st.tuples(angles, angles, angles, angles).map(np.array)


def rot(axis, a):
    c, s = math.cos(a), math.sin(a)
    if axis == 'x':
        R = [[1, 0, 0], [0, c, -s], [0, s, c]]
    elif axis == 'y':
        R = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    else:
        R = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T = np.eye(4)
    T[:3, :3] = R
    return T


def trans(axis, d):
    T = np.eye(4)
    T['xyz'.index(axis), 3] = d
    return T


@settings(max_examples=50, deadline=None)
@given(angles, st.floats(-1, 1), angles, st.floats(-1, 1))
def test_mdh_matrix_is_the_khalil_kleinfinger_product(alpha, d, theta, r):
    # thesis 2.3: Rot(x, alpha) Trans(x, d) Rot(z, theta) Trans(z, r)
    expected = rot('x', alpha) @ trans('x', d) @ rot('z', theta) @ trans('z', r)
    np.testing.assert_allclose(mdh_matrix(alpha, d, theta, r), expected, atol=1e-15)


def test_thesis_2_5_matrices():
    # 1T2 of thesis 2.5: [[c2, -s2, 0, 0], [0, 0, 1, 0], [-s2, -c2, 0, 0]]
    t = 0.7
    c, s = math.cos(t), math.sin(t)
    np.testing.assert_allclose(mdh_matrix(-math.pi / 2, 0.0, t, 0.0)[:3],
                               [[c, -s, 0, 0], [0, 0, 1, 0], [-s, -c, 0, 0]], atol=1e-15)
    # 3T4: [[c4, -s4, 0, 0], [0, 0, 1, d4], [-s4, -c4, 0, 0]]
    np.testing.assert_allclose(mdh_matrix(-math.pi / 2, 0.0, t, D4)[:3],
                               [[c, -s, 0, 0], [0, 0, 1, D4], [-s, -c, 0, 0]], atol=1e-15)


@settings(max_examples=200, deadline=None)
@given(any_config)
def test_loop_closes(q):
    # frame 7 through the secondary chain 1-5-6-7 == rear end of body 3 via the main chain
    dp, dr = GEO.closure_residual(q)
    assert dp <= 1e-12 and dr <= 1e-12


def _closure_mismatch(theta):
    """Frame 7 through the crank chain 1-5-6-7 minus frame 7 fixed on body 3 (4x4 entries)."""
    f = GEO.frames_from_angles(np.asarray(theta, dtype=float))
    return (f[7] - f['7c']).ravel()


def test_closure_map_by_hand_and_by_finite_differences_of_the_loop():
    theta0, G = GEO.closure_map()
    # thesis 2.8a-c in motor order (q1, q2, q5, q4): theta3 = pi/2 - t2 + t5,
    # theta6 = t2 - t5, theta7 = pi - t2 + t5
    np.testing.assert_allclose(theta0, [0, 0, math.pi / 2, 0, 0, 0, math.pi], atol=1e-15)
    np.testing.assert_allclose(G, [[1, 0, 0, 0], [0, 1, 0, 0], [0, -1, 1, 0], [0, 0, 0, 1],
                                   [0, 0, 1, 0], [0, 1, -1, 0], [0, -1, 1, 0]], atol=1e-15)
    rng = np.random.default_rng(12)
    h = 1e-6
    for q in rng.uniform(-math.pi, math.pi, size=(10, 4)):
        theta = theta0 + G @ q
        np.testing.assert_allclose(theta, GEO.joint_angles(q), atol=1e-12)
        assert np.abs(_closure_mismatch(theta)).max() < 1e-12
        for i in range(4):
            # moving along G's column keeps the loop closed to first order (central
            # differences of the chain products, independent of the closure formulas) ...
            along = (_closure_mismatch(theta + h * G[:, i])
                     - _closure_mismatch(theta - h * G[:, i])) / (2 * h)
            assert np.abs(along).max() < 1e-8, (q, i)
        for k in (1, 4):
            # ... while turning joint2 or joint5 alone (passive joints held) opens it
            e = np.zeros(7)
            e[k] = 1.0
            alone = (_closure_mismatch(theta + h * e) - _closure_mismatch(theta - h * e)) / (2 * h)
            assert np.abs(alone).max() > 0.05, (q, k)


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_parallelogram_relations(q):
    f = GEO.frames(q)
    # 5A3 = rot(z, pi/2) (thesis 2.7a) and 2A6 = I (2.7b, as corrected: rot(z, 0))
    A53 = f[5][:3, :3].T @ f[3][:3, :3]
    np.testing.assert_allclose(A53, rot('z', math.pi / 2)[:3, :3], atol=1e-12)
    A26 = f[2][:3, :3].T @ f[6][:3, :3]
    np.testing.assert_allclose(A26, np.eye(3), atol=1e-12)
    # the four corners O2 (= O5), O3, O7 (rear end of body 3), O6 form a parallelogram:
    # O3 - O2 = O7 - O6 (upper arm = coupler), O6 - O5 = O7 - O3 (crank = rear span)
    O2, O3, O6, O7 = (f[k][:3, 3] for k in (2, 3, 6, 7))
    np.testing.assert_allclose(O3 - O2, O7 - O6, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(O3 - O2), D2, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(O6 - O2), D3, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_closed_form_fk_matches_chain_product(q):
    np.testing.assert_allclose(GEO.fk(q), GEO.fk_generic(q), atol=1e-14)


def test_batch_fk_matches_chain_product():
    Q = np.random.default_rng(5).uniform(-4, 4, size=(50, 4))
    np.testing.assert_allclose(GEO.fk(Q), GEO.fk_generic(Q), atol=1e-14)


def test_home_pose_by_hand():
    T = ROBOT.fk(ROBOT.home)
    np.testing.assert_allclose(T[:3, 3], [0.4, 0.0, 0.4], atol=1e-15)
    np.testing.assert_allclose(T[:3, 2], [1.0, 0.0, 0.0], atol=1e-15)   # z_tool forward
    np.testing.assert_allclose(T[:3, 0], [0.0, 0.0, 1.0], atol=1e-15)   # x_tool up


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_thesis_position_equations(q):
    # thesis 2.12 with the serial theta3 (OCR garble of 2.12c fixed: S2.S3 - C2.C3):
    # Px = C1 ((-C2 S3 - S2 C3) d4 + d2 C2), Py = S1 (...), Pz = (S2 S3 - C2 C3) d4 - d2 S2
    t1, t2, t5 = q[0], q[1], q[2]
    t3 = math.pi / 2 - t2 + t5                                   # thesis 2.8a
    C1, S1, C2, S2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
    C3, S3 = math.cos(t3), math.sin(t3)
    w = (-C2 * S3 - S2 * C3) * D4 + D2 * C2
    p = GEO.fk_generic(q)[:3, 3]
    np.testing.assert_allclose(p, [C1 * w, S1 * w, (S2 * S3 - C2 * C3) * D4 - D2 * S2],
                               atol=1e-14)
    # 2.53, 2.54: C2 S3 + C3 S2 = C5, S2 S3 - C2 C3 = S5
    assert C2 * S3 + C3 * S2 == pytest.approx(math.cos(t5), abs=1e-14)
    assert S2 * S3 - C2 * C3 == pytest.approx(math.sin(t5), abs=1e-14)


rpy_angles = st.tuples(angles, st.floats(-math.pi / 2, math.pi / 2), angles)


@settings(max_examples=200, deadline=None)
@given(rpy_angles)
def test_rpy_round_trip(rpy):
    R = rpy_matrix(*rpy)
    roll, pitch, yaw = rpy_from_matrix(R)
    np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw), R, atol=1e-12)
    # 2.18: -S(phi) sx + C(phi) sy = 0
    assert -math.sin(yaw) * R[0, 0] + math.cos(yaw) * R[1, 0] == pytest.approx(0, abs=1e-12)
    # 2.19b: the second solution (roll + pi, pi - pitch, yaw + pi) gives the same matrix
    np.testing.assert_allclose(rpy_matrix(roll + math.pi, math.pi - pitch, yaw + math.pi), R,
                               atol=1e-12)


def test_rpy_matrix_is_thesis_2_17():
    # R = Rz(phi) Ry(beta) Rx(psi)
    roll, pitch, yaw = 0.3, -0.4, 1.1
    expected = rot('z', yaw) @ rot('y', pitch) @ rot('x', roll)
    np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw), expected[:3, :3], atol=1e-15)


@pytest.mark.parametrize('pitch', [math.pi / 2, -math.pi / 2])
def test_rpy_singular_case(pitch):
    # sx = sy = 0: only yaw -+ roll is defined; yaw is set, the matrix is still reproduced
    R = rpy_matrix(0.7, pitch, -0.4)
    assert math.hypot(R[0, 0], R[1, 0]) < 1e-15
    roll, p, yaw = rpy_from_matrix(R, yaw_if_singular=0.25)
    assert yaw == 0.25 and p == pytest.approx(pitch, abs=1e-12)
    np.testing.assert_allclose(rpy_matrix(roll, p, yaw), R, atol=1e-12)


def test_rotation_angle_near_zero_and_pi():
    for a in (1e-10, 0.5, math.pi - 1e-9):
        assert rotation_angle(rot('y', a)[:3, :3]) == pytest.approx(a, rel=1e-7)


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_thesis_orientation_equations_with_corrections(q):
    # thesis 2.10 / 2.14–2.16 with the serial theta3; A = C2 C3 - S2 S3, B = C2 S3 + S2 C3.
    # Corrected OCR/typing slips: r2 = S1 C4 - C1 A S4 (printed C4.S4 - ...), r3 = -C1 B
    # (printed C1 (-C2.C3 - S2.C3)), r6 = -A S1 S4 - C1 C4 (printed (C2.C3 - S2.C3)).
    t1, t2, t5, t4 = q
    t3 = math.pi / 2 - t2 + t5
    C1, S1, C4, S4 = math.cos(t1), math.sin(t1), math.cos(t4), math.sin(t4)
    C2, S2, C3, S3 = math.cos(t2), math.sin(t2), math.cos(t3), math.sin(t3)
    A, B = C2 * C3 - S2 * S3, C2 * S3 + S2 * C3
    expected = np.array([
        [S1 * S4 + C1 * A * C4, S1 * C4 - C1 * A * S4, -C1 * B],
        [A * C4 * S1 - C1 * S4, -A * S1 * S4 - C1 * C4, -B * S1],
        [-B * C4, B * S4, S2 * S3 - C2 * C3]])
    np.testing.assert_allclose(GEO.fk_generic(q)[:3, :3], expected, atol=1e-14)


def test_thesis_7T3_as_printed_does_not_close():
    # thesis 2.6 prints 7T3 = Rz(theta3) with translation (-d3, 0, 0); the loop closes with
    # the constant 7T3 = Tx(d3) Rz(-pi/2) of config/parabot.yaml instead (test_loop_closes)
    q = np.array([0.2, -1.1, -2.9, 0.3])
    f = GEO.frames(q)
    t3 = math.pi / 2 - q[1] + q[2]
    printed = mdh_matrix(0.0, 0.0, t3, 0.0)
    printed[0, 3] = -D3
    assert np.abs(f[7] @ printed - f[3]).max() > 0.1
    constant = mdh_matrix(0.0, D3, -math.pi / 2, 0.0)
    np.testing.assert_allclose(f[7] @ constant, f[3], atol=1e-12)


def test_polyline_distance_by_hand():
    """Distances to an L-shaped polyline (0,0,0) -> (1,0,0) -> (1,1,0), computed by hand."""
    from parabot_model.geometry import polyline_distance
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    p = np.array([[0.5, 0.3, 0.0],      # above the first segment: 0.3
                  [-0.3, 0.0, 0.4],     # beyond its start: |(-0.3, 0, 0.4)| = 0.5
                  [1.2, 0.5, 0.0],      # beside the second segment: 0.2
                  [0.8, 0.1, 0.0],      # nearer the first (0.1) than the second (0.2)
                  [2.0, 2.0, 0.0]])     # beyond the end: |(1, 1, 0)| = sqrt 2
    np.testing.assert_allclose(polyline_distance(p, pts),
                               [0.3, 0.5, 0.2, 0.1, math.sqrt(2.0)], atol=1e-15)
    # one segment, one point
    np.testing.assert_allclose(polyline_distance([0.5, 2.0, 0.0], pts[:2]), [2.0], atol=1e-15)
