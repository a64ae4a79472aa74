"""
Cartesian paths: checks against hand geometry, finite differences, fk and brute-force scans.

Expected values come from outside the module under test: the programmed line or circle (hand
formulas: point-to-segment distance, a circle built from a known centre and radius), the
forward kinematics of the sampled joints, central differences of independent scalar IK
solutions, dense brute-force scans with the scalar all-branch IK, the configured joint and
motor limits, and physical laws (a blend's curvature bounds the corner speed).
"""

import math

import numpy as np
from parabot_model import cartesian as ca
from parabot_model import load_robot
from parabot_model import time_optimal as to
from parabot_model import trajectory as tj
from parabot_model.geometry import rotation_angle
import pytest

ROBOT = load_robot()
DESC = ROBOT.description
PLANNER = ca.CartesianPlanner(ROBOT)
LIMITS = ca.CartesianLimits(0.5, 2.5)
V = np.array([DESC.limits[j].velocity for j in ROBOT.motor_joints])
A = np.array([DESC.limits[j].acceleration for j in ROBOT.motor_joints])
JERK = np.array([DESC.limits[j].jerk for j in ROBOT.motor_joints])
Q0 = np.array([0.3, -1.3, -3.3, 0.5])
DT = 1e-3


def tool_points(q):
    return ROBOT.fk(np.atleast_2d(q))[:, :3, 3]


def segment_distance(p, a, b):
    """Distance of points p (n, 3) to the segment [a, b] (hand formula)."""
    d = b - a
    u = np.clip((p - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(p - (a + u[:, None] * d), axis=1)


def rho_of(q):
    q = np.atleast_2d(q)
    g = ROBOT.geometry
    return g.d2 * np.cos(q[:, 1]) - g.L * np.cos(q[:, 2])


def samples_1khz(plan):
    t = np.arange(0.0, plan.duration_s, DT)
    t = np.append(t, plan.duration_s)
    return (t,) + plan.sample_arrays(t)


def lin_goal(q_goal):
    T = ROBOT.fk(q_goal)
    return ca.Waypoint(T[:3, 3], T[:3, :3])


# --- the joint path -------------------------------------------------------------------------

def test_derivatives_match_finite_differences_of_independent_ik():
    q1 = np.array([-0.4, -1.0, -2.9, 1.2])
    res = PLANNER.joint_path(Q0, [lin_goal(q1)])
    assert res.success, res.message
    jp = res.runs[0]
    a, b = tool_points(Q0)[0], tool_points(q1)[0]
    h = 1e-5
    for s in np.linspace(0.02, jp.s[-1] - 0.02, 7):
        # independent: the scalar all-branch IK at s - h, s, s + h (nearest the sample)
        k = int(np.argmin(np.abs(jp.s - s)))
        s = jp.s[k]
        qs = []
        for x in (s - h, s, s + h):
            p = a + (b - a) * x / np.linalg.norm(b - a)
            qs.append(ROBOT.ik(p, seed=jp.q[k], position_only=True).q[:3])
        qs = np.array(qs)
        np.testing.assert_allclose(qs[1], jp.q[k, :3], atol=1e-9)
        np.testing.assert_allclose((qs[2] - qs[0]) / (2 * h), jp.dq[k, :3], atol=1e-5)
        np.testing.assert_allclose((qs[2] - 2 * qs[1] + qs[0]) / h ** 2, jp.ddq[k, :3],
                                   atol=2e-3 * (1 + np.abs(jp.ddq[k, :3]).max()))
    # the roll is linear in the arc length from the start's to the goal's
    np.testing.assert_allclose(jp.q[:, 3], Q0[3] + (q1[3] - Q0[3]) * jp.s / jp.s[-1],
                               atol=1e-12)


def test_random_lin_segments_chords_within_tolerance_one_branch_exact_ends():
    rng = np.random.default_rng(12)
    starts, goals = ca.random_lin_segments(PLANNER, rng, 300)
    worst = 0.0
    for q0, T in zip(starts, goals):
        res = PLANNER.joint_path(q0, [ca.Waypoint(T[:3, 3], T[:3, :3])])
        assert res.success, res.message
        jp = res.runs[0]
        a, b = tool_points(q0)[0], T[:3, 3]
        # the samples are on the line, and every joint-space chord stays within 0.1 mm
        assert segment_distance(tool_points(jp.q), a, b).max() < 1e-9
        u = np.linspace(0.0, 1.0, 9)[1:-1]
        chords = (jp.q[:-1, None, :] * (1 - u[None, :, None])
                  + jp.q[1:, None, :] * u[None, :, None]).reshape(-1, 4)
        dev = segment_distance(tool_points(chords), a, b).max()
        worst = max(worst, dev)
        assert dev <= ca.DEVIATION_TOL_M
        # one branch: the sign of rho never changes and joint1 never jumps
        assert np.all(rho_of(jp.q) * rho_of(q0) > 0)
        assert np.max(np.abs(np.diff(jp.q[:, 0]))) < 0.1
        # the end: the goal pose exactly (position and orientation)
        T_end = ROBOT.fk(jp.q[-1])
        assert np.linalg.norm(T_end[:3, 3] - T[:3, 3]) < 1e-9
        assert rotation_angle(T_end[:3, :3].T @ T[:3, :3]) < 1e-6
        assert np.all(ROBOT.within_limits(jp.q))
    assert worst > 1e-6     # the bound is exercised, not trivially met


def test_circ_via_and_center_follow_the_circle():
    # a circle built by hand: centre, radius, plane
    c = np.array([0.45, 0.05, 0.35])
    R = 0.08
    e1, e2 = np.array([1.0, 0.0, 0.0]), _unit(np.array([0.0, 1.0, 1.0]))

    def on(phi):
        return c + R * (math.cos(phi) * e1 + math.sin(phi) * e2)
    q_start = ROBOT.ik(on(0.0), seed=Q0, position_only=True).q
    for kind, point, angle in ((ca.CIRC_VIA, on(1.2), 2.0), (ca.CIRC_CENTER, c, 2.0),
                               (ca.CIRC_VIA, on(2.5), 4.0)):
        w = ca.Waypoint(on(angle), None, ca.PATH_CIRC, point, kind)
        res = PLANNER.joint_path(q_start, [w], position_only=True)
        assert res.success, res.message
        p = tool_points(res.runs[0].q)
        np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), R, atol=1e-9)
        np.testing.assert_allclose((p - c) @ np.cross(e1, e2), 0.0, atol=1e-9)
        # the arc's length is R * angle (the VIA arc of 4 rad goes the long way round)
        assert res.s_total == pytest.approx(R * angle, rel=1e-9)
        np.testing.assert_allclose(p[-1], on(angle), atol=1e-9)


