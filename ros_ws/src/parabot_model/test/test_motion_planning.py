"""
Collision-free planning: refusals naming the pair, paths around the fixture, self-collision.

Independent checks: the contact of the coupler with the upper arm from the parallelogram's
geometry (the coupler runs parallel to the upper arm at d3 sin(psi)); the planned polylines
re-checked by dense sampling and, for self-collision, with coal on the capsules.
"""

import math
from pathlib import Path

import coal
import numpy as np
from parabot_model import collision as co, limits, load_robot, MOTOR_JOINTS
from parabot_model import motion_planning as mp, planning_scene as ps
import pytest

REPO_ROOT = Path(__file__).resolve().parents[4]
CONFIG_PATH = REPO_ROOT / 'config' / 'parabot.yaml'


@pytest.fixture(scope='module')
def robot():
    return load_robot(CONFIG_PATH)


@pytest.fixture(scope='module')
def model(robot):
    return co.load_collision_model(robot)


@pytest.fixture(scope='module')
def scene():
    return ps.load_scene(REPO_ROOT / 'config' / 'scene.yaml')


@pytest.fixture(scope='module')
def planner(robot, model, scene):
    return mp.MotionPlanner(robot, model, scene, seed=7)


def _dense(W, per_segment=400):
    return np.concatenate([a + np.linspace(0, 1, per_segment)[:, None] * (b - a)
                           for a, b in zip(W[:-1], W[1:])] + [W[-1:]])


def test_goal_in_self_collision_refused_with_the_pair(planner, robot, model):
    # psi = 0.36 rad is inside the parallelogram range [0.349, 2.79], but the coupler is then
    # d3 sin(psi) = 0.0704 m from the upper arm's axis, less than the two capsule radii
    # (0.0523 + 0.0184 = 0.0707 m): a self-collision of the enabled pair
    q_goal = np.array([0.0, -2.0, -2.0 - 0.36, 0.0])
    assert limits.check_limits(robot.description, q_goal).ok
    d3 = robot.description.lengths_m['d3']
    by = {c.name: c for c in model.capsules}
    assert d3 * math.sin(0.36) < by['upper_arm_tube'].radius_m + by['coupler_tube'].radius_m
    res = planner.plan_path(robot.home, q_goal)
    assert not res.success and res.reason == mp.REASON_GOAL_IN_COLLISION
    assert set(res.pair) == {'coupler_tube', 'upper_arm_tube'}
    assert 'self-collision' in res.message and 'coupler_tube' in res.message


def test_start_in_collision_refused(planner, robot, scene):
    fixture = scene.get('fixture')
    inside = robot.ik(np.array(fixture.xyz) + [0.0, 0.0, 0.1], position_only=True)
    assert inside.success
    res = planner.plan_path(inside.q, robot.home)
    assert res.reason == mp.REASON_START_IN_COLLISION and res.pair[1] == 'fixture'
    assert 'fixture' in res.message


def test_target_outside_limits_refused(planner, robot):
    q = np.array(robot.home)
    q[0] = 3.5
    res = planner.plan_path(robot.home, q)
    assert res.reason == limits.REASON_JOINT_LIMITS and 'joint1' in res.message


def test_bad_budget_refused(planner, robot):
    res = planner.plan_path(robot.home, robot.home, time_budget_s=math.nan)
    assert res.reason == mp.REASON_INVALID_INPUT and 'time_budget_s' in res.message


def test_plans_around_the_fixture(planner, robot, model, scene):
    above_pick = robot.ik(np.array([0.35, -0.30, 0.30]), position_only=True).q
    above_place = robot.ik(np.array([0.35, 0.30, 0.30]), position_only=True).q
    assert not model.check_joint_path(np.stack([above_pick, above_place]), scene).ok
    res = planner.plan_path(above_pick, above_place, time_budget_s=1.0)
    assert res.success and not res.straight and res.waypoints.shape[0] >= 3
    np.testing.assert_array_equal(res.waypoints[0], above_pick)
    np.testing.assert_array_equal(res.waypoints[-1], above_place)
    dense = _dense(res.waypoints)
    assert np.all(robot.within_limits(dense))
    # dense sampling, independent of the advancement: clear of everything by the margin
    # (up to what the dense samples can miss between them: checked with 400 per segment)
    assert model.distances(dense, scene).distance_m.min() > 0.5 * planner.margin_m


