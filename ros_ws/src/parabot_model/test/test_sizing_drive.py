"""
Drive-train sizing (sizing/drive.py): the ratio study against the planner and the motor line.

- at the configured ratio the study's robot is the configured robot (same torques), and the
  study's demo-cycle time equals the time-optimal planner's plans of the configured robot on
  the same moves, summed (acceptance of issue 17);
- the output line by hand: stall eta N Tm, no-load w0 / N, Tm = 9 / (65.5 eta);
- a plan timed with the torque-speed line respects the exact line at every motoring sample,
  and the line is a real constraint: at a low no-load speed it lengthens the move.
"""

import dataclasses
import math

import numpy as np
from parabot_model.description import default_config_path, load_description
from parabot_model.robot import load_robot
from parabot_model.sizing.config import arm_design, parse_sizing
from parabot_model.sizing.drive import demo_cycle, parse_drive_train, ratio_study, \
    robot_at_ratio, time_move, total
from parabot_model.sizing.optimise import load_raw_config
from parabot_model.time_optimal import DEFAULT_TORQUE_MARGIN, parameterize_path, \
    straight_path
import pytest

PATH = default_config_path()
DESC = load_description(PATH)
RAW = load_raw_config(PATH)
CFG = parse_sizing(DESC)
DESIGN, _ = arm_design(DESC)
DRIVE = parse_drive_train(DESC, CFG)


def test_output_line_by_hand():
    eta = CFG.motor.gear_efficiency
    assert DRIVE.motor_stall_nm[0] == pytest.approx(9.0 / (65.5 * eta), rel=1e-12)
    assert DRIVE.stall_nm(131.0)[0] == pytest.approx(eta * 131.0 * 9.0 / (65.5 * eta))
    assert DRIVE.no_load_rad_s(65.5) == pytest.approx(583.0 / 65.5)
    assert DRIVE.stall_nm(DRIVE.ratio_cfg)[0] == 9.0


def test_study_at_the_configured_ratio_equals_the_planner():
    robot = load_robot(PATH)
    same = robot_at_ratio(RAW, DESIGN, DRIVE, DRIVE.ratio_cfg)
    q = np.array([[0.3, -1.2, -2.8, 0.5], [-1.0, -0.9, -3.3, 2.0]])
    qd = np.array([[1.0, -0.5, 0.7, 2.0], [0.2, 0.4, -0.9, -1.0]])
    np.testing.assert_allclose(same.motor_torques(q, qd, qd), robot.motor_torques(q, qd, qd),
                               rtol=1e-12, atol=1e-12)
    moves = demo_cycle(robot, DRIVE)
    study = ratio_study(RAW, DESIGN, DRIVE, {'demo': moves}, ratios=[DRIVE.ratio_cfg],
                        progress=lambda m: None)
    planner = sum(parameterize_path(robot, straight_path(a, b)).plan.duration_s
                  for _, a, b in moves)
    assert total(study['demo'][DRIVE.ratio_cfg]['peak']) == pytest.approx(planner, rel=1e-12)
    assert math.isfinite(planner) and planner > 0.5


def test_line_plan_respects_the_line_and_binds_at_a_low_no_load_speed():
    robot = load_robot(PATH)
    _, a, b = demo_cycle(robot, DRIVE)[3]          # above_pick -> above_place: the longest
    slow = dataclasses.replace(DRIVE, motor_no_load_rad_s=DRIVE.motor_no_load_rad_s * 0.35)
    t_peak, _, _, _ = time_move(robot, a, b, slow, DRIVE.ratio_cfg, False)
    t_line, msg, ratio, plan = time_move(robot, a, b, slow, DRIVE.ratio_cfg, True)
    assert plan is not None, msg
    assert ratio <= 1.0
    assert t_line > t_peak * 1.01
    # independent check of the line at the plan's samples
    t = np.linspace(0.0, plan.duration_s, 3001)
    q, qd, qdd = plan.sample_arrays(t)
    tau = robot.motor_torques(q, qd, qdd)
    line = DEFAULT_TORQUE_MARGIN * slow.stall_nm(DRIVE.ratio_cfg) \
        * (1 - np.abs(qd) / slow.no_load_rad_s(65.5))
    motoring = tau * qd > 0
    assert np.all(np.abs(tau)[motoring] <= line[motoring] + 1e-9)