def _unit(v):
    return v / np.linalg.norm(v)


def corner_case(radius):
    """Two LIN segments meeting at a right angle at P, blended with `radius`."""
    P = np.array([0.5, 0.0, 0.35])
    a = P + np.array([-0.15, 0.0, 0.0])
    b = P + np.array([0.0, 0.15, 0.0])
    q_start = ROBOT.ik(a, seed=Q0, position_only=True).q
    return q_start, P, a, b, [ca.Waypoint(P, blend_radius_m=radius), ca.Waypoint(b)]


@pytest.mark.parametrize('radius', [0.005, 0.02, 0.05])
def test_blend_stays_in_its_sphere_g2_and_on_the_lines_outside(radius):
    q_start, P, a, b, wps = corner_case(radius)
    res = PLANNER.joint_path(q_start, wps, position_only=True)
    assert res.success, res.message
    assert len(res.runs) == 1        # no stop at a blended corner
    jp = res.runs[0]
    p = tool_points(jp.q)
    inside = np.linalg.norm(p - P, axis=1) < radius - 1e-9
    line = np.minimum(segment_distance(p, a, P), segment_distance(p, P, b))
    assert line[~inside].max() < 1e-9               # on the programmed lines outside
    assert inside.sum() > 5
    # G2 at every span boundary: position, tangent and curvature equal on both sides
    runs, msg = ca.build_runs(tool_points(q_start)[0], [q_start[3]] * 3, wps)
    assert not msg and len(runs) == 1
    for sp in runs[0].spans[1:]:
        left = runs[0].evaluate(np.array([sp.s0 - 1e-9]))
        right = runs[0].evaluate(np.array([sp.s0 + 1e-9]))
        for x, y, tol in zip(left[:3], right[:3], (1e-8, 1e-6, 1e-3)):
            np.testing.assert_allclose(x, y, atol=tol)
    # the curvature inside: at least that of the circle through the sphere's entry points
    # tangent to both lines (radius r for a right angle), at most a few times it
    kappa = np.linalg.norm(jp.ddp, axis=1).max()
    assert 1.0 / radius <= kappa < 4.0 / radius


