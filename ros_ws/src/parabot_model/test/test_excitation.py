"""
Excitation trajectories: the Fourier series, its rest conditions, limits and optimised cond(W).

Derivatives are checked by finite differences of the positions; cond(W) by numpy's SVD of
the base regressor (regressor.py), before and after the optimisation.
"""

import math

import numpy as np
from parabot_model import load_robot
from parabot_model.excitation import at_rest, condition_number, Fourier, initial, optimise, \
    violation
from parabot_model.limits import within_limits
from parabot_model.regressor import base_parameters

ROBOT = load_robot()
BASE = base_parameters(ROBOT)


def test_derivatives_match_finite_differences():
    rng = np.random.default_rng(0)
    a, b = at_rest(rng.normal(size=(4, 5)), rng.normal(size=(4, 5)))
    ex = Fourier(np.array(ROBOT.home), 0.1 * a, 0.1 * b, 10.0)
    t = np.linspace(0.5, 9.5, 50)
    h = 1e-5
    q, qd, qdd = ex.sample(t)
    qp, qdp, _ = ex.sample(t + h)
    qm, qdm, _ = ex.sample(t - h)
    assert np.abs((qp - qm) / (2 * h) - qd).max() < 1e-7
    assert np.abs((qdp - qdm) / (2 * h) - qdd).max() < 1e-6


def test_starts_and_ends_at_rest_at_the_start_pose():
    rng = np.random.default_rng(1)
    a, b = at_rest(rng.normal(size=(4, 6)), rng.normal(size=(4, 6)))
    ex = Fourier(np.array(ROBOT.home), a, b, 7.0, periods=2)
    q, qd, qdd = ex.sample(np.array([0.0, 7.0, 14.0]))
    assert np.abs(q - np.array(ROBOT.home)).max() < 1e-12
    assert np.abs(qd).max() < 1e-12 and np.abs(qdd).max() < 1e-12
    plan = ex.plan(50.0)
    assert math.isclose(plan.duration_s, 14.0)
    assert np.abs(plan.q_goal - np.array(ROBOT.home)).max() < 1e-12


def test_optimisation_lowers_cond_within_the_limits():
    start = initial(ROBOT, period_s=8.0, seed=0)
    res = optimise(ROBOT, BASE, start, n_samples=60, time_budget_s=math.inf, max_evaluations=45)
    assert res.cond_optimised < res.cond_initial
    # cond recomputed independently on other samples of the optimum and of the start
    assert condition_number(ROBOT, BASE, res.excitation, 200) < \
        condition_number(ROBOT, BASE, start, 200)
    q, qd, qdd = res.excitation.sample(np.linspace(0.0, 8.0, 400))
    assert violation(ROBOT, q, qd, qdd, ROBOT.motor_torques(q, qd, qdd)) == 0.0
    assert np.all(within_limits(ROBOT.description, q))
    lim = [ROBOT.description.limits[j] for j in ROBOT.motor_joints]
    assert np.all(np.abs(qd) <= np.array([x.velocity for x in lim]))
    assert np.all(np.abs(qdd) <= np.array([x.acceleration for x in lim]))
    assert np.all(np.abs(ROBOT.motor_torques(q, qd, qdd)) <= ROBOT.dynamics.peak_torque)
