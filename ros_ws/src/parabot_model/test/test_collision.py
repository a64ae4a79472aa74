"""
Collision model: distances against hand calculations and coal, placement against the frames.

Expected values: closed-form distances worked out by hand (each case's derivation in its
comment), the frames of the geometric model (Geometry.frames) for the capsule end points, and
coal (the FCL successor, an independent library) for the robot against a scene.
"""

import math
from pathlib import Path

import coal
import numpy as np
from parabot_model import collision as co, load_robot, MOTOR_JOINTS, planning_scene as ps
from parabot_model.collision import segment_box_distance, segment_segment_distance
from parabot_model.geometry import rpy_matrix
import pytest

REPO_ROOT = Path(__file__).resolve().parents[4]
CONFIG_PATH = REPO_ROOT / 'config' / 'parabot.yaml'

TOL = 1e-9


@pytest.fixture(scope='module')
def robot():
    return load_robot(CONFIG_PATH)


@pytest.fixture(scope='module')
def model(robot):
    return co.load_collision_model(robot)


@pytest.fixture(scope='module')
def scene():
    return ps.load_scene(REPO_ROOT / 'config' / 'scene.yaml')


def _box(center=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), half=(0.5, 0.5, 0.5)):
    return np.array(center, float), rpy_matrix(*rpy), np.array(half, float)


def _random_q(robot, n, seed):
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    q = np.random.default_rng(seed).uniform(lo, hi, size=(4 * n, 4))
    return q[robot.within_limits(q)][:n]


# --- hand-computed cases ----------------------------------------------------------------------
def test_capsule_sphere_hand_cases():
    # capsule (0,0,0)-(1,0,0) r 0.1, sphere r 0.05: beside the segment the nearest point is
    # (0.5, 0, 0): sqrt(0.3^2 + 0.4^2) = 0.5, minus both radii
    a, b = np.zeros(3), np.array([1.0, 0.0, 0.0])
    d = co.point_segment_distance(np.array([0.5, 0.3, 0.4]), a, b) - 0.1 - 0.05
    assert abs(d - 0.35) <= TOL
    # beyond the end (2, 1, 2): nearest is the end (1,0,0): sqrt(1 + 1 + 4) = sqrt(6)
    d = co.point_segment_distance(np.array([2.0, 1.0, 2.0]), a, b) - 0.15
    assert abs(d - (math.sqrt(6.0) - 0.15)) <= TOL
    # before the start (-0.3, 0, 0.4): 0.5 from the start point
    assert abs(co.point_segment_distance(np.array([-0.3, 0.0, 0.4]), a, b) - 0.5) <= TOL


def test_capsule_capsule_hand_cases():
    cases = [
        # perpendicular, crossing above each other at 0.5
        ((-1, 0, 0), (1, 0, 0), (0, -1, 0.5), (0, 1, 0.5), 0.5),
        # parallel, overlapping along x, 0.3 apart
        ((0, 0, 0), (1, 0, 0), (0.5, 0.3, 0), (1.5, 0.3, 0), 0.3),
        # parallel, not overlapping: end (1,0,0) to start (2,1,0): sqrt(2)
        ((0, 0, 0), (1, 0, 0), (2, 1, 0), (3, 1, 0), math.sqrt(2.0)),
        # collinear, a gap of 2
        ((0, 0, 0), (1, 0, 0), (3, 0, 0), (4, 0, 0), 2.0),
        # skew, both clamped: (1,0,0) to (2,0,1): sqrt(2)
        ((0, 0, 0), (1, 0, 0), (2, -1, 1), (2, 1, 1), math.sqrt(2.0)),
        # crossing: 0
        ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), 0.0),
        # a point against a segment, interior: (0.25, 0.6, 0) -> 0.6
        ((0.25, 0.6, 0), (0.25, 0.6, 0), (0, 0, 0), (1, 0, 0), 0.6),
    ]
    for p1, q1, p2, q2, want in cases:
        got = segment_segment_distance(np.array(p1, float), np.array(q1, float),
                                       np.array(p2, float), np.array(q2, float))
        assert abs(got - want) <= TOL, (p1, q1, p2, q2, got, want)
        # symmetric in the two segments and in their direction
        got = segment_segment_distance(np.array(q2, float), np.array(p2, float),
                                       np.array(q1, float), np.array(p1, float))
        assert abs(got - want) <= TOL
    # minus the radii: a capsule pair
    r1, r2 = 0.05, 0.12
    got = segment_segment_distance(np.array([-1.0, 0, 0]), np.array([1.0, 0, 0]),
                                   np.array([0, -1.0, 0.5]), np.array([0, 1.0, 0.5])) - r1 - r2
    assert abs(got - 0.33) <= TOL