# --- refusals: fraction against a dense brute-force scan ------------------------------------

def brute_force_fraction(q_start, b, n=20000):
    """First failing point of the segment by a dense scan with the scalar all-branch IK."""
    a = tool_points(q_start)[0]
    shoulder = 'front' if rho_of(q_start)[0] > 0 else 'back'
    t1_prev = q_start[0]
    for i, u in enumerate(np.linspace(0.0, 1.0, n + 1)):
        p = a + u * (b - a)
        res = ROBOT.ik(p, position_only=True)
        br = [x for x in res.branches if x.shoulder == shoulder and x.elbow == 'open']
        if res.reason == 'out_of_reach' or not br or br[0].status:
            return u
        q = np.array(br[0].q[:3] + (q_start[3],))
        if not ROBOT.within_limits(q) or abs(math.remainder(q[0] - t1_prev, 2 * math.pi)) \
                > 1.0:
            return u
        t1_prev = q[0]
    return 1.0


@pytest.mark.parametrize('goal, reason', [
    ((-0.25, -0.08, 0.45), ca.REASON_SINGULAR),        # through the base axis
    # out of the workspace: on this arm the loop reaches 160 deg (|p| = 0.788 m) before the
    # reach d2 + L = 0.8 m, so the outer boundary of the workspace is the parallelogram's
    ((0.95, 0.1, 0.3), ca.REASON_PARALLELOGRAM),
    ((0.3, 0.1, -0.25), ca.REASON_JOINT_LIMITS),       # joint5 at -120 deg
    ((-0.5, 0.05, 0.3), ca.REASON_JOINT_LIMITS),       # joint1 beyond +170 deg
])
def test_refusal_fraction_matches_brute_force_scan(goal, reason):
    q_start = Q0
    a = tool_points(q_start)[0]
    b = np.array(goal)
    if reason == ca.REASON_SINGULAR:        # aim exactly through the axis
        b = np.array([-0.6 * a[0], -0.6 * a[1], 0.4])
    res = PLANNER.joint_path(q_start, [ca.Waypoint(b)], position_only=True)
    assert not res.success
    assert res.reason == reason, res.message
    expected = brute_force_fraction(q_start, b)
    assert expected < 1.0
    assert res.fraction == pytest.approx(expected, abs=0.01)
    assert 'waypoints[0]: at s = ' in res.message and 'tool point (' in res.message
    # the achieved part is returned, ending at the failure (2 cm away from the base axis
    # for a crossing of rho = 0)
    if res.runs:
        end = res.runs[0].s[-1]
        if reason == ca.REASON_SINGULAR:
            assert end < res.fraction * res.s_total
            assert abs(rho_of(res.runs[0].q[-1])[0]) >= ca.PARTIAL_AXIS_MARGIN_M - 1e-9
        else:
            assert end == pytest.approx(res.fraction * res.s_total, abs=1e-9)


