"""NaN / inf motor angles are rejected by every kinematic entry point taking q, with a
ValueError naming the argument, the index, the joint and the value (not a NaN result, nor a
'math domain error')."""

import math
from pathlib import Path

import numpy as np
from parabot_model import differential, load_robot
import pytest

CONFIG_PATH = Path(__file__).resolve().parents[4] / 'config' / 'parabot.yaml'
ROBOT = load_robot(CONFIG_PATH)
GEO = ROBOT.geometry

ENTRY_POINTS = {
    'Robot.fk': ROBOT.fk,
    'Robot.frames': ROBOT.frames,
    'Robot.joint_angles': ROBOT.joint_angles,
    'Robot.passive': ROBOT.passive,
    'Robot.jacobian': ROBOT.jacobian,
    'Robot.jacobian(frame2)': lambda q: ROBOT.jacobian(q, frame='frame2'),
    'Robot.singularity_measure': ROBOT.singularity_measure,
    'Geometry.fk_generic': GEO.fk_generic,
    'Geometry.closure_residual': GEO.closure_residual,
    'position_jacobian_det': lambda q: differential.position_jacobian_det(GEO, q),
    'singularity_conditions': lambda q: differential.singularity_conditions(GEO, q),
    'manipulability': lambda q: differential.manipulability(GEO, q),
}


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf], ids=['nan', '+inf', '-inf'])
@pytest.mark.parametrize('name', sorted(ENTRY_POINTS))
def test_non_finite_q_rejected(name, bad):
    f = ENTRY_POINTS[name]
    q = np.array(ROBOT.home)
    q[2] = bad                                          # joint5
    with pytest.raises(ValueError, match=rf'^q\[2\] \(joint5\): non-finite value {bad!r}$'):
        f(q)
    with pytest.raises(ValueError, match=r'^q\[2\] \(joint5\): non-finite'):
        f(q.tolist())                                   # a list goes the same way
    Q = np.tile(np.array(ROBOT.home), (3, 1))
    Q[1, 3] = bad                                       # batch: row 1, joint4
    with pytest.raises(ValueError, match=rf'^q\[1, 3\] \(joint4\): non-finite value {bad!r}$'):
        f(Q)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf], ids=['nan', '+inf', '-inf'])
def test_ik_velocity_non_finite(bad):
    q = np.array(ROBOT.home)
    q[0] = bad
    with pytest.raises(ValueError, match=r'^q\[0\] \(joint1\): non-finite'):
        ROBOT.ik_velocity(q, np.zeros(6))
    twist = np.zeros(6)
    twist[4] = bad
    with pytest.raises(ValueError, match=rf'^twist\[4\]: non-finite value {bad!r}$'):
        ROBOT.ik_velocity(np.array(ROBOT.home), twist)


def test_large_finite_angles_still_accepted():
    # the cheap scalar check sums the four angles: an overflowing sum is not a non-finite angle
    q = np.array([1e308, 1e308, 1e308, 1e308])
    assert np.isfinite(ROBOT.passive(q)[1])
    assert ROBOT.joint_angles(q).shape == (7,)
