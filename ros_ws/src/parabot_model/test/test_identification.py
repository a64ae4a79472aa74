"""
Identification math: a single-link pendulum synthesised analytically, identified exactly.

The pendulum (inertia I about its axis, first moment m*l, Coulomb Fs and viscous Fv friction,
gravity g) follows tau = I qdd + m l g sin(q) + Fs sign(qd) + Fv qd (Newton's law about the
axis, written out by hand here); q(t) is a sum of sines, so qd and the torque are known in
closed form. Only q, qd and tau are given to the identification, as /joint_states gives them.
"""

import math

import numpy as np
from parabot_model.identification import check_samples, derivative, filtered_rows, identify, \
    lowpass, prepare, Samples, weighted_least_squares
import pytest

G = 9.81
TRUE = np.array([0.05, 0.3, 0.2, 0.1])      # I kg.m^2, m*l kg.m, Fs N.m, Fv N.m.s/rad
AMPS = ((0.8, 0.25, 0.0), (0.3, 0.6, 0.5), (0.2, 1.1, 1.3))     # rad, Hz, phase


def pendulum_motion(t):
    q = sum(a * np.sin(2 * math.pi * f * t + p) for a, f, p in AMPS)
    qd = sum(a * 2 * math.pi * f * np.cos(2 * math.pi * f * t + p) for a, f, p in AMPS)
    qdd = sum(-a * (2 * math.pi * f) ** 2 * np.sin(2 * math.pi * f * t + p) for a, f, p in AMPS)
    return q, qd, qdd


def pendulum_regressor(q, qd, qdd):
    """(N, 1, 4): columns qdd, g sin q, sign qd, qd."""
    q, qd, qdd = (np.asarray(x)[:, 0] for x in (q, qd, qdd))
    return np.stack([qdd, G * np.sin(q), np.sign(qd), qd], axis=1)[:, None, :]


def pendulum_samples(duration_s=20.0, rate_hz=250.0, effort_noise=0.0, seed=0, jitter=False):
    t = np.arange(int(duration_s * rate_hz)) / rate_hz
    if jitter:      # non-uniform stamps (a publisher that is late now and then)
        t = t + np.random.default_rng(seed + 1).uniform(-0.3, 0.3, t.shape) / rate_hz
    q, qd, qdd = pendulum_motion(t)
    tau = (TRUE[0] * qdd + TRUE[1] * G * np.sin(q) + TRUE[2] * np.sign(qd) + TRUE[3] * qd)
    tau = tau + np.random.default_rng(seed).normal(0.0, effort_noise, t.shape)
    return Samples(t, q[:, None], qd[:, None], tau[:, None])


def test_noise_free_pendulum_is_identified_to_1e_6():
    s = pendulum_samples()
    assert check_samples(s) == ''
    res = identify([filtered_rows(prepare(s), pendulum_regressor)])
    assert np.max(np.abs(res.beta - TRUE) / np.abs(TRUE)) < 1e-6


def test_non_uniform_stamps_are_resampled():
    s = pendulum_samples(jitter=True)
    res = identify([filtered_rows(prepare(s), pendulum_regressor)])
    assert np.max(np.abs(res.beta - TRUE) / np.abs(TRUE)) < 1e-3


def test_noisy_pendulum_std_deviation_is_honest():
    """With effort noise the error is of the order of the reported std deviation."""
    errors, stds = [], []
    for seed in range(6):
        s = pendulum_samples(effort_noise=0.05, seed=seed)
        res = identify([filtered_rows(prepare(s), pendulum_regressor)])
        errors.append(res.beta - TRUE)
        stds.append(res.std)
    z = np.array(errors) / np.array(stds)
    assert np.all(np.abs(z) < 5.0)
    assert 0.2 < np.sqrt(np.mean(z ** 2)) < 3.0


def test_zero_phase_filter_has_no_delay():
    rate = 250.0
    t = np.arange(2500) / rate
    x = np.sin(2 * math.pi * 1.0 * t)
    y = lowpass(x, rate, 8.0)
    inner = slice(250, -250)
    assert np.abs(y[inner] - x[inner]).max() < 1e-6


def test_derivative_is_fourth_order():
    t = np.arange(1000) * 0.004
    err = np.abs(derivative(np.sin(3 * t), 0.004)[5:-5] - 3 * np.cos(3 * t[5:-5])).max()
    assert err < 1e-7


@pytest.mark.parametrize('case, expected', [
    ('short', 'too short'), ('nan', 'non-finite'), ('order', 'not strictly increasing')])
def test_bad_samples_are_named(case, expected):
    s = pendulum_samples(duration_s=20.0)
    if case == 'short':
        s = Samples(s.t[:500], s.q[:500], s.qd[:500], s.tau[:500])
    elif case == 'nan':
        tau = s.tau.copy()
        tau[7] = np.nan
        s = Samples(s.t, s.q, s.qd, tau)
    else:
        t = s.t.copy()
        t[10] = t[9]
        s = Samples(t, s.q, s.qd, s.tau)
    assert expected in check_samples(s)


def test_rank_deficient_regressor_is_refused():
    W = np.zeros((100, 1, 2))
    W[:, 0, 0] = np.linspace(1, 2, 100)
    W[:, 0, 1] = 2 * W[:, 0, 0]
    with pytest.raises(ValueError, match='rank'):
        weighted_least_squares(W, W[:, :, 0])