@pytest.mark.parametrize('waypoints, field', [
    ([], 'waypoints: empty'),
    ([ca.Waypoint(np.array([np.nan, 0.0, 0.3]))], 'waypoints[0].position'),
    ([ca.Waypoint(tool_points(Q0)[0])], 'waypoints[0].position: zero-length segment'),
    ([ca.Waypoint(np.array([0.5, 0.0, 0.3]), None, ca.PATH_CIRC, np.array([0.5, 0.0, 0.3]))],
     'waypoints[0].circ_point'),
    ([ca.Waypoint(np.array([0.5, 0.0, 0.3]), None, ca.PATH_CIRC, None)],
     'waypoints[0].circ_point: missing'),
    ([ca.Waypoint(np.array([0.5, 0.0, 0.3]), None, 'ARC')], 'waypoints[0].path_type'),
    ([ca.Waypoint(np.array([0.5, 0.0, 0.3]), blend_radius_m=-1.0)],
     'waypoints[0].blend_radius'),
    ([ca.Waypoint(np.array([0.5, 0.0, 0.3]), blend_radius_m=0.5),
      ca.Waypoint(np.array([0.5, 0.1, 0.3]))], 'waypoints[0].blend_radius'),
])
def test_bad_input_names_the_field(waypoints, field):
    res = PLANNER.joint_path(Q0, waypoints)
    assert not res.success and res.reason == ca.REASON_INVALID_INPUT
    assert field in res.message


def test_collinear_via_and_half_circle_center_are_refused():
    a = tool_points(Q0)[0]
    b = a + np.array([0.0, 0.1, 0.0])
    for point, kind in ((a + np.array([0.0, 0.05, 0.0]), ca.CIRC_VIA),
                        (a + np.array([0.0, 0.05, 0.0]), ca.CIRC_CENTER)):
        res = PLANNER.joint_path(Q0, [ca.Waypoint(b, None, ca.PATH_CIRC, point, kind)])
        assert res.reason == ca.REASON_INVALID_INPUT
        assert 'collinear' in res.message and 'waypoints[0].circ_point' in res.message
    res = PLANNER.joint_path(Q0, [ca.Waypoint(b, None, ca.PATH_CIRC, a + [0.0, 0.0, 0.1],
                                              ca.CIRC_CENTER)])
    assert 'not on one circle' in res.message


def test_orientation_unreachable_names_the_waypoint():
    T = ROBOT.fk(np.array([-0.4, -1.0, -2.9, 1.2]))
    R = T[:3, :3] @ np.array([[1.0, 0, 0], [0, math.cos(0.3), -math.sin(0.3)],
                              [0, math.sin(0.3), math.cos(0.3)]])   # tilts the tool axis
    res = PLANNER.joint_path(Q0, [ca.Waypoint(T[:3, 3], R)])
    assert res.reason == ca.REASON_ORIENTATION
    assert 'waypoints[0].orientation' in res.message
    # position_only ignores it
    assert PLANNER.joint_path(Q0, [ca.Waypoint(T[:3, 3], R)], position_only=True).success


# --- timing ---------------------------------------------------------------------------------

def check_plan(plan, scale=1.0, limits=LIMITS):
    """Limits at every 1 kHz sample: joints (v, a, jerk), motor torques, tool speed/accel."""
    t, q, qd, qdd = samples_1khz(plan)
    assert np.all(np.diff(plan.t) > 0)
    assert np.all(ROBOT.within_limits(q))
    tol = 1e-6
    assert np.all(np.abs(qd) <= V * scale * (1 + tol) + tol)
    assert np.all(np.abs(qdd) <= A * scale ** 2 * (1 + 1e-3) + tol)
    jerk = np.abs(np.diff(qdd, axis=0)) / np.diff(t)[:, None]
    assert np.all(jerk <= JERK * (1 + 0.05)), np.max(jerk / JERK)
    tau = ROBOT.motor_torques(q, qd, qdd)
    assert np.all(np.abs(tau) <= to.torque_limits(ROBOT) * (1 + 1e-3))
    # tool speed and acceleration from the Jacobian (independent of the path's own dp)
    J = ROBOT.jacobian(q)[:, :3]
    v = np.linalg.norm(np.einsum('nij,nj->ni', J, qd), axis=1)
    assert v.max() <= limits.max_speed_m_s * scale * (1 + 1e-3)
    p = tool_points(q)
    acc = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=1) / DT ** 2
    assert acc.max() <= limits.max_accel_m_s2 * scale ** 2 * 1.05
    return t, q, qd, qdd