def test_capsule_box_hand_cases():
    c, R, h = _box()
    cases = [
        # vertical line beside the edge x = y = 0.5: sqrt(0.5^2 + 0.5^2)
        ((1, 1, -2), (1, 1, 2), math.sqrt(0.5)),
        # above the top face, parallel to it: 0.8 - 0.5
        ((-2, 0, 0.8), (2, 0, 0.8), 0.3),
        # the line x + y = 3 at z = 1.5: its nearest point to the corner (0.5, 0.5, 0.5) is
        # (1.5, 1.5, 1.5) (by symmetry, interior of the segment): sqrt(3) * 1
        ((1, 2, 1.5), (2, 1, 1.5), math.sqrt(3.0)),
        # through the box: 0
        ((-2, 0.1, 0.2), (2, -0.1, 0.0), 0.0),
        # an end point nearest, in front of a face: (0.9, 0, 0) -> 0.4
        ((0.9, 0, 0), (3, 0, 0), 0.4),
        # a point beside a corner (1, 1, 1): sqrt(3) * 0.5
        ((1, 1, 1), (1, 1, 1), math.sqrt(0.75)),
    ]
    for p, q, want in cases:
        got = segment_box_distance(np.array(p, float), np.array(q, float), c, R, h)
        assert abs(got - want) <= TOL, (p, q, got, want)
    # the same cases with the box and the segments moved and turned together
    T_R = rpy_matrix(0.3, -0.7, 1.1)
    T_p = np.array([0.2, -0.4, 1.3])
    for p, q, want in cases:
        P, Q = (T_R @ np.array(x, float) + T_p for x in (p, q))
        got = segment_box_distance(P, Q, T_p, T_R, h)
        assert abs(got - want) <= TOL, (p, q, got, want)
    # a capsule: minus the radius
    got = segment_box_distance(np.array([-2.0, 0, 0.8]), np.array([2.0, 0, 0.8]), c, R, h) - 0.1
    assert abs(got - 0.2) <= TOL


def test_box_distance_against_coal_random():
    """Random boxes and segments: our exact segment-box distance against coal's GJK."""
    rng = np.random.default_rng(3)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    for _ in range(200):
        half = rng.uniform(0.05, 0.5, 3)
        R = rpy_matrix(*rng.uniform(-3, 3, 3))
        c = rng.uniform(-1, 1, 3)
        p, q = rng.uniform(-2, 2, (2, 3))
        ours = float(segment_box_distance(p, q, c, R, half))
        if ours < 1e-3:
            continue                      # coal reports penetration depth inside
        mid, axis = 0.5 * (p + q), q - p
        length = float(np.linalg.norm(axis))
        res.clear()
        d = coal.distance(coal.Capsule(1e-12, length), _coal_tf(mid, _z_to(axis)),
                          coal.Box(*(2 * half)), _coal_tf(c, R), req, res)
        assert abs(ours - d) <= 1e-6, (ours, d)


def _z_to(axis):
    """Return a rotation whose z column is along axis."""
    z = np.asarray(axis, float)
    n = np.linalg.norm(z)
    z = z / n if n > 0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def _coal_tf(p, R):
    T = coal.Transform3s()
    T.setRotation(np.asarray(R, float))
    T.setTranslation(np.asarray(p, float))
    return T


# --- the robot's capsules -----------------------------------------------------------------
def test_capsules_sized_from_design(model, robot):
    by = {c.name: c for c in model.capsules}
    assert set(by) == {'motor_joint2', 'motor_joint5', 'upper_arm_tube', 'forearm_tube',
                       'wrist_motor', 'crank_tube', 'coupler_tube', 'payload'}
    # square tubes: half the diagonal of the section (design.bodies: 0.074, 0.014, 0.026)
    assert by['upper_arm_tube'].radius_m == pytest.approx(0.074 / math.sqrt(2.0), abs=TOL)
    assert by['crank_tube'].radius_m == pytest.approx(0.014 / math.sqrt(2.0), abs=TOL)
    assert by['coupler_tube'].radius_m == pytest.approx(0.026 / math.sqrt(2.0), abs=TOL)
    assert by['forearm_tube'].radius_m == pytest.approx(0.032, abs=TOL)   # round, 64 mm
    assert by['payload'].radius_m == model.payload_radius_m


