"""
NaN / inf and out-of-range angles are rejected by every kinematic entry point taking q.

A ValueError names the argument, the index, the joint and the value (not a NaN result, nor a
'math domain error'); angles are bounded by description.ANGLE_BOUND_RAD (1e6 rad).
"""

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


def test_angles_up_to_the_bound_accepted():
    # the bound itself is inside; fk is 2 pi periodic in every motor angle, so the pose at
    # +-1e6 rad is the pose at the angle reduced by the nearest multiple of 2 pi (the reduction
    # by the double 2 pi is off by k (2 pi - double(2 pi)) < 1e-10 rad at k = 1.6e5)
    q = np.array([1e6, -1e6, -1e6 + 0.5, 1e6])
    assert ROBOT.joint_angles(q).shape == (7,)
    reduced = np.array([math.remainder(v, 2 * math.pi) for v in q])
    np.testing.assert_allclose(ROBOT.fk(q), ROBOT.fk(reduced), atol=1e-9)
    # a sum of squares above 1e12 with each angle inside is not a refusal
    assert np.isfinite(ROBOT.passive([9e5, 9e5, 9e5, 9e5])[1])


@pytest.mark.parametrize('name', sorted(ENTRY_POINTS))
def test_angle_beyond_the_bound_refused(name):
    f = ENTRY_POINTS[name]
    q = np.array(ROBOT.home)
    q[2] = -1000000.5                                   # joint5, just beyond 1e6 rad
    with pytest.raises(ValueError, match=r'^q\[2\] \(joint5\): -1000000\.5 outside '
                                         r'\[-1e\+06, 1e\+06\] rad$'):
        f(q)
    Q = np.tile(np.array(ROBOT.home), (3, 1))
    Q[2, 0] = 1e308                                     # batch: row 2, joint1
    with pytest.raises(ValueError, match=r'^q\[2, 0\] \(joint1\): 1e\+308 outside '):
        f(Q)


def test_twist_beyond_the_bound_refused():
    twist = np.zeros(6)
    twist[1] = 2e6                                      # m/s
    with pytest.raises(ValueError, match=r'^twist\[1\]: 2000000\.0 outside \[-1e\+06, '
                                         r'1e\+06\] m/s or rad/s$'):
        ROBOT.ik_velocity(np.array(ROBOT.home), twist)
    with pytest.raises(ValueError, match=r'^damping: 1e\+300 outside \(0, 1e\+06\]$'):
        ROBOT.ik_velocity(np.array(ROBOT.home), np.zeros(6), damping=1e300)
