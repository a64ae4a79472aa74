"""
Inverse geometric model: round trips, branches, limits, reasons, closest orientation.

Poses are built with the generic MDH chain product (Geometry.fk_generic), independent of the
closed forms used by ik.py; expected failures come from hand calculations in the comments.
"""

import math
from pathlib import Path
import re

from hypothesis import assume, given, settings, strategies as st
import numpy as np
from parabot_model import ik, load_robot
from parabot_model.description import parse_description
from parabot_model.geometry import rotation_angle
from parabot_model.robot import Robot
import pytest
import yaml

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
GEO = ROBOT.geometry
LIM = ROBOT.description.limits
LO = np.array([LIM[j].lower for j in ROBOT.motor_joints])
HI = np.array([LIM[j].upper for j in ROBOT.motor_joints])
PSI_MIN, PSI_MAX = ROBOT.description.parallelogram_range


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pose(p, R=np.eye(3)):
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def pose_errors(q, T):
    A = GEO.fk_generic(np.asarray(q))
    return (float(np.linalg.norm(A[:3, 3] - T[:3, 3])),
            float(rotation_angle(A[:3, :3].T @ T[:3, :3])))


@st.composite
def motor_configs(draw):
    """Uniform over the joint-limit box, restricted to the allowed parallelogram range."""
    t1 = draw(st.floats(LO[0], HI[0]))
    t2 = draw(st.floats(LO[1], HI[1]))
    psi = draw(st.floats(PSI_MIN, PSI_MAX))
    t5 = t2 - psi
    assume(LO[2] <= t5 <= HI[2])
    t4 = draw(st.floats(LO[3], HI[3]))
    return np.array([t1, t2, t5, t4])


# ----------------------------------------------------------------- round trips
@settings(max_examples=200, deadline=None)
@given(motor_configs())
def test_fk_ik_round_trip_all_solutions(q):
    T = GEO.fk_generic(q)
    res = ROBOT.ik(T, seed=q)
    assert res.success, (res.reason, res.message)
    assert res.reason == ik.REASON_OK
    # the seed itself is an exact solution, so it comes first
    assert np.max(np.abs(res.solutions[0] - q)) <= 1e-9
    assert res.position_error <= 1e-9 and res.orientation_error <= 1e-9
    for sol in res.solutions:
        assert ROBOT.within_limits(sol), ROBOT.check_limits(sol).message
        dp, dr = GEO.closure_residual(sol)
        assert dp <= 1e-12 and dr <= 1e-12
        e_pos, e_rot = pose_errors(sol, T)
        assert e_pos <= 1e-9
    # solutions reaching the orientation exactly come first; any other one (the other
    # shoulder) has a reported residual equal to its true orientation error
    for sol, res_angle in zip(res.solutions, res.orientation_errors):
        assert abs(pose_errors(sol, T)[1] - res_angle) <= 1e-9


@settings(max_examples=200, deadline=None)
@given(motor_configs())
def test_position_only_round_trip(q):
    p = GEO.fk_generic(q)[:3, 3]
    res = ROBOT.ik(p, seed=q, position_only=True)
    assert res.success
    assert np.max(np.abs(res.solutions[0] - q)) <= 1e-9
    assert math.isnan(res.orientation_error)
    for sol in res.solutions:
        assert np.linalg.norm(GEO.fk_generic(sol)[:3, 3] - p) <= 1e-9
        assert ROBOT.within_limits(sol)


def test_home_pose_hand_values():
    # home: upper arm up (d2 = 0.4), forearm forward (d4 = 0.4): tool at (0.4, 0, 0.4),
    # z_tool along +x0, x_tool along +z0 (config comments)
    T = pose([0.4, 0.0, 0.4], np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]))
    res = ROBOT.ik(T)
    assert res.success
    np.testing.assert_allclose(res.solutions[0], [0.0, -math.pi / 2, -math.pi, 0.0], atol=1e-12)
    # joint4 = 0: 0 +- 2 pi is outside +-270 deg, so one solution only; the back shoulder
    # needs joint1 = pi (outside +-170 deg)
    assert len(res.solutions) == 1
    back = [b for b in res.branches if b.shoulder == 'back' and b.elbow == 'open'][0]
    assert back.status == ik.REASON_JOINT_LIMITS and 'joint1' in back.message
    # rho = 0.4, sin(psi) = 1: measure = 0.4 / 0.8
    assert res.singularity_measure == pytest.approx(0.5, abs=1e-12)