def test_capsule_ends_follow_the_closed_loop_frames(model, robot):
    """The ends sit on the joint origins of the frames (Geometry.frames, the loop closed)."""
    q = _random_q(robot, 50, 1)
    P = model.points(q)
    f = robot.frames(q)
    idx = {c.name: 2 * k for k, c in enumerate(model.capsules)}

    def end(name, which):
        return P[:, idx[name] + which]

    d2, d3, d4 = (robot.description.lengths_m[k] for k in ('d2', 'd3', 'd4'))
    origin = np.zeros_like(P[:, 0])
    np.testing.assert_allclose(end('upper_arm_tube', 0), origin, atol=TOL)
    np.testing.assert_allclose(end('upper_arm_tube', 1), f[3][:, :3, 3], atol=TOL)   # O3
    np.testing.assert_allclose(end('crank_tube', 1), f[6][:, :3, 3], atol=TOL)       # O6
    np.testing.assert_allclose(end('coupler_tube', 0), f[6][:, :3, 3], atol=TOL)
    np.testing.assert_allclose(end('coupler_tube', 1), f[7][:, :3, 3], atol=TOL)     # O7
    np.testing.assert_allclose(end('forearm_tube', 0), f['7c'][:, :3, 3], atol=TOL)
    np.testing.assert_allclose(end('forearm_tube', 1), f[4][:, :3, 3], atol=TOL)     # O4
    np.testing.assert_allclose(end('payload', 0), robot.fk(q)[:, :3, 3], atol=TOL)
    # lengths: the parallelogram's sides
    for name, length in (('upper_arm_tube', d2), ('crank_tube', d3), ('coupler_tube', d2),
                         ('forearm_tube', d3 + d4)):
        np.testing.assert_allclose(np.linalg.norm(end(name, 1) - end(name, 0), axis=1),
                                   length, atol=TOL)
    # one configuration gives the same as the batch
    np.testing.assert_allclose(model.points(q[0]), P[0], atol=1e-12)


def test_lipschitz_bounds_hold(model, robot):
    """No end point moves faster than the bounds the path check relies on (finite steps)."""
    q = _random_q(robot, 300, 2)
    h = 1e-6
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        speed = np.linalg.norm(model.points(q + e) - model.points(q - e), axis=2) / (2 * h)
        assert np.all(speed <= model.lipschitz_max[j] * (1 + 1e-6) + 1e-9), j


def _coal_robot_scene_distance(model, q, scene):
    """Smallest distance robot capsules - scene objects with coal (cylinders as capsules)."""
    P = model.points(q)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    best = math.inf
    for k, cap in enumerate(model.capsules):
        a, b = P[2 * k], P[2 * k + 1]
        length = float(np.linalg.norm(b - a))
        geom = coal.Sphere(cap.radius_m) if length < 1e-12 else \
            coal.Capsule(cap.radius_m, length)
        tf = _coal_tf(0.5 * (a + b), _z_to(b - a))
        for o in scene.objects:
            T = o.T
            if o.kind == 'box':
                other = coal.Box(*o.dimensions)
            elif o.kind == 'sphere':
                other = coal.Sphere(o.dimensions[0])
            else:   # our model of a cylinder: the capsule containing it
                other = coal.Capsule(o.dimensions[0], o.dimensions[1])
            res.clear()
            best = min(best, coal.distance(geom, tf, other, _coal_tf(T[:3, 3], T[:3, :3]),
                                           req, res))
    return best


def test_scene_distance_against_coal(model, robot, scene):
    objects = list(scene.objects) + [
        ps.make_object('ball', 'sphere', (0.05,), (0.3, -0.2, 0.25)),
        ps.make_object('post', 'cylinder', (0.03, 0.4), (0.25, 0.25, 0.1), (0.2, 0.1, 0.0))]
    sc = ps.PlanningScene(tuple(objects))
    q = _random_q(robot, 60, 4)
    ours = model.clearance(q, sc, include_self=False).distance_m
    checked = 0
    for qi, d in zip(q, ours):
        if d <= 1e-3:
            continue        # coal's penetration depth is another quantity
        assert abs(_coal_robot_scene_distance(model, qi, sc) - d) <= 1e-6
        checked += 1
    assert checked >= 20


def test_in_collision_batch_matches_single_and_distance(model, robot, scene):
    q = _random_q(robot, 400, 5)
    batch = model.in_collision(q, scene)
    single = np.array([model.in_collision(x, scene) for x in q])
    np.testing.assert_array_equal(batch, single)
    d = model.distances(q, scene).distance_m
    np.testing.assert_array_equal(batch, d < model.margin_m)
    assert 0 < batch.sum() < len(q)       # both kinds present: the test can fail


