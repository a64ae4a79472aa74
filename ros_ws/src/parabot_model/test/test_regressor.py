"""
The regressor W(q, qd, qdd) and the base parameters.

References that do not come from regressor.py: the dynamic model's motor_torques (the generated
closed form of _dynamics_generated.py, its own derivation), numpy's matrix rank, Khalil's
symbolic grouping rules for a revolute joint, and the hand statics of a point mass.
"""

import numpy as np
from parabot_model import load_robot
from parabot_model.inertia import BODIES
from parabot_model.regressor import base_parameters, N_STANDARD, random_states, Regressor, \
    STANDARD_NAMES, standard_vector
import pytest

ROBOT = load_robot()
REG = Regressor(ROBOT)
PHI = standard_vector(ROBOT.dynamics.model)
BASE = base_parameters(ROBOT)
D2, D3, D4 = (ROBOT.description.lengths_m[k] for k in ('d2', 'd3', 'd4'))


def test_regressor_times_parameters_is_the_model_torque():
    q, qd, qdd = random_states(ROBOT, 300, seed=11)
    tau = ROBOT.motor_torques(q, qd, qdd)
    W = REG.matrix(q, qd, qdd)
    assert W.shape == (300, 4, N_STANDARD)
    assert np.abs(W @ PHI - tau).max() < 1e-9
    # single state
    assert np.abs(REG.matrix(q[0], qd[0], qdd[0]) @ PHI - tau[0]).max() < 1e-9


def test_regressor_is_linear_in_every_parameter():
    """Other parameter values: W @ phi' equals the model built with phi' (reference NE)."""
    rng = np.random.default_rng(4)
    q, qd, qdd = random_states(ROBOT, 50, seed=12)
    dyn = ROBOT.dynamics
    # scale body 3 and the friction: the reference Newton-Euler with these values
    phi = PHI.copy()
    phi[20:30] *= 1.3
    for k in range(4):
        phi[60 + 3 * k + 1] = rng.uniform(0.1, 1.0)
    saved = dyn.mass[3], dyn.ms[3].copy(), dyn.J[3].copy(), dyn.Fs.copy()
    try:
        dyn.mass[3], dyn.ms[3], dyn.J[3] = saved[0] * 1.3, saved[1] * 1.3, saved[2] * 1.3
        dyn.Fs = phi[[61, 64, 67, 70]]
        ref = dyn.motor_torques_reference(q, qd, qdd)
    finally:
        dyn.mass[3], dyn.ms[3], dyn.J[3], dyn.Fs = saved
    assert np.abs(REG.torques(q, qd, qdd, phi) - ref).max() < 1e-9


def test_base_count_is_the_rank_of_W():
    W = REG.matrix(*random_states(ROBOT, 250, seed=99)).reshape(-1, N_STANDARD)
    assert BASE.count == np.linalg.matrix_rank(W) == 34


def test_base_regressor_reproduces_the_torques_of_any_parameters():
    rng = np.random.default_rng(7)
    q, qd, qdd = random_states(ROBOT, 100, seed=21)     # other states than the QR's
    W = REG.matrix(q, qd, qdd)
    for _ in range(3):
        phi = rng.normal(size=N_STANDARD)
        assert np.abs(BASE.columns(W) @ BASE.values(phi) - W @ phi).max() < 1e-8


def _coeff(base_name, std_name):
    i = BASE.names.index(base_name)
    return BASE.P[i, STANDARD_NAMES.index(std_name)]


def test_khalil_rules_for_the_revolute_wrist_joint():
    """
    Joint 4 (revolute, alpha = -pi/2, r = d4): XX4R = XX4 - YY4 and MZ4, M4 go to body 3.

    Khalil & Dombre, grouping of YY_j, MZ_j, M_j of a revolute joint j into j-1: MY_{j-1} gets
    -sin(alpha_j) (MZ_j + r_j M_j) = MZ4 + d4 M4.
    """
    assert BASE.expression(BASE.names.index('XX4R')) == 'XX4 - YY4'
    assert _coeff('MY3R', 'MZ4') == pytest.approx(1.0, abs=1e-9)
    # ... and body 3's mass at O3 then acts on the loop: in all, M4 at O4 weighs like a point
    # mass at O4, which (hand statics of the parallelogram) gives MY3R 0.6 = d3 + d4 per kg
    assert _coeff('MY3R', 'M4') == pytest.approx(D3 + D4, abs=1e-9)
    assert _coeff('MY3R', 'M3') == pytest.approx(D3, abs=1e-9)


def test_a_mass_at_the_elbow_acts_on_the_upper_arm_at_d2():
    """MX6R (upper arm first moment, joint 2's gravity term) holds M3 and M4 times d2."""
    assert _coeff('MX6R', 'M3') == pytest.approx(D2, abs=1e-9)
    assert _coeff('MX6R', 'M4') == pytest.approx(D2, abs=1e-9)


def test_parameters_without_effect_are_reported():
    """Body 1 turns about z0 only: its M, MX, MY, MZ and XX..YZ never act."""
    names = {STANDARD_NAMES[k] for k in BASE.unidentifiable}
    for n in ('M1', 'MX1', 'MY1', 'MZ1', 'XX1', 'XY1', 'XZ1', 'YY1', 'YZ1', 'M2'):
        assert n in names
    W = REG.matrix(*random_states(ROBOT, 50, seed=3))
    for k in BASE.unidentifiable:
        assert not np.any(BASE.P[:, k])
    assert {f'ZZ{j}' for j in BODIES if j != 4}.isdisjoint(names)
    assert np.abs(W[..., list(BASE.unidentifiable)]).max() < 1e-9