def test_timed_random_lins_deviation_limits_and_ends():
    rng = np.random.default_rng(121)
    starts, goals = ca.random_lin_segments(PLANNER, rng, 100)
    worst = 0.0
    for q0, T in zip(starts, goals):
        res = PLANNER.plan(tj.MotionState.at_rest(q0), [ca.Waypoint(T[:3, 3], T[:3, :3])],
                           LIMITS)
        assert res.success, res.message
        t, q, qd, qdd = check_plan(res.plan)
        dev = segment_distance(tool_points(q), tool_points(q0)[0], T[:3, 3]).max()
        worst = max(worst, dev)
        assert dev <= ca.DEVIATION_TOL_M
        T_end = ROBOT.fk(res.plan.q_goal)
        assert rotation_angle(T_end[:3, :3].T @ T[:3, :3]) < 1e-6
        np.testing.assert_array_equal(res.plan.q[0], q0)


def test_speed_scale_scales_the_tool_speed():
    q1 = np.array([-0.4, -1.0, -2.9, 1.2])
    full = PLANNER.plan(tj.MotionState.at_rest(Q0), [lin_goal(q1)], LIMITS)
    half = PLANNER.plan(tj.MotionState.at_rest(Q0), [lin_goal(q1)], LIMITS, speed_scale=0.5)
    assert full.success and half.success
    check_plan(half.plan, 0.5)
    assert half.plan.duration_s == pytest.approx(2.0 * full.plan.duration_s, rel=1e-6)


def test_blended_corners_never_stop_velocity_continuous_speed_grows_with_radius():
    scale = 0.4                      # programmed tool speed 0.2 m/s
    programmed = LIMITS.max_speed_m_s * scale
    corner = []
    for radius in (0.005, 0.02, 0.05):
        q_start, P, a, b, wps = corner_case(radius)
        res = PLANNER.plan(tj.MotionState.at_rest(q_start), wps, LIMITS, speed_scale=scale,
                           position_only=True)
        assert res.success, res.message
        t, q, qd, qdd = check_plan(res.plan, scale)
        p = tool_points(q)
        v = np.linalg.norm(np.einsum('nij,nj->ni', ROBOT.jacobian(q)[:, :3], qd), axis=1)
        near = np.linalg.norm(p - P, axis=1) < radius
        corner.append(v[near].min())
        # the tool keeps moving through the corner, below the speed the curvature allows
        # (normal acceleration: v^2 kappa <= a_max s^2, kappa >= 1 / radius here)
        assert corner[-1] > 0.05 * programmed
        assert corner[-1] <= math.sqrt(LIMITS.max_accel_m_s2 * scale ** 2 * radius)
        # continuous velocity: no step between 1 kHz samples beyond the acceleration limit
        assert np.max(np.abs(np.diff(qd, axis=0))) <= A.max() * scale ** 2 * DT * 1.01
    assert corner[0] < corner[1] < corner[2]


def test_lin_preempting_a_lin_continues_position_and_velocity():
    # a running LIN, preempted by a LIN to a goal 30 deg off its direction
    q1 = np.array([-0.4, -1.0, -2.9, 1.2])
    first = PLANNER.plan(tj.MotionState.at_rest(Q0), [lin_goal(q1)], LIMITS, speed_scale=0.5)
    state = first.plan.evaluate(0.2 * first.plan.duration_s)
    p, v = tool_points(state.q)[0], ROBOT.jacobian(state.q)[:3] @ state.qd
    speed = np.linalg.norm(v)
    turn = np.array([[math.cos(0.5), -math.sin(0.5), 0], [math.sin(0.5), math.cos(0.5), 0],
                     [0, 0, 1.0]])
    goal = p + 0.2 * turn @ (v / speed)
    # the entry blend: the joint path leaves along the current velocity (dq/ds sd = qd)
    entry = (v / speed, state.qd[3] / speed, 0.05)
    jp = PLANNER.joint_path(state.q, [ca.Waypoint(goal)], position_only=True, entry=entry)
    assert jp.success, jp.message
    np.testing.assert_allclose(jp.runs[0].q[0], state.q, atol=1e-12)
    np.testing.assert_allclose(jp.runs[0].dq[0] * speed, state.qd, atol=1e-9)
    assert segment_distance(tool_points(jp.runs[0].q[-1]), p, goal)[0] < 1e-9
    # timed: along the entry blend, or (when that timing fails) braked to rest first
    res = PLANNER.plan(state, [ca.Waypoint(goal)], LIMITS, speed_scale=0.5,
                       position_only=True)
    assert res.success, res.message
    assert 'entry blend' in res.note or 'braked to rest' in res.note
    np.testing.assert_allclose(res.plan.q[0], state.q, atol=1e-12)
    np.testing.assert_allclose(res.plan.qd[0], state.qd, atol=1e-6)
    # a brake uses the full joint limits (the timeline's cancel does the same): with the
    # velocity growing by a^2 / 2j while the acceleration is brought to 0, it may pass the
    # scaled limit
    check_plan(res.plan, 0.5 if 'entry blend' in res.note else 1.0)
    np.testing.assert_allclose(tool_points(res.plan.q_goal)[0], goal, atol=1e-9)