def test_wrist_roll_two_windows_and_seed_order():
    # joint4 spans [-3 pi / 2, 3 pi / 2]: t4 = 2.0 and 2.0 - 2 pi both fit
    q = np.array([0.3, -1.2, -3.0, 2.0])
    T = GEO.fk_generic(q)
    res = ROBOT.ik(T, seed=q)
    t4s = sorted(s[3] for s in res.solutions if abs(s[0] - 0.3) < 1e-9)
    np.testing.assert_allclose(t4s, [2.0 - 2 * math.pi, 2.0], atol=1e-9)
    res2 = ROBOT.ik(T, seed=[0.3, -1.2, -3.0, -4.0])
    assert res2.solutions[0][3] == pytest.approx(2.0 - 2 * math.pi, abs=1e-9)
    # |t4| < pi/2: only one window
    q1 = np.array([0.3, -1.2, -3.0, 0.5])
    res1 = ROBOT.ik(GEO.fk_generic(q1), seed=q1)
    assert sum(abs(s[0] - 0.3) < 1e-9 for s in res1.solutions) == 1


def test_both_shoulders_when_wrist_near_axis():
    # wrist close to z0 behind the base: the back shoulder (joint1 + pi, rho < 0) also fits
    q = np.array([-2.331, -2.537, -3.905, 0.5])
    p = GEO.fk_generic(q)[:3, 3]
    res = ROBOT.ik(p, seed=q, position_only=True)
    t1s = sorted({round(float(s[0]), 9) for s in res.solutions})
    assert len(t1s) == 2
    assert t1s[1] - t1s[0] == pytest.approx(math.pi, abs=1e-9)
    for sol in res.solutions:
        assert np.linalg.norm(GEO.fk_generic(sol)[:3, 3] - p) <= 1e-12
    shoulders = {b.shoulder for b in res.branches if b.status == ik.REASON_OK}
    assert shoulders == {'front', 'back'}


@settings(max_examples=100, deadline=None)
@given(motor_configs())
def test_crossed_elbow_never_a_solution(q):
    res = ROBOT.ik(GEO.fk_generic(q), seed=q)
    for b in res.branches:
        if b.elbow == 'crossed':
            assert b.status == ik.REASON_PARALLELOGRAM
            assert b.n_solutions == 0
            # psi' = -psi: the mirrored elbow is the crossed loop
            assert b.q[1] - b.q[2] == pytest.approx(-(q[1] - q[2]), abs=1e-9)
    for sol in res.solutions:
        assert PSI_MIN - 1e-12 <= sol[1] - sol[2] <= PSI_MAX + 1e-12


# ----------------------------------------------------------------- failures
def test_out_of_reach():
    # |p| = 0.9 > d2 + d4 = 0.8
    res = ROBOT.ik(pose([0.9, 0.0, 0.0]))
    assert not res.success and res.reason == ik.REASON_OUT_OF_REACH
    assert res.solutions == () and res.q is None
    assert '0.9' in res.message


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, 2 * math.pi), st.floats(-1.0, 1.0), st.floats(0.8 + 1e-9, 10.0))
def test_outside_sphere_rejected(azimuth, cz, radius):
    sz = math.sqrt(1.0 - cz * cz)
    p = radius * np.array([sz * math.cos(azimuth), sz * math.sin(azimuth), cz])
    res = ROBOT.ik(p, position_only=True)
    assert not res.success and res.reason == ik.REASON_OUT_OF_REACH


def test_too_close_is_parallelogram_limit():
    # |p| = 2 * 0.4 * sin(psi / 2); |p| = 0.1 m gives psi = 14.4 deg < 20 deg
    res = ROBOT.ik(pose([0.1, 0.0, 0.0]), position_only=True)
    assert not res.success and res.reason == ik.REASON_PARALLELOGRAM
    assert 'parallelogram angle' in res.message


def test_full_extension_is_singular():
    # |p| = 0.8: psi = pi, the flat loop
    res = ROBOT.ik(np.array([0.0, 0.8, 0.0]), position_only=True)
    assert not res.success and res.reason == ik.REASON_SINGULAR


def test_shoulder_point_is_singular():
    # |p| = 0 = |d2 - d4|: psi = 0, the loop folded flat
    res = ROBOT.ik(np.zeros(3), position_only=True)
    assert not res.success and res.reason == ik.REASON_SINGULAR
    B = ROBOT.ik(np.zeros((2, 3)), position_only=True)
    assert B.reason.tolist() == [ik.REASON_SINGULAR] * 2


def test_below_the_base_is_joint_limit():
    # p = (0.3, 0, -0.5): |p| = 0.583, psi = 2 asin(0.583 / 0.8) = 93.6 deg (allowed);
    # elbow offset (pi - psi)/2 = 43.2 deg, so joint2 = atan2(0.5, 0.3) - 43.2 deg = +15.8 deg
    # (front) or atan2(0.5, -0.3) - 43.2 deg = 77.8 deg (back): both outside [-160, -20] deg
    res = ROBOT.ik(np.array([0.3, 0.0, -0.5]), position_only=True)
    assert not res.success and res.reason == ik.REASON_JOINT_LIMITS
    front = [b for b in res.branches if b.shoulder == 'front' and b.elbow == 'open'][0]
    assert front.q[1] == pytest.approx(math.radians(15.82), abs=2e-3)
    assert 'joint2' in front.message