# --- self-collision -------------------------------------------------------------------------
def test_self_collision_matrix_is_the_stored_one(model):
    """Sampling again with the stored count and seed gives the stored matrix (not stale)."""
    stored = model.matrix
    assert stored is not None and stored.samples >= 10000
    fresh = co.self_collision_matrix(co.CollisionModel(model.robot, model.payload_radius_m),
                                     stored.samples, stored.seed)
    assert set(fresh.enabled) == set(stored.enabled)
    assert set(fresh.never) == set(stored.never)
    assert set(fresh.always) == set(stored.always)


def test_self_collision_matrix_random_check(model, robot):
    """With other samples: the disabled-always pairs touch everywhere, the never pairs nowhere."""
    q = _random_q(robot, 3000, 99)
    names = model.names
    index = {n: i for i, n in enumerate(names)}
    full = co.CollisionModel(robot, model.payload_radius_m)
    for group, expect in (('always', True), ('never', False)):
        pairs = [(index[a], index[b]) for a, b in getattr(model.matrix, group)]
        touch = full.self_distances(q, pairs) <= 0.0
        assert np.all(touch == expect), group
    # the enabled pair (coupler beside the upper arm, at small psi) does touch sometimes
    pairs = [(index[a], index[b]) for a, b in model.matrix.enabled]
    touch = full.self_distances(q, pairs) <= 0.0
    assert np.all(touch.any(axis=0)) and not np.all(touch)


def test_coupler_upper_arm_contact_hand_computed(model, robot):
    """The coupler runs parallel to the upper arm at d3 sin(psi): they touch below that."""
    d3 = robot.description.lengths_m['d3']
    by = {c.name: c for c in model.capsules}
    r = by['upper_arm_tube'].radius_m + by['coupler_tube'].radius_m
    for psi in (0.36, 0.5, 1.0, 1.57):
        q = np.array([0.2, -1.2, -1.2 - psi, 0.3])
        i, j = model.names.index('coupler_tube'), model.names.index('upper_arm_tube')
        d = float(model.self_distances(q[None], [(i, j)])[0, 0])
        assert abs(d - (d3 * math.sin(psi) - r)) <= TOL


# --- paths ------------------------------------------------------------------------------------
def test_path_check_finds_the_fixture_and_names_it(model, robot, scene):
    above_pick = robot.ik(np.array([0.35, -0.30, 0.30]), position_only=True).q
    above_place = robot.ik(np.array([0.35, 0.30, 0.30]), position_only=True).q
    assert not model.in_collision(above_pick, scene)
    assert not model.in_collision(above_place, scene)
    check = model.check_joint_path(np.stack([above_pick, above_place]), scene)
    assert not check.ok
    assert check.pair[1] == 'fixture' and check.index == 0
    assert 'fixture' in check.message
    # dense sampling (independent of the advancement) finds the same obstacle, and nothing
    # before the point the check reports
    u = np.linspace(0.0, 1.0, 20001)[:, None]
    qs = above_pick + u * (above_place - above_pick)
    c = model.distances(qs, scene)
    hit = np.nonzero(c.distance_m < 0.0)[0]
    assert hit.size and c.pair[hit[0]][1] == 'fixture'
    u_hit = np.linalg.norm(check.q - above_pick) / np.linalg.norm(above_place - above_pick)
    assert u_hit <= u[hit[0], 0] + 1e-9


def test_path_check_never_misses_a_thin_contact(model, robot):
    """A tiny sphere grazed between two samples far apart: the advancement still finds it."""
    q0 = np.array([-0.8, -1.5708, -3.1416, 0.0])
    q1 = np.array([0.8, -1.5708, -3.1416, 0.0])
    # the tool point sweeps a circle of radius 0.4 at z = 0.4: put a 5 mm ball on it
    ball = ps.make_object('grain', 'sphere', (0.005,), (0.4, 0.0, 0.4 + model.payload_radius_m
                                                        + 0.004))
    sc = ps.PlanningScene((ball,))
    assert not model.in_collision(q0, sc) and not model.in_collision(q1, sc)
    check = model.check_joint_path(np.stack([q0, q1]), sc)
    assert not check.ok and check.pair == ('payload', 'grain')
    # and a free sweep (dense sampling confirms it) is free
    ball = ps.make_object('grain', 'sphere', (0.005,), (0.4, 0.0, 0.4 + model.payload_radius_m
                                                        + 0.02))
    sc = ps.PlanningScene((ball,))
    check = model.check_joint_path(np.stack([q0, q1]), sc)
    qs = q0 + np.linspace(0, 1, 5001)[:, None] * (q1 - q0)
    dense = model.distances(qs, sc).distance_m.min()
    assert dense > 0.01 and check.ok
