"""
Tests of the motor check and of the static torques.

Motor check: RMS, peaks, verdicts and margins on hand-made torque histories; static
torques of the loop statics against the dynamic model at rest.
"""

import math

import numpy as np
from parabot_model.robot import load_robot
from parabot_model.sizing.config import arm_design, gravity_m_s2, parse_sizing
from parabot_model.sizing.loads import LoopLoads, solve_loop
from parabot_model.sizing.motors import motor_verdicts, rms
import pytest


def test_rms_of_a_sine_is_amplitude_over_sqrt2():
    t = np.linspace(0.0, 2.0, 20001)
    assert rms(3.0 * np.sin(2 * math.pi * t), t) == pytest.approx(3.0 / math.sqrt(2), rel=1e-6)
    assert rms(np.full_like(t, -2.0), t) == pytest.approx(2.0)


def test_verdicts_by_hand():
    t = np.linspace(0.0, 1.0, 1001)
    tau = np.zeros((t.size, 4))
    tau[:, 0] = 1.0                       # joint1 constant 1 N.m: RMS 1
    tau[:, 1] = 4.0 * np.sin(math.pi * t)  # joint2 peak 4, RMS 4/sqrt(2)
    tau[:, 2] = 12.0 * t                  # joint5 peak 12 > 9
    static = np.array([[0.0, 5.0, -3.0, 0.0]])
    v = motor_verdicts(['m'], [t], [tau], static, ['home'],
                       {'joint1': 9.0, 'joint2': 9.0, 'joint5': 9.0, 'joint4': 9.0}, 1.5)
    assert v['joint1'].peak_nm == pytest.approx(1.0) and v['joint1'].verdict == 'OK'
    assert v['joint1'].peak_margin == pytest.approx(8.0)
    assert v['joint1'].rms_margin == pytest.approx(0.5)
    # joint2: static 5 N.m beats the move's 4 N.m peak
    assert v['joint2'].peak_nm == pytest.approx(5.0)
    assert v['joint2'].peak_where == 'static pose home'
    assert v['joint2'].rms_nm == pytest.approx(4 / math.sqrt(2), rel=1e-5)
    assert v['joint2'].duty_cycle == pytest.approx((1.5 / (4 / math.sqrt(2))) ** 2, rel=1e-5)
    assert v['joint2'].verdict.startswith('peak OK; RMS above')
    assert v['joint5'].peak_nm == pytest.approx(12.0)
    assert v['joint5'].peak_margin == pytest.approx(9 / 12 - 1)
    assert v['joint5'].verdict.startswith('FAIL')


def test_static_torques_loop_statics_equal_dynamic_model_at_rest():
    robot = load_robot()
    design, payload = arm_design(robot.description)
    loads = LoopLoads(gravity_m_s2=gravity_m_s2(robot.description), payload_kg=payload)
    rng = np.random.default_rng(11)
    for _ in range(10):
        t2 = rng.uniform(-2.7, -0.4)
        t5 = t2 - rng.uniform(0.4, 2.7)
        q = np.array([rng.uniform(-2, 2), t2, t5, rng.uniform(-3, 3)])
        tau = robot.motor_torques(q, np.zeros(4), np.zeros(4), include_friction=False)
        sol = solve_loop(design, t2, t5, loads)
        assert tau[1] == pytest.approx(sol.tau2_nm, abs=1e-9)
        assert tau[2] == pytest.approx(sol.tau5_nm, abs=1e-9)


def test_continuous_rating_from_config():
    cfg = parse_sizing(load_robot().description)
    m = cfg.motor
    assert m.continuous_torque_nm == pytest.approx(m.motor_continuous_torque_nm
                                                   * m.gear_ratio['joint2'] * m.gear_efficiency)
    assert 'ASSUMED' in m.source