def test_fast_moving_start_is_braked_first_without_a_jump():
    # a joint move at 0.86 m/s of tool speed (above the 0.5 m/s limit), preempted by a LIN:
    # braked to rest within the joint limits (ruckig: q, qd, qdd continuous), then the LIN
    run = tj.plan_move(DESC, tj.MotionState.at_rest(Q0), np.array([-0.2, -1.1, -3.0, 0.8]))
    state = run.plan.evaluate(0.5 * run.plan.duration_s)
    goal = tool_points(np.array([0.2, -0.9, -2.8, 0.0]))[0]
    res = PLANNER.plan(state, [ca.Waypoint(goal)], LIMITS, position_only=True)
    assert res.success, res.message
    assert 'braked to rest' in res.note
    for x, y in ((res.plan.q[0], state.q), (res.plan.qd[0], state.qd),
                 (res.plan.qdd[0], state.qdd)):
        np.testing.assert_allclose(x, y, atol=1e-6)
    check_plan(res.plan, limits=ca.CartesianLimits(1.0, 10.0))   # the state was above 0.5
    np.testing.assert_allclose(tool_points(res.plan.q_goal)[0], goal, atol=1e-9)


def test_zero_radius_corner_stops_there():
    q_start, P, a, b, wps = corner_case(0.0)
    res = PLANNER.plan(tj.MotionState.at_rest(q_start), wps, LIMITS, position_only=True)
    assert res.success and len(res.path.runs) == 2
    t, q, qd, qdd = samples_1khz(res.plan)
    p = tool_points(q)
    i = int(np.argmin(np.linalg.norm(p - P, axis=1)))
    assert np.linalg.norm(p[i] - P) < 1e-6 and np.abs(qd[i]).max() < 1e-2


def test_roll_interpolation_is_c2_and_matches_its_end_conditions():
    """The roll's quintic Hermite: ends, end slopes and zero end curvature (finite differences)."""
    from parabot_model.cartesian import _hermite5
    roll, h = (0.3, 1.1, 2.0, -0.5), 0.07
    u = np.linspace(0.0, h, 2001)
    r, dr, ddr = _hermite5(roll, h, u)
    assert r[0] == pytest.approx(0.3, abs=1e-15) and r[-1] == pytest.approx(1.1, abs=1e-12)
    assert dr[0] == pytest.approx(2.0, abs=1e-12) and dr[-1] == pytest.approx(-0.5, abs=1e-10)
    assert abs(ddr[0]) < 1e-9 and abs(ddr[-1]) < 1e-7
    du = u[1] - u[0]
    assert np.max(np.abs(np.gradient(r, du)[2:-2] - dr[2:-2])) < 1e-5 * np.max(np.abs(dr))
    assert np.max(np.abs(np.gradient(dr, du)[2:-2] - ddr[2:-2])) < 1e-4 * np.max(np.abs(ddr))
    # linear data: the straight line itself
    r, dr, ddr = _hermite5((0.0, 0.7, 10.0, 10.0), 0.07, u)
    assert np.allclose(r, 10.0 * u, atol=1e-14) and np.allclose(ddr, 0.0, atol=1e-9)
