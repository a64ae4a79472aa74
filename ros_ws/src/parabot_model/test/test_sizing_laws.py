"""
Motor check by motion law (sizing/laws.py): the committed table reproduced at a coarse setting.

The §4.7 table of docs/sizing/motion_laws.md is recomputed with 61 samples per move (the
report: 201): T_kin comes from the limits alone and must match to the printed digits; the
peak and RMS torques and T_mot within 3 %. Independently of our table: T_kin of each law is
the hand formula max_j max(C_v D_j / v_j, sqrt(C_a D_j / a_j)); at T_mot the governing motor
is at its rating (just above it 0.5 % faster); and, at one duration, the motion torque of the
laws is in the order of their peak-acceleration factors.
"""

import math
from pathlib import Path
import re

import numpy as np
from parabot_model.description import MOTOR_JOINTS
from parabot_model.motion_laws import LawPlan, shortest_duration
from parabot_model.robot import load_robot
from parabot_model.sizing.laws import _run, compare_laws, IDX, section_47_move
import pytest

REPO = Path(__file__).resolve().parents[4]
ROBOT = load_robot()


@pytest.fixture(scope='module')
def coarse():
    return compare_laws(ROBOT, [section_47_move()], 61)


def _committed_rows():
    text = (REPO / 'docs' / 'sizing' / 'motion_laws.md').read_text()
    block = text.split('### The §4.7 move')[1].split('###')[0]
    rows = {}
    for line in block.splitlines():
        cells = [c.strip() for c in line.strip('|').split('|')]
        if len(cells) == 8 and re.match(r'^[a-z_]+$', cells[0]) and cells[0] != 'law':
            rows[cells[0]] = cells
    return rows


def _nums(cell):
    return [float(x) for x in cell.split(' / ')]


def test_committed_table_reproduced_at_a_coarse_setting(coarse):
    rows = _committed_rows()
    assert set(rows) == set(coarse)
    for name, r in coarse.items():
        cells = rows[name]
        k, m = r.kinematic[0], r.motor[0]
        assert f'{k.duration_s:.3f}' == cells[3]
        np.testing.assert_allclose(k.peak_nm, _nums(cells[4]), rtol=0.03)
        np.testing.assert_allclose(k.rms_nm, _nums(cells[5]), rtol=0.03)
        assert m is not None and m.duration_s == pytest.approx(float(cells[6]), rel=0.03)


def test_t_kin_is_the_hand_formula_and_t_mot_is_at_the_rating(coarse):
    desc = ROBOT.description
    v = np.array([desc.limits[j].velocity for j in MOTOR_JOINTS])
    a = np.array([desc.limits[j].acceleration for j in MOTOR_JOINTS])
    _, q0, q1 = section_47_move()
    D = np.abs(np.subtract(q1, q0))
    rating = np.asarray(ROBOT.dynamics.peak_torque)[IDX]
    for name, r in coarse.items():
        k = r.kinematic[0]
        if name != 'trapezoidal':
            hand = max(np.max(k.velocity_factor * D / v),
                       np.max(np.sqrt(k.acceleration_factor * D / a)))
            assert k.duration_s == pytest.approx(hand, rel=1e-12)
        T, law = shortest_duration(name, np.subtract(q1, q0), v, a)
        m = r.motor[0]
        at = _run(ROBOT, LawPlan(q0, q1, m.duration_s, law), 61)
        faster = _run(ROBOT, LawPlan(q0, q1, m.duration_s * 0.995, law), 61)
        assert np.all(at.peak_nm <= rating)
        assert np.any(faster.peak_nm > rating)
        assert np.max(at.peak_nm / rating) == pytest.approx(1.0, abs=0.01)


def test_same_duration_motion_torque_follows_the_acceleration_factor(coarse):
    order = sorted(coarse, key=lambda n: coarse[n].same_duration[0].acceleration_factor)
    for k in range(len(IDX)):
        motion = [coarse[n].same_duration[0].inertial_peak_nm[k] for n in order]
        assert all(x < y for x, y in zip(motion, motion[1:])), (order, motion)
    assert math.isfinite(sum(coarse[n].kinematic[0].duration_s for n in order))