def test_planning_failed_when_the_budget_runs_out(planner, robot, model, scene):
    """A detour needed and 0.1 ms to find it: PLANNING_FAILED naming the budget."""
    above_pick = robot.ik(np.array([0.35, -0.30, 0.30]), position_only=True).q
    above_place = robot.ik(np.array([0.35, 0.30, 0.30]), position_only=True).q
    res = planner.plan_path(above_pick, above_place, time_budget_s=1e-4)
    assert res.reason == mp.REASON_PLANNING_FAILED and '0.0001 s' in res.message


def _coal_capsule(cap, a, b):
    length = float(np.linalg.norm(b - a))
    z = (b - a) / length
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    T = coal.Transform3s()
    T.setRotation(np.stack([x, np.cross(z, x), z], axis=1))
    T.setTranslation(0.5 * (a + b))
    return coal.Capsule(cap.radius_m, length), T


def test_random_plans_never_self_collide(robot, model):
    """Random starts and goals near the small-psi edge: no enabled pair touches (coal)."""
    planner = mp.MotionPlanner(robot, model, None, seed=11)
    desc = robot.description
    lo = np.array([desc.limits[j].lower for j in MOTOR_JOINTS])
    hi = np.array([desc.limits[j].upper for j in MOTOR_JOINTS])
    rng = np.random.default_rng(5)
    q = rng.uniform(lo, hi, size=(4000, 4))
    q = q[robot.within_limits(q) & (q[:, 1] - q[:, 2] < 0.6)]
    # free and holdable at rest (MotionPlanner.check_state), so that a plan can start and end
    free = q[[planner.check_state(x, 'start')[0] == '' for x in q]]
    assert free.shape[0] >= 40
    names = model.names
    req, res_c = coal.DistanceRequest(), coal.DistanceResult()
    for k in range(10):
        res = planner.plan_path(free[2 * k], free[2 * k + 1], time_budget_s=1.0)
        assert res.success, res.message
        dense = _dense(res.waypoints, 100)
        P = model.points(dense)
        for a_name, b_name in model.matrix.enabled:
            i, j = names.index(a_name), names.index(b_name)
            for row in P[::5]:
                gi, ti = _coal_capsule(model.capsules[i], row[2 * i], row[2 * i + 1])
                gj, tj = _coal_capsule(model.capsules[j], row[2 * j], row[2 * j + 1])
                res_c.clear()
                assert coal.distance(gi, ti, gj, tj, req, res_c) > 0.0


def test_timed_plan_is_free_and_within_the_torques(planner, robot, model, scene):
    """The time-optimal plan around the fixture: at 1 kHz, clear and within peak torque."""
    above_pick = robot.ik(np.array([0.35, -0.30, 0.30]), position_only=True).q
    above_place = robot.ik(np.array([0.35, 0.30, 0.30]), position_only=True).q
    res = planner.plan(above_pick, above_place, time_budget_s=1.0)
    assert res.success, res.message
    plan = res.plan
    np.testing.assert_allclose(plan.q_start, above_pick, atol=1e-9)
    np.testing.assert_allclose(plan.q_goal, above_place, atol=1e-9)
    t = np.linspace(0.0, plan.duration_s, int(plan.duration_s * 1000) + 1)
    q, qd, qdd = plan.sample_arrays(t)
    assert model.distances(q, scene).distance_m.min() > planner.check_margin_m
    tau = np.abs(robot.motor_torques(q, qd, qdd))
    assert np.all(tau <= np.asarray(robot.dynamics.peak_torque)[None, :])
    for i, joint in enumerate(MOTOR_JOINTS):
        assert np.abs(qd[:, i]).max() <= robot.description.limits[joint].velocity * (1 + 1e-6)
