"""Jacobian against finite differences of the chain product; singularities; inverse velocity."""

import math
from pathlib import Path
import re

from hypothesis import assume, given, settings, strategies as st
import numpy as np
from parabot_model import load_robot
from parabot_model.differential import (manipulability, position_jacobian_det,
                                        singularity_conditions)
import pytest

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
GEO = ROBOT.geometry
LIM = ROBOT.description.limits
LO = np.array([LIM[j].lower for j in ROBOT.motor_joints])
HI = np.array([LIM[j].upper for j in ROBOT.motor_joints])
PSI_MIN, PSI_MAX = ROBOT.description.parallelogram_range
D2, D4 = 0.4, 0.4   # config/parabot.yaml, tool on the flange (tool_z = 0)


def vee(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2.0


def fd_jacobian(q, h=1e-6):
    """Central differences of the generic chain product: v = dp/dq, w = R vee(R^T dR/dq)."""
    T0 = GEO.fk_generic(q)
    J = np.zeros((6, 4))
    for i in range(4):
        dq = np.zeros(4)
        dq[i] = h
        Tp, Tm = GEO.fk_generic(q + dq), GEO.fk_generic(q - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        dR = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h)
        J[3:, i] = T0[:3, :3] @ vee(T0[:3, :3].T @ dR)
    return J


any_config = st.tuples(*[st.floats(-math.pi, math.pi)] * 4).map(np.array)


@st.composite
def limit_configs(draw):
    t2 = draw(st.floats(LO[1], HI[1]))
    t5 = t2 - draw(st.floats(PSI_MIN, PSI_MAX))
    assume(LO[2] <= t5 <= HI[2])
    return np.array([draw(st.floats(LO[0], HI[0])), t2, t5, draw(st.floats(LO[3], HI[3]))])


@settings(max_examples=150, deadline=None)
@given(any_config)
def test_jacobian_matches_finite_differences(q):
    np.testing.assert_allclose(ROBOT.jacobian(q), fd_jacobian(q), atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_jacobian_frame2_is_rotated_base(q):
    R02 = GEO.frames(q)[2][:3, :3]        # generic chain product
    J0 = fd_jacobian(q)
    J2 = ROBOT.jacobian(q, frame='frame2')
    np.testing.assert_allclose(J2[:3], R02.T @ J0[:3], atol=1e-8)
    np.testing.assert_allclose(J2[3:], R02.T @ J0[3:], atol=1e-8)


def test_batch_jacobian_matches_scalar():
    rng = np.random.default_rng(3)
    Q = rng.uniform(-math.pi, math.pi, size=(20, 4))
    for frame in ('base', 'frame2'):
        JB = ROBOT.jacobian(Q, frame=frame)
        for i in range(len(Q)):
            np.testing.assert_allclose(JB[i], ROBOT.jacobian(Q[i], frame=frame), atol=1e-15)
    with pytest.raises(ValueError):
        ROBOT.jacobian(Q[0], frame='tool')


def test_jacobian_at_home_by_hand():
    # Upper arm vertical (0.4 m), forearm horizontal along +x0 (0.4 m), tool at (0.4, 0, 0.4).
    #  joint1 (about z0): v = z0 x p = (0, 0.4, 0),   w = z0
    #  joint2 (positive = upper arm tilts forward/down): the elbow, and with the parallelogram
    #          the whole forearm, translates along +x0 at 0.4 m/rad, no rotation
    #  joint5 (about y1 = y0): the horizontal forearm dips, tool moves -z0 at 0.4 m/rad, w = y0
    #  joint4 (roll about the forearm axis +x0): v = 0, w = x0
    expected = np.array([
        [0.0, 0.4, 0.0, 0.0],
        [0.4, 0.0, 0.0, 0.0],
        [0.0, 0.0, -0.4, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 1.0, 0.0],
        [1.0, 0.0, 0.0, 0.0]])
    np.testing.assert_allclose(ROBOT.jacobian(ROBOT.home), expected, atol=1e-15)
    # singularity measure: |rho sin psi| / (d2 + d4) = 0.4 * 1 / 0.8
    assert ROBOT.singularity_measure(ROBOT.home) == pytest.approx(0.5, abs=1e-15)


@settings(max_examples=100, deadline=None)
@given(any_config)
def test_position_block_determinant(q):
    # numeric det of the finite-difference position block vs d2 d4 rho sin(psi), i.e. the
    # thesis's 2.64 corrected: d2 d4 C3 (d2 C2 - d4 C5) with theta3 = pi/2 - psi
    det_fd = np.linalg.det(fd_jacobian(q)[:3, :3])
    t2, t5 = q[1], q[2]
    t3 = math.pi / 2 - t2 + t5
    corrected = D2 * D4 * math.cos(t3) * (D2 * math.cos(t2) - D4 * math.cos(t5))
    assert det_fd == pytest.approx(corrected, abs=1e-8)
    assert float(position_jacobian_det(GEO, q)) == pytest.approx(corrected, abs=1e-14)


def test_thesis_determinant_as_printed_is_wrong():
    # thesis 2.64: det = -d3 d4 S3 (C5 d4 - C2 d2). At home psi = 90 deg, theta3 = 0: S3 = 0,
    # the printed form says singular, but the arm has full rank there.
    q = np.array(ROBOT.home)
    t3 = math.pi / 2 - q[1] + q[2]
    d3 = 0.2
    printed = -d3 * D4 * math.sin(t3) * (math.cos(q[2]) * D4 - math.cos(q[1]) * D2)
    assert printed == pytest.approx(0.0, abs=1e-15)
    assert abs(np.linalg.det(fd_jacobian(q)[:3, :3])) > 0.05
    assert np.linalg.matrix_rank(ROBOT.jacobian(q)) == 4
    # det(J J^T) of a 6x4 J vanishes identically (rank <= 4 < 6)
    for qq in np.random.default_rng(0).uniform(-3, 3, size=(5, 4)):
        J = ROBOT.jacobian(qq)
        assert abs(np.linalg.det(J @ J.T)) < 1e-12


def test_singular_configurations():
    # shoulder: rho = 0 with t2 = -2.0, t5 = 2.0 - 2 pi (d2 = d4)
    q_sh = np.array([0.3, -2.0, 2.0 - 2 * math.pi, 0.0])
    assert singularity_conditions(GEO, q_sh)['shoulder_rho_m'] == pytest.approx(0, abs=1e-15)
    sv = np.linalg.svd(fd_jacobian(q_sh)[:3, :3], compute_uv=False)
    assert sv[-1] < 1e-8 and sv[-2] > 0.1
    assert ROBOT.singularity_measure(q_sh) < 1e-15
    # the full 6x4 J keeps rank 4 there (joint1 still turns the roll axis)
    assert np.linalg.svd(ROBOT.jacobian(q_sh), compute_uv=False)[-1] > 0.1
    # elbow: psi = 0 (flat loop; outside the allowed range)
    q_el = np.array([0.3, -1.0, -1.0, 0.0])
    sv = np.linalg.svd(fd_jacobian(q_el)[:3, :3], compute_uv=False)
    assert sv[-1] < 1e-8
    assert ROBOT.singularity_measure(q_el) < 1e-15
    # but not a rank loss of the full J: joint5 also turns the forearm
    assert np.linalg.matrix_rank(ROBOT.jacobian(q_el), tol=1e-8) == 4
    # full J rank 3 only with rho = 0 and cos(t5) = 0 (roll axis on z0): t5 = -pi/2,
    # rho = d2 cos t2 = 0 -> t2 = -pi/2 (arm folded straight up: psi = 0, also elbow-singular)
    q_w = np.array([0.3, -math.pi / 2, -math.pi / 2, 0.0])
    assert np.linalg.matrix_rank(ROBOT.jacobian(q_w), tol=1e-8) == 3
    assert float(manipulability(GEO, q_w)) < 1e-8


@settings(max_examples=100, deadline=None)
@given(limit_configs())
def test_measure_bounded_away_inside_limits(q):
    # inside the parallelogram range |sin psi| >= sin 20 deg: the measure only vanishes with rho
    rho = singularity_conditions(GEO, q)['shoulder_rho_m']
    m = ROBOT.singularity_measure(q)
    assert m >= abs(rho) * math.sin(PSI_MIN) / (D2 + D4) - 1e-15
    assert 0.0 <= m < 1.0


@settings(max_examples=100, deadline=None)
@given(any_config, st.tuples(*[st.floats(-2.0, 2.0)] * 4).map(np.array))
def test_pseudo_inverse_recovers_feasible_velocities(q, qd):
    J = ROBOT.jacobian(q)
    assume(np.linalg.svd(J, compute_uv=False)[-1] > 1e-3)
    twist = J @ qd
    np.testing.assert_allclose(ROBOT.ik_velocity(q, twist), qd, atol=1e-8)
    # Annex B (full column rank, m > n): J+ = (J^T J)^-1 J^T
    Jp = np.linalg.solve(J.T @ J, J.T)
    np.testing.assert_allclose(Jp @ twist, qd, atol=1e-8)
    # Penrose conditions (Annex B A2.1)
    P = np.linalg.pinv(J)
    np.testing.assert_allclose(J @ P @ J, J, atol=1e-10)
    np.testing.assert_allclose(P @ J @ P, P, atol=1e-10)


def test_least_squares_for_infeasible_twist():
    q = np.array([0.2, -1.3, -3.2, 0.4])
    J = ROBOT.jacobian(q)
    twist = np.array([0.1, -0.2, 0.05, 0.3, 0.2, -0.1])
    qd = ROBOT.ik_velocity(q, twist)
    # normal equations: J^T (J qd - twist) = 0
    np.testing.assert_allclose(J.T @ (J @ qd - twist), 0.0, atol=1e-12)


def test_position_only_velocity():
    q = np.array([0.2, -1.3, -3.2, 0.4])
    v = np.array([0.1, -0.2, 0.05])
    qd = ROBOT.ik_velocity(q, v)
    np.testing.assert_allclose(ROBOT.jacobian(q)[:3] @ qd, v, atol=1e-12)
    assert qd[3] == 0.0


def test_damped_least_squares():
    q = np.array([0.2, -1.3, -3.2, 0.4])
    J = ROBOT.jacobian(q)
    twist = np.array([0.1, -0.2, 0.05, 0.3, 0.2, -0.1])
    lam = 0.05
    qd = ROBOT.ik_velocity(q, twist, damping=lam)
    # minimiser of |J qd - twist|^2 + lam^2 |qd|^2: gradient zero
    np.testing.assert_allclose(J.T @ (J @ qd - twist) + lam ** 2 * qd, 0.0, atol=1e-12)
    # tends to the pseudo-inverse as lambda -> 0
    np.testing.assert_allclose(ROBOT.ik_velocity(q, twist, damping=1e-7),
                               ROBOT.ik_velocity(q, twist), atol=1e-6)
    # near the shoulder singularity DLS stays bounded where the pseudo-inverse blows up
    q_sh = np.array([0.3, -2.0, 2.0 - 2 * math.pi + 1e-7, 0.0])
    v = np.array([0.0, 0.1, 0.0])       # tangential: needs a huge joint1 rate
    assert np.abs(ROBOT.ik_velocity(q_sh, v)).max() > 1e3
    assert np.abs(ROBOT.ik_velocity(q_sh, v, damping=0.05)).max() < 10.0


def _near_shoulder(rho, t1=0.3, t2=-2.0):
    """
    Return motor angles with the tool point at signed distance rho from the base axis.

    Motor angles with the tool point at signed distance rho from the base axis:
    rho = d2 cos t2 - L cos t5 (L = d4, no tool offset) solved for t5.
    """
    t5 = -2 * math.pi + math.acos((D2 * math.cos(t2) - rho) / D4)
    return np.array([t1, t2, t5, 0.0])


@pytest.mark.parametrize('rho', [1e-7, 1e-3, 0.02, 0.039, 0.0399999999])
def test_auto_damping_near_the_shoulder_singularity(rho):
    # Position rows: the joint1 column is rho y1 (y1 = (-s1, c1, 0), normal to the arm plane),
    # the joint2 and joint5 columns lie in the arm plane, joint4's is 0. So rho is a singular
    # value with left vector y1 and right vector e1 (joint1), and here the smallest one (the
    # in-plane pair stays away from 0: psi = 131 deg). A tangential velocity v y1 then gets, by
    # the documented rule lambda = 0.04 sqrt(1 - (rho / 0.04)^2),
    # qd = e1 rho v / (rho^2 + lambda^2) (damped least squares along that one direction).
    q = _near_shoulder(rho)
    y1 = np.array([-math.sin(q[0]), math.cos(q[0]), 0.0])
    v = 0.1
    lam = 0.04 * math.sqrt(1.0 - (rho / 0.04) ** 2)
    qd = ROBOT.ik_velocity(q, v * y1, damping='auto')
    np.testing.assert_allclose(qd, [rho * v / (rho ** 2 + lam ** 2), 0.0, 0.0, 0.0],
                               rtol=1e-9, atol=1e-12)
    assert abs(qd[0]) <= v / (2 * lam) * (1 + 1e-12)      # the DLS bound |v| / (2 lambda)


def test_auto_damping_is_the_pseudo_inverse_away_from_singularities():
    twist = np.array([0.1, -0.2, 0.05, 0.3, 0.2, -0.1])
    for q in (np.array(ROBOT.home), np.array([0.2, -1.3, -3.2, 0.4]), _near_shoulder(0.0401)):
        np.testing.assert_allclose(ROBOT.ik_velocity(q, twist, damping='auto'),
                                   ROBOT.ik_velocity(q, twist), atol=1e-12)
        np.testing.assert_allclose(ROBOT.ik_velocity(q, twist[:3], damping='auto'),
                                   ROBOT.ik_velocity(q, twist[:3]), atol=1e-9)
    # continuous where the damping starts (lambda -> 0 as sigma -> 0.04)
    v = np.array([0.0, 0.1, 0.0])
    below = ROBOT.ik_velocity(_near_shoulder(0.04 - 1e-9), v, damping='auto')
    above = ROBOT.ik_velocity(_near_shoulder(0.04 + 1e-9), v, damping='auto')
    np.testing.assert_allclose(below, above, rtol=1e-6, atol=1e-9)
    # exactly on the singularity it stays finite and bounded
    qd = ROBOT.ik_velocity(_near_shoulder(0.0), v, damping='auto')
    assert np.isfinite(qd).all() and np.abs(qd).max() <= 0.1 / (2 * 0.04) + 1e-12


def test_ik_velocity_bad_input():
    with pytest.raises(ValueError):
        ROBOT.ik_velocity(ROBOT.home, np.zeros(5))
    with pytest.raises(ValueError, match='twist'):
        ROBOT.ik_velocity(ROBOT.home, [math.nan, 0, 0, 0, 0, 0])
    for bad in (-1.0, 0.0, math.nan, math.inf, 'automatic', True):
        with pytest.raises(ValueError, match=rf'^damping: expected a number > 0, None or '
                                             rf"'auto', got {re.escape(repr(bad))}$"):
            ROBOT.ik_velocity(ROBOT.home, np.zeros(6), damping=bad)


# ----------------------------------------------------------------- thesis 2.56, 2.59, 2.60
def serial_jacobian(theta, h=1e-6):
    """
    Return the base-frame Jacobian of frame 4 in the serial coordinates, and frame 4's pose.

    Base-frame Jacobian of frame 4 in the serial coordinates (theta1, theta2, theta3,
    theta4) of the main chain (theta3 free), by central differences of the MDH chain.
    """
    def T4(th):
        full = np.zeros(7)
        full[:4] = th
        return GEO.frames_from_angles(full)[4]
    T0 = T4(theta)
    J = np.zeros((6, 4))
    for i in range(4):
        dq = np.zeros(4)
        dq[i] = h
        Tp, Tm = T4(theta + dq), T4(theta - dq)
        J[:3, i] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        J[3:, i] = T0[:3, :3] @ vee(T0[:3, :3].T @ (Tp[:3, :3] - Tm[:3, :3]) / (2 * h))
    return J, T0


@settings(max_examples=50, deadline=None)
@given(any_config)
def test_thesis_2_56_and_2_59_with_corrections(q):
    t1, t2, t5, t4 = q
    t3 = math.pi / 2 - t2 + t5
    J0, T0 = serial_jacobian(np.array([t1, t2, t3, t4]))
    R04 = T0[:3, :3]
    J4 = np.vstack([R04.T @ J0[:3], R04.T @ J0[3:]])
    C2, C3, S3 = math.cos(t2), math.cos(t3), math.sin(t3)
    C4, S4, C5, S5 = math.cos(t4), math.sin(t4), math.cos(t5), math.sin(t5)
    # 2.56 as printed, except entry (2, 1): printed d4 C4 C5 - d2 C2 S4, correct d2 C2 C4
    J4_thesis = np.array([
        [D4 * S4 * C5 - D2 * C2 * S4, -D4 * C4 + D2 * S3 * C4, -D4 * C4, 0],
        [D4 * C4 * C5 - D2 * C2 * C4, D4 * S4 - D2 * S3 * S4, D4 * S4, 0],
        [0, D2 * C3, 0, 0],
        [-C5 * C4, -S4, -S4, 0],
        [C5 * S4, -C4, -C4, 0],
        [S5, 0, 0, 1]])
    np.testing.assert_allclose(J4, J4_thesis, atol=1e-8)
    R02 = GEO.frames(q)[2][:3, :3]
    J2 = np.vstack([R02.T @ J0[:3], R02.T @ J0[3:]])
    # 2.59 as printed, except row 5: printed [-S3 C5 (S4 + C4 S4), S3 (C4 S4 - S4^2),
    # S3 (S4 C4 - S4^2), C3], correct [-C2, 0, 0, C3] (z0 in frame 2 is (-S2, -C2, 0))
    J2_thesis = np.array([
        [0, -C3 * D4, -C3 * D4, 0],
        [0, -S3 * D4 + D2, -S3 * D4, 0],
        [-(C5 * D4 - C2 * D2), 0, 0, 0],
        [-(C3 * C5 + S3 * S5), 0, 0, -S3],
        [-C2, 0, 0, C3],
        [0, 1, 1, 0]])
    np.testing.assert_allclose(J2, J2_thesis, atol=1e-8)
    # 2.60 (theta3' = -theta2' + theta5'): motor Jacobian = serial J times d theta / d q
    Jm = np.column_stack([J0[:, 0], J0[:, 1] - J0[:, 2], J0[:, 2], J0[:, 3]])
    np.testing.assert_allclose(ROBOT.jacobian(q), Jm, atol=1e-8)


def test_thesis_2_56_entry_as_printed_is_wrong():
    q = np.array([0.3, -1.2, -3.0, 0.7])
    t3 = math.pi / 2 - q[1] + q[2]
    J0, T0 = serial_jacobian(np.array([q[0], q[1], t3, q[3]]))
    J4 = T0[:3, :3].T @ J0[:3]
    C2, C4, S4, C5 = math.cos(q[1]), math.cos(q[3]), math.sin(q[3]), math.cos(q[2])
    printed = D4 * C4 * C5 - D2 * C2 * S4
    assert abs(J4[1, 0] - printed) > 1e-2


def test_annex_b_rank_deficient_formula():
    # A2.6: W+ = W2^T (W1^T W W2^T)^-1 W1^T with W11 (r x r) regular, W1 = [W11; W21]
    # (first r columns), W2 = [W11 W12] (first r rows)
    rng = np.random.default_rng(4)
    W = rng.normal(size=(6, 2)) @ rng.normal(size=(2, 4))      # rank 2
    W1, W2 = W[:, :2], W[:2, :]
    Wp = W2.T @ np.linalg.inv(W1.T @ W @ W2.T) @ W1.T
    np.testing.assert_allclose(Wp, np.linalg.pinv(W), atol=1e-10)
