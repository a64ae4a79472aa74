"""
The motion laws of thesis §4.7.1 (motion_laws.py): boundary values, derivatives and peaks.

Expected peaks are found numerically, independently of the closed forms: |r'|, |r''|, |r'''|
on a fine grid, each local maximum then refined by a bounded scalar optimiser (scipy) on the
derivative obtained by finite differences of r itself (not the coded derivative), so a wrong
coded derivative or factor fails. The trapezoid's shortest duration is checked against the
one-joint textbook case D/v + v/a and the triangle 2 sqrt(D/a).
"""

import math

import numpy as np
from parabot_model.motion_laws import law, LawPlan, LAWS, plan_law, shortest_duration
from parabot_model.trajectory import KinematicLimits
import pytest
from scipy.optimize import minimize_scalar

SHAPES = [(n, 0.5) for n in LAWS] + [('trapezoidal', 0.3), ('trapezoidal', 0.1)]


def _fd(f, s, h):
    return (f(s + h) - f(s - h)) / (2.0 * h)


def _numeric_peak(g, lo=0.0, hi=1.0, n=20001):
    """Return max |g| on [lo, hi]: a grid, then each of the three best cells refined."""
    s = np.linspace(lo, hi, n)
    v = np.abs(g(s))
    best = float(v.max())
    for i in np.argsort(v)[-3:]:
        a, b = s[max(i - 1, 0)], s[min(i + 1, n - 1)]
        res = minimize_scalar(lambda x: -abs(float(g(np.array([x]))[0])), bounds=(a, b),
                              method='bounded', options={'xatol': 1e-12})
        best = max(best, -float(res.fun))
    return best


@pytest.mark.parametrize('name,shape', SHAPES)
def test_boundary_values_and_derivatives_by_finite_differences(name, shape):
    m = law(name, shape)
    r, rd, rdd, _ = m.profile(np.array([0.0, 1.0]))
    np.testing.assert_allclose(r, [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(rd, [0.0, 0.0], atol=1e-12)
    s = np.linspace(0.003, 0.997, 997)
    s = s[np.abs(s - shape) > 2e-3]
    s = s[np.abs(s - (1 - shape)) > 2e-3]           # off the trapezoid's acceleration steps
    h = 1e-5
    r_of = (lambda x: m.profile(x)[0])
    np.testing.assert_allclose(m.profile(s)[1], _fd(r_of, s, h), atol=1e-8)
    rd_of = (lambda x: m.profile(x)[1])
    np.testing.assert_allclose(m.profile(s)[2], _fd(rd_of, s, h), atol=1e-6)
    assert np.all(m.profile(np.linspace(0, 1, 5001))[1] >= -1e-12)    # monotone law


@pytest.mark.parametrize('name,shape', SHAPES)
def test_peak_factors_match_numeric_maxima(name, shape):
    """C_v = max r', C_a = max r'' (from finite differences of r), C_j = max r'''."""
    m = law(name, shape)
    h = 1e-4

    def rd(x):
        return _fd(lambda y: m.profile(y)[0], x, 1e-6)

    def rdd(x):
        return (m.profile(x + h)[0] - 2 * m.profile(x)[0] + m.profile(x - h)[0]) / h ** 2

    # the coded derivatives (each checked against finite differences of r above): 1e-9
    for k, factor in ((1, m.velocity_factor), (2, m.acceleration_factor),
                      (3, m.jerk_factor)):
        if math.isfinite(factor):
            assert factor == pytest.approx(_numeric_peak(lambda x: m.profile(x)[k]), abs=1e-9)
    # finite differences of r itself: truncation and the trapezoid's kinks leave O(h)
    assert m.velocity_factor == pytest.approx(_numeric_peak(rd), rel=1e-5)
    assert m.acceleration_factor == pytest.approx(_numeric_peak(rdd, h, 1 - h), rel=1e-5)
    if math.isfinite(m.jerk_factor):
        jerk_fd = _numeric_peak(lambda x: _fd(lambda y: m.profile(y)[2], x, 1e-6))
        assert m.jerk_factor == pytest.approx(jerk_fd, rel=1e-5)


def test_hand_values_of_the_factors():
    """Check by hand: cycloidal 2, 2 pi, 4 pi^2; sine jerk 2, 8, 16 pi; triangle 2, 4."""
    assert (law('cycloidal').velocity_factor, law('cycloidal').acceleration_factor,
            law('cycloidal').jerk_factor) == pytest.approx((2, 2 * math.pi, 4 * math.pi ** 2))
    assert (law('sinusoidal_jerk').velocity_factor, law('sinusoidal_jerk').acceleration_factor,
            law('sinusoidal_jerk').jerk_factor) == pytest.approx((2, 8, 16 * math.pi))
    assert (law('trapezoidal', 0.5).velocity_factor,
            law('trapezoidal', 0.5).acceleration_factor) == pytest.approx((2, 4))
    assert (law('trapezoidal', 1 / 3).velocity_factor,
            law('trapezoidal', 1 / 3).acceleration_factor) == pytest.approx((1.5, 4.5))
    assert law('quintic').acceleration_factor == pytest.approx(10 / math.sqrt(3))


def test_trapezoid_shortest_duration_is_the_textbook_one():
    D, v, a = 2.0, 1.5, 3.0                       # cruise: D/v + v/a
    T, m = shortest_duration('trapezoidal', [D], [v], [a])
    assert T == pytest.approx(D / v + v / a, abs=1e-12)
    assert m.velocity_factor * D / T == pytest.approx(v, abs=1e-12)
    assert m.acceleration_factor * D / T ** 2 == pytest.approx(a, abs=1e-12)
    T, m = shortest_duration('trapezoidal', [0.3], [1.5], [3.0])   # triangle: 2 sqrt(D/a)
    assert T == pytest.approx(2 * math.sqrt(0.1), abs=1e-12) and m.shape == 0.5


@pytest.mark.parametrize('name', LAWS)
def test_synchronised_plan_peaks_within_limits_and_sampled(name):
    limits = KinematicLimits(np.array([3.0, 2.0, 2.0, 4.0]), np.array([6.0, 5.0, 5.0, 10.0]),
                             np.array([40.0, 30.0, 30.0, 80.0]))
    q0 = np.array([-1.0, -1.5, -3.0, 0.0])
    q1 = np.array([1.2, -0.6, -2.4, 2.0])
    plan = plan_law(name, q0, q1, limits)
    assert isinstance(plan, LawPlan)
    v, a, _ = plan.peaks()
    assert np.all(v <= limits.velocity * (1 + 1e-12))
    assert np.all(a <= limits.acceleration * (1 + 1e-12))
    assert np.any(np.isclose(v, limits.velocity)) or np.any(np.isclose(a, limits.acceleration))
    t = np.linspace(0.0, plan.duration_s, 40001)
    q, qd, qdd = plan.sample_arrays(t)
    np.testing.assert_allclose(np.abs(qd).max(axis=0), v, rtol=1e-6)
    np.testing.assert_allclose(np.abs(qdd).max(axis=0), a, rtol=1e-3)
    np.testing.assert_allclose(q[-1], q1, atol=1e-12)
    assert plan.evaluate(plan.duration_s + 1.0).is_at_rest()
    assert isinstance(plan, LawPlan)