@settings(max_examples=100, deadline=None)
@given(st.floats(LO[0], HI[0]), st.floats(LO[1], HI[1]), st.floats(LO[2], HI[2]),
       st.floats(LO[3], HI[3]))
def test_configurations_outside_limits_never_returned(t1, t2, t5, t4):
    q = np.array([t1, t2, t5, t4])
    res = ROBOT.ik(GEO.fk_generic(q), seed=q)
    for sol in res.solutions:
        assert ROBOT.within_limits(sol)
    if not ROBOT.within_limits(q):
        assert all(np.max(np.abs(s - q)) > 1e-6 for s in res.solutions)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    T = GEO.fk_generic(np.array(ROBOT.home))
    for idx in [(0, 3), (1, 1)]:
        Tb = T.copy()
        Tb[idx] = bad
        res = ROBOT.ik(Tb)
        assert not res.success and res.reason == ik.REASON_INVALID_INPUT
        assert res.message.startswith('T:')
    res = ROBOT.ik(np.array([0.4, bad, 0.4]), position_only=True)
    assert res.reason == ik.REASON_INVALID_INPUT and 'position' in res.message
    res = ROBOT.ik(T, seed=[0.0, bad, -3.0, 0.0])
    assert res.reason == ik.REASON_INVALID_INPUT and 'seed' in res.message


def test_non_rotation_and_bad_bottom_row_rejected():
    T = GEO.fk_generic(np.array(ROBOT.home))
    scaled = T.copy()
    scaled[:3, :3] *= 1.01
    assert ROBOT.ik(scaled).reason == ik.REASON_INVALID_INPUT
    mirrored = T.copy()
    mirrored[:3, 0] *= -1.0     # det = -1
    res = ROBOT.ik(mirrored)
    assert res.reason == ik.REASON_INVALID_INPUT and 'det' in res.message
    bottom = T.copy()
    bottom[3, 0] = 0.1
    assert ROBOT.ik(bottom).reason == ik.REASON_INVALID_INPUT
    # position-only ignores the rotation part
    assert ROBOT.ik(scaled, position_only=True).success


def test_wrong_shapes_raise():
    with pytest.raises(ValueError):
        ROBOT.ik(np.eye(3))
    with pytest.raises(ValueError):
        ROBOT.ik(np.eye(4), seed=[0.0, 1.0])


def test_reason_vocabulary():
    assert len(set(ik.REASONS)) == len(ik.REASONS)
    assert ik.REASON_OK == ''
    for name in ('out_of_reach', 'joint_limits', 'parallelogram_limit', 'singular',
                 'invalid_input'):
        assert name in ik.REASONS


# ----------------------------------------------------------------- orientation
def _brute_force_residual(q, R_target):
    """
    Return the rotation-angle residual minimised over the roll, by brute force.

    min over the roll of the rotation angle, by a dense grid then golden-section search.
    """
    def err(t4):
        # closed-form fk (checked against the chain product in test_geometry.py) for speed
        return float(rotation_angle(GEO.fk(np.array([q[0], q[1], q[2], t4]))[:3, :3].T
                                    @ R_target))
    grid = np.linspace(-math.pi, math.pi, 361)
    k = int(np.argmin([err(t) for t in grid]))
    # the residual is 2 pi periodic in the roll: bracket across the ends of the grid too
    step = grid[1] - grid[0]
    a, b = grid[k] - step, grid[k] + step
    g = (math.sqrt(5) - 1) / 2
    for _ in range(60):
        c, d = b - g * (b - a), a + g * (b - a)
        if err(c) < err(d):
            b = d
        else:
            a = c
    return err(0.5 * (a + b))


@settings(max_examples=30, deadline=None)
@given(motor_configs(), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
def test_closest_orientation_is_optimal(q, tilt_x, tilt_z):
    # tilt the reachable orientation out of reach by rotating about the base x and z axes
    T = GEO.fk_generic(q)
    R_target = Rz(tilt_z) @ Rx(tilt_x) @ T[:3, :3]
    res = ROBOT.ik(pose(T[:3, 3], R_target), seed=q, orientation_tolerance=ik.LOOSE)
    assert res.success
    best = min(_brute_force_residual(s, R_target) for s in res.solutions)
    assert res.orientation_error == pytest.approx(best, abs=1e-7)
    assert res.orientation_error == pytest.approx(pose_errors(res.solutions[0],
                                                              pose(T[:3, 3], R_target))[1],
                                                  abs=1e-9)
    assert res.position_error <= 1e-9


def test_orientation_tolerance():
    q = np.array([0.3, -1.2, -3.0, 0.5])
    T = GEO.fk_generic(q)
    Tt = pose(T[:3, 3], Rx(0.3) @ T[:3, :3])
    loose = ROBOT.ik(Tt, orientation_tolerance=1.0)
    assert loose.success and loose.orientation_error > 1e-3
    strict = ROBOT.ik(Tt, orientation_tolerance=1e-6)
    assert not strict.success and strict.reason == ik.REASON_ORIENTATION
    assert strict.solutions        # the closest solutions are still reported


@settings(max_examples=60, deadline=None)
@given(motor_configs())
def test_with_a_tolerance_every_solution_reaches_the_pose(q):
    """
    Check that with a tolerance every returned solution reaches the requested pose.

    With orientation_tolerance, every returned solution reaches the requested pose (checked
    with the generic MDH chain, not the solver); without one, the other branches stay listed
    with their residuals, and the first is still exact. The default (the description's
    tolerance, 1e-5) keeps the same solutions as 1e-6 here.
    """
    T = GEO.fk_generic(q)
    tol = 1e-6
    res = ROBOT.ik(T, orientation_tolerance=tol)
    assert res.success, res.message
    for s, err in zip(res.solutions, res.orientation_errors):
        dp, dr = pose_errors(s, T)
        assert dp < 1e-9 and dr < 1e-6 and err <= tol
    default = ROBOT.ik(T)
    assert default.success and len(default.solutions) == len(res.solutions)
    loose = ROBOT.ik(T, orientation_tolerance=ik.LOOSE)
    assert len(loose.solutions) >= len(res.solutions)
    dp, dr = pose_errors(loose.solutions[0], T)
    assert dp < 1e-9 and dr < 1e-6
    exact = [s for s in loose.solutions if pose_errors(s, T)[1] < 1e-6]
    assert len(exact) == len(res.solutions)


def test_tolerance_drops_the_other_tool_orientations_by_hand():
    """
    Check by hand that a tolerance drops a solution with another tool orientation.

    The audit's case: the back shoulder reaches the wrist point with the tool z axis
    elsewhere (1.77 rad away); with a tolerance it is not a solution.
    """
    q = np.array([-2.331, -2.537, -3.905, 0.5])
    T = GEO.fk_generic(q)
    loose = ROBOT.ik(T, orientation_tolerance=ik.LOOSE)
    assert len(loose.solutions) == 3 and max(loose.orientation_errors) > 1.7
    for strict in (ROBOT.ik(T, orientation_tolerance=1e-5), ROBOT.ik(T)):   # default: strict
        assert strict.success and len(strict.solutions) == 1
        np.testing.assert_allclose(strict.solutions[0], q, atol=1e-9)


def _wide_joint1_robot():
    """joint1 limits +-200 deg: the batch goes through the scalar solver (window > 2 pi)."""
    data = yaml.safe_load(CONFIG_PATH.read_text())
    data['limits']['joint1']['position'] = [math.radians(-200), math.radians(200)]
    return Robot(parse_description(data))


@pytest.mark.parametrize('robot', [ROBOT, _wide_joint1_robot()], ids=['vectorized', 'by_scalar'])
def test_batch_orientation_tolerance_matches_scalar(robot):
    # Tilting the tool about its own x4 axis by `tilt` turns z4 by exactly `tilt`; the roll
    # (the only joint left once the position is fixed) turns about z4 and cannot bring it
    # back, so the closest reachable orientation is `tilt` away (hand argument; the brute force
    # of test_closest_orientation_is_optimal checks the solver's residual in general).
    qs = [(0.3, -1.2, -3.0, 0.5), (-1.0, -2.0, -3.5, -2.0), (2.0, -0.9, -2.5, 3.0),
          (0.0, -1.5707963267948966, -3.141592653589793, 0.0)]
    tilts = [0.287, 0.05, 0.0, 1.2]
    T = np.stack([pose(robot.geometry.fk_generic(np.array(q))[:3, 3],
                       robot.geometry.fk_generic(np.array(q))[:3, :3] @ Rx(t))
                  for q, t in zip(qs, tilts)]
                 + [pose([2.0, 0.0, 0.0])])                    # out of reach: stays so
    for tol in (0.1, 0.3, ik.LOOSE, None):        # None: the description's 1e-5
        batch = robot.ik(T, orientation_tolerance=tol)
        for i, tilt in enumerate(tilts):
            scalar = robot.ik(T[i], orientation_tolerance=tol)
            assert scalar.orientation_error == pytest.approx(tilt, abs=1e-9)
            ok = tilt <= (1e-5 if tol is None else tol)
            assert scalar.success == ok and batch.success[i] == ok, (i, tol)
            assert batch.reason[i] == scalar.reason == ('' if ok else ik.REASON_ORIENTATION)
            # like the scalar result, the batch keeps the closest solution and its residual
            np.testing.assert_allclose(batch.q[i], scalar.solutions[0], atol=1e-12)
            assert batch.orientation_error[i] == pytest.approx(tilt, abs=1e-9)
        assert not batch.success[-1] and batch.reason[-1] == ik.REASON_OUT_OF_REACH
        assert np.isnan(batch.q[-1]).all()
    # position only: no orientation, so no orientation failure
    P = robot.ik(T[:, :3, 3], position_only=True, orientation_tolerance=0.1)
    assert P.success[:4].all()


@pytest.mark.parametrize('bad', [-0.1, math.nan, -math.inf, '0.1', True])
def test_orientation_tolerance_must_be_a_non_negative_number(bad):
    T = GEO.fk_generic(np.array(ROBOT.home))
    for target in (T, T[None]):
        with pytest.raises(ValueError, match=r'^orientation_tolerance: .* got '):
            ROBOT.ik(target, orientation_tolerance=bad)


# ----------------------------------------------------------------- passive joints
def _closure_error(theta):
    """
    Return the loop-closure mismatch (m + rad) for the tree angles theta1..theta7.

    Mismatch (m + rad) of the loop for tree angles theta1..theta7, from the generic chain
    product alone: frame 7 through the crank chain 1-5-6-7 against frame 7 fixed on body 3
    by the constant 7T3 of the config (thesis 2.6 as corrected), plus the parallelogram's
    corners (O3 - O2 = O7 - O6: the coupler stays parallel to the upper arm, thesis 2.7).
    """
    f = GEO.frames_from_angles(np.asarray(theta, dtype=float))
    a, b = f[7], f['7c']
    O2, O3, O6, O7 = (f[k][:3, 3] for k in (2, 3, 6, 7))
    return (float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
            + float(rotation_angle(a[:3, :3].T @ b[:3, :3]))
            + float(np.linalg.norm((O3 - O2) - (O7 - O6))))


@settings(max_examples=50, deadline=None)
@given(motor_configs(), st.floats(-0.5, 0.5))
def test_passive_angles_close_the_loop(q, tilt):
    T = GEO.fk_generic(q)
    T = pose(T[:3, 3], T[:3, :3] @ Rx(tilt))      # some poses with an unreachable orientation
    res = ROBOT.ik(T, orientation_tolerance=ik.LOOSE)
    assert res.success and len(res.passive) == len(res.solutions)
    for sol, (t3, t6, t7) in zip(res.solutions, res.passive):
        t1, t2, t5, t4 = sol
        theta = [t1, t2, t3, t4, t5, t6, t7]
        assert _closure_error(theta) <= 1e-12
        # the loop really constrains them: another passive angle does not close it
        for k in (2, 5, 6):
            wrong = list(theta)
            wrong[k] += 1e-3
            assert _closure_error(wrong) > 1e-4
    # the best solution's full tree reaches the pose through the main chain 1-2-3-4
    t1, t2, t5, t4 = res.solutions[0]
    t3, t6, t7 = res.passive[0]
    tool = GEO.frames_from_angles(np.array([t1, t2, t3, t4, t5, t6, t7]))['tool']
    np.testing.assert_allclose(tool[:3, 3], T[:3, 3], atol=1e-9)
    # every open branch that gave solutions, and the batch, carry the same angles
    for b in res.branches:
        if b.n_solutions:
            assert _closure_error([b.q[0], b.q[1], *b.passive[:1], b.q[3], b.q[2],
                                   *b.passive[1:]]) <= 1e-12
    B = ROBOT.ik(T[None])
    np.testing.assert_allclose(B.passive[0], res.passive[0], atol=1e-12)


def test_passive_angles_at_home_by_hand():
    # Directions in the arm plane, measured from x1 (positive down, config/parabot.yaml):
    # home has the upper arm x2 up (theta2 = -90 deg) and the crank x5 backwards (theta5 =
    # -180 deg), the forearm forward (0 deg). Body 3: the forearm O3 -> O4 runs along y3, so
    # x3 is at -90 deg, the direction of x2: theta3 = 0. Body 6 (coupler) stays parallel to
    # the upper arm: theta5 + theta6 = -90 deg, theta6 = 90 deg. x7 points along body 3 towards
    # O3, i.e. forward: theta5 + theta6 + theta7 = 0, theta7 = 90 deg.
    res = ROBOT.ik(GEO.fk_generic(np.array(ROBOT.home)))
    t3, t6, t7 = res.passive[0]
    assert (t3, t6, t7) == pytest.approx((0.0, math.pi / 2, math.pi / 2), abs=1e-12)
    assert ROBOT.ik(pose([2.0, 0.0, 0.0])).passive == ()       # no solution, no angles
    assert np.isnan(ROBOT.ik(pose([2.0, 0.0, 0.0])[None]).passive).all()


# ----------------------------------------------------------------- shoulder singularity
def test_wrist_on_base_axis():
    # d2 cos t2 = d4 cos t5 with t2 = -2.0, t5 = 2.0 - 2 pi: rho = 0 (psi = 130.8 deg)
    q = np.array([0.7, -2.0, 2.0 - 2 * math.pi, 0.4])
    T = GEO.fk_generic(q)
    assert np.hypot(T[0, 3], T[1, 3]) < 1e-15
    res = ROBOT.ik(T, seed=ROBOT.home)
    assert res.success
    # joint1 is no longer fixed by the position; the roll axis z4 fixes it
    np.testing.assert_allclose(res.solutions[0], q, atol=1e-9)
    assert res.singularity_measure == 0.0
    # position only: any joint1 works, the seed's is kept
    res_p = ROBOT.ik(T[:3, 3], seed=[-1.1, -2.0, -4.0, 0.0], position_only=True)
    assert res_p.success and res_p.solutions[0][0] == pytest.approx(-1.1)
    assert np.linalg.norm(GEO.fk_generic(res_p.solutions[0])[:3, 3] - T[:3, 3]) < 1e-12


# ----------------------------------------------------------------- batch
def test_batch_matches_scalar():
    rng = np.random.default_rng(7)
    Q = rng.uniform(LO - 0.3, HI + 0.3, size=(300, 4))
    T = GEO.fk_generic(Q)
    T[:40, :3, 3] *= 1.8                       # some out of reach
    T[40:60, :3, :3] = (Rx(0.4) @ T[40:60, :3, :3])  # unreachable orientations
    T[60, 0, 3] = math.nan
    T[61, :3, :3] *= 1.1
    seeds = rng.uniform(LO, HI, size=(300, 4))
    B = ROBOT.ik(T, seed=seeds)
    for i in range(len(Q)):
        s = ROBOT.ik(T[i], seed=seeds[i])
        assert B.success[i] == s.success, i
        assert B.reason[i] == s.reason, (i, B.reason[i], s.reason)
        if s.success:
            np.testing.assert_allclose(B.q[i], s.solutions[0], atol=1e-9)
            assert B.orientation_error[i] == pytest.approx(s.orientation_error, abs=1e-9)
            assert B.singularity_measure[i] == pytest.approx(s.singularity_measure, abs=1e-12)
        elif s.reason == ik.REASON_ORIENTATION:    # both keep the closest solution
            np.testing.assert_allclose(B.q[i], s.solutions[0], atol=1e-9)
        else:
            assert np.isnan(B.q[i]).all()
    assert B.success.sum() > 50 and (B.reason == ik.REASON_ORIENTATION).sum() >= 10


def test_batch_position_only():
    rng = np.random.default_rng(8)
    Q = rng.uniform(LO, HI, size=(200, 4))
    Q = Q[ROBOT.within_limits(Q)]
    P = GEO.fk_generic(Q)[:, :3, 3]
    B = ROBOT.ik(P, seed=Q, position_only=True)
    assert B.success.all()
    np.testing.assert_allclose(B.q, Q, atol=1e-9)
    assert np.isnan(B.orientation_error).all()


# ----------------------------------------------------------------- limits
def test_limit_violation_messages():
    assert ROBOT.check_limits(ROBOT.home) == ('', '')
    reason, msg = ROBOT.check_limits([0.0, 0.0, -3.0, 0.0])
    assert reason == ik.REASON_JOINT_LIMITS and msg.startswith('joint2 = 0.0')
    # joint2 - joint5 = -0.4 - (-2.1) = 1.7 fine; -0.4 - (-0.5)... use joint5 = -2.1,
    # joint2 = -2.0: psi = 0.1 rad < 20 deg
    reason, msg = ROBOT.check_limits([0.0, -2.0, -2.1, 0.0])
    assert reason == ik.REASON_PARALLELOGRAM and 'parallelogram' in msg
    reason, msg = ROBOT.check_limits([0.0, math.nan, -3.0, 0.0])
    assert reason == ik.REASON_INVALID_INPUT and 'joint2' in msg
    assert not ROBOT.within_limits([0.0, -2.0, -2.1, 0.0])
    mask = ROBOT.within_limits(np.array([ROBOT.home, [0.0, -2.0, -2.1, 0.0]]))
    assert mask.tolist() == [True, False]


# ----------------------------------------------------------------- thesis 2.30–2.39
@settings(max_examples=100, deadline=None)
@given(motor_configs())
def test_thesis_paul_method_with_corrected_2_34(q):
    """
    Check the thesis's Paul-method IGM once the sign in 2.34 is corrected.

    The thesis's IGM route (2.30, 2.33–2.37, serial theta3) recovers the configuration
    once the sign in 2.34 is fixed: S2 = (X Z + eps Y sqrt(X^2 + Y^2 - Z^2)) / (X^2 + Y^2).
    """
    d2 = d4 = 0.4
    T = GEO.fk_generic(q)
    px, py, pz = T[:3, 3]
    t1 = math.atan2(py, px)                                  # 2.30 (front branch)
    assert abs(math.remainder(t1 - q[0], 2 * math.pi)) < 1e-9 or \
        abs(math.remainder(t1 + math.pi - q[0], 2 * math.pi)) < 1e-9
    t1 = q[0]                    # the branch the configuration is on
    B1 = px * math.cos(t1) + py * math.sin(t1)
    X, Y, Z = 2 * pz * d2, -2 * B1 * d2, d4 ** 2 - d2 ** 2 - pz ** 2 - B1 ** 2   # 2.33
    root = math.sqrt(max(X * X + Y * Y - Z * Z, 0.0))
    t3_true = math.pi / 2 - q[1] + q[2]
    found = False
    for eps in (1.0, -1.0):
        C2 = (Y * Z - eps * X * root) / (X * X + Y * Y)     # 2.34 as printed
        S2 = (X * Z + eps * Y * root) / (X * X + Y * Y)     # 2.34 corrected sign
        assert C2 * C2 + S2 * S2 == pytest.approx(1.0, abs=1e-9)
        t2 = math.atan2(S2, C2)                              # 2.35
        S3 = (pz * S2 - B1 * C2 + d2) / d4                   # 2.36
        C3 = (-B1 * S2 - pz * C2) / d4
        t3 = math.atan2(S3, C3)                              # 2.37
        if abs(math.remainder(t2 - q[1], 2 * math.pi)) < 1e-7:
            assert abs(math.remainder(t3 - t3_true, 2 * math.pi)) < 1e-7
            found = True
    assert found
    # 2.38–2.39: tan t4 = -nz / sz; atan2(-nz, sz) is t4 because cos t5 < 0 on the whole
    # joint5 window (nz = C5 S4, sz = -C5 C4)
    assert math.cos(q[2]) < 0
    t4 = math.atan2(-T[2, 1], T[2, 0])
    assert abs(math.remainder(t4 - q[3], 2 * math.pi)) < 1e-9


def test_thesis_2_34_as_printed_is_not_a_solution():
    q = np.array([0.3, -1.2, -3.0, 0.5])
    T = GEO.fk_generic(q)
    px, py, pz = T[:3, 3]
    B1 = px * math.cos(q[0]) + py * math.sin(q[0])
    X, Y, Z = 2 * pz * 0.4, -2 * B1 * 0.4, -pz ** 2 - B1 ** 2
    root = math.sqrt(X * X + Y * Y - Z * Z)
    C2 = (Y * Z - X * root) / (X * X + Y * Y)
    S2 = (X * Z - Y * root) / (X * X + Y * Y)                # printed: both with -eps
    assert abs(C2 * C2 + S2 * S2 - 1.0) > 1e-2


def test_tool_offset_and_rotation():
    # a tool 0.1 m along the roll axis, rotated: IK must undo the tool transform
    data = yaml.safe_load(CONFIG_PATH.read_text())
    data['tool'] = {'xyz': [0.0, 0.0, 0.1], 'rpy': [0.1, -0.2, 0.3]}
    robot = Robot(parse_description(data))
    assert robot.geometry.L == pytest.approx(0.5)
    rng = np.random.default_rng(12)
    Q = rng.uniform(LO, HI, size=(400, 4))
    Q = Q[robot.within_limits(Q)][:100]
    T = robot.geometry.fk_generic(Q)
    B = robot.ik(T, seed=Q)
    assert B.success.all()
    np.testing.assert_allclose(B.q, Q, atol=1e-9)
    for q, t in zip(Q[:20], T[:20]):
        res = robot.ik(t, seed=q)
        assert res.success and np.max(np.abs(res.solutions[0] - q)) < 1e-9
        assert res.orientation_error < 1e-9


def test_batch_blocks_concatenate(monkeypatch):
    rng = np.random.default_rng(9)
    Q = rng.uniform(LO - 0.2, HI + 0.2, size=(500, 4))
    T = GEO.fk_generic(Q)
    T[::7, :3, 3] *= 2.0
    whole = ROBOT.ik(T, seed=Q)
    monkeypatch.setattr(ik, 'BATCH_BLOCK', 64)
    blocked = ROBOT.ik(T, seed=Q)
    assert blocked.q.shape == (500, 4)
    np.testing.assert_array_equal(blocked.success, whole.success)
    np.testing.assert_array_equal(blocked.reason, whole.reason)
    np.testing.assert_array_equal(blocked.q, whole.q)


def test_joint1_window_wider_than_2pi():
    # joint1 limits +-200 deg: theta1 = 170 deg is also reachable as -190 deg
    data = yaml.safe_load(CONFIG_PATH.read_text())
    data['limits']['joint1']['position'] = [math.radians(-200), math.radians(200)]
    robot = Robot(parse_description(data))
    q = np.array([math.radians(170), -1.2, -3.0, 0.5])
    T = robot.geometry.fk_generic(q)
    res = robot.ik(T, seed=q)
    t1s = sorted(round(float(s[0]), 9) for s in res.solutions)
    assert t1s == pytest.approx([math.radians(-190), math.radians(170)], abs=1e-9)
    np.testing.assert_allclose(res.solutions[0], q, atol=1e-9)
    for sol in res.solutions:
        assert robot.within_limits(sol)
        assert pose_errors(sol, T)[0] < 1e-9
    B = robot.ik(T[None], seed=[math.radians(-185), -1.2, -3.0, 0.5])
    assert B.success[0] and B.q[0][0] == pytest.approx(math.radians(-190), abs=1e-9)


# ----------------------------------------------------------------- issue 15: the user's traps
def test_default_is_strict_and_loose_is_explicit():
    """
    Check that robot.ik refuses an orientation it does not reach unless told to be loose.

    The issue's case: the tool z axis tilted 1.0 rad out of the arm plane (about x4) at a
    reachable position; the roll cannot bring z4 back, so the residual is the tilt (hand
    argument, as in test_batch_orientation_tolerance_matches_scalar).
    """
    q = np.array([0.3, -1.2, -3.0, 0.5])
    T0 = GEO.fk_generic(q)
    T = pose(T0[:3, 3], T0[:3, :3] @ Rx(1.0))
    res = ROBOT.ik(T)
    assert not res.success and res.reason == ik.REASON_ORIENTATION
    assert res.orientation_error == pytest.approx(1.0, abs=1e-9)
    assert res.solutions, 'the closest branches stay listed'
    assert 'tolerance 1e-05 rad' in res.message and '1 rad away' in res.message
    loose = ROBOT.ik(T, orientation_tolerance=ik.LOOSE)
    assert loose.success and loose.orientation_error == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(loose.solutions[0], res.solutions[0], atol=1e-12)
    batch = ROBOT.ik(T[None])
    assert not batch.success[0] and batch.reason[0] == ik.REASON_ORIENTATION
    # the reachable pose itself passes the default
    assert ROBOT.ik(T0).success


def test_the_tolerance_comes_from_the_description(tmp_path):
    assert ROBOT.ik_solver.orientation_tolerance == 1e-5
    data = yaml.safe_load(CONFIG_PATH.read_text())
    data['ik'] = {'orientation_tolerance_rad': 1.5}
    tilted = pose(GEO.fk_generic(np.array([0.3, -1.2, -3.0, 0.5]))[:3, 3],
                  GEO.fk_generic(np.array([0.3, -1.2, -3.0, 0.5]))[:3, :3] @ Rx(1.0))
    assert Robot(parse_description(data)).ik(tilted).success       # 1.0 rad within 1.5
    del data['ik']
    assert Robot(parse_description(data)).ik_solver.orientation_tolerance == 1e-5
    for bad, key in (({'orientation_tolerance_rad': -1.0}, 'ik.orientation_tolerance_rad'),
                     ({'orientation_tolerance_rad': 'x'}, 'ik.orientation_tolerance_rad'),
                     ({'tolerance': 1.0}, 'ik.tolerance')):
        data['ik'] = bad
        with pytest.raises(ValueError, match=key.replace('.', r'\.')):
            Robot(parse_description(data)).ik_solver


def test_reach_message_gives_the_workspace_bounds():
    """
    Check the out-of-reach message's numbers against a brute-force sampling of the workspace.

    The distance of the tool point from the shoulder over a dense grid of (theta2, theta5)
    inside the joint limits and the parallelogram range, by the closed-form fk
    (GEO.fk_generic); the README's figures (0.139-0.788 m) are the same numbers.
    """
    t2, t5 = np.meshgrid(np.linspace(LO[1], HI[1], 801), np.linspace(LO[2], HI[2], 801))
    psi = t2 - t5
    pmin, pmax = ROBOT.description.parallelogram_range
    keep = (psi >= pmin) & (psi <= pmax)
    Q = np.stack([np.zeros(keep.sum()), t2[keep], t5[keep], np.zeros(keep.sum())], axis=1)
    r = np.linalg.norm(GEO.fk_generic(Q)[:, :3, 3], axis=1)
    msg = ROBOT.ik([0.9, 0.0, 0.0], position_only=True).message
    lo, hi = (float(v) for v in
              re.search(r'reach \[([0-9.]+), ([0-9.]+)\] m', msg).groups())
    assert lo == pytest.approx(r.min(), abs=1e-3) and hi == pytest.approx(r.max(), abs=1e-3)
    assert (lo, hi) == (0.139, 0.788)
    readme = (Path(__file__).resolve().parents[4] / 'README.md').read_text()
    assert 'reach 0.139–0.788 m from the shoulder' in readme
    assert 'distance 0.9 m' in msg


def test_tool0_convention():
    """
    Check the documented tool0 convention against the frames of the chain.

    tool0's z axis is the roll axis, pointing from the elbow O3 to the wrist O4 (along the
    forearm); at home (forearm horizontal, roll 0) x points up and y along -y of base_link:
    R = [[0, 0, 1], [0, -1, 0], [1, 0, 0]].
    """
    np.testing.assert_allclose(ROBOT.fk(ROBOT.home)[:3, :3],
                               [[0, 0, 1], [0, -1, 0], [1, 0, 0]], atol=1e-15)
    rng = np.random.default_rng(15)
    Q = rng.uniform(LO, HI, size=(50, 4))
    for q in Q[ROBOT.within_limits(Q)]:
        f = GEO.frames(q)
        forearm = f[4][:3, 3] - f[3][:3, 3]
        T = ROBOT.fk(q)
        np.testing.assert_allclose(T[:3, 2], forearm / np.linalg.norm(forearm), atol=1e-12)
