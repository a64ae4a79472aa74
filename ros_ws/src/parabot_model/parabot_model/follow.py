"""
A given trajectory (points in time) as a plan, its limit check, and its tolerance verdicts.

The pure part of the FollowTrajectory action (parabot_control/follow_trajectory.py, shaped
after control_msgs/FollowJointTrajectory).

:func:`plan_from_points` turns points (t, q and optionally qd, qdd, motor order) into a
trajectory.SampledPlan: a quintic Hermite between the points matching the given positions,
velocities and accelerations; with positions only, a C2 cubic spline through them (scipy's
CubicSpline), at rest at both ends, gives the velocities and accelerations. A start state
(the reference when the goal arrives) is put at t = 0 before points that start later, or
replaces a first point at t = 0 that is within START_TOLERANCE_RAD of it.
:func:`check_plan_limits`: positions and the parallelogram range on the whole path
(trajectory.check_path), velocity and acceleration every LIMIT_CHECK_DT_S.
:func:`tolerance_violation`: the first motor whose |expected - measured| exceeds its tolerance
(0 = unchecked).
"""

from typing import Optional, Tuple

import numpy as np
from numpy.typing import ArrayLike

from . import trajectory as tj
from .description import MOTOR_JOINTS

START_TOLERANCE_RAD = 1e-3       # a first point at t = 0 must be this close to the reference
LIMIT_CHECK_DT_S = 0.004


def plan_from_points(t, q, qd=None, qdd=None,
                     start=None) -> Tuple[Optional[tj.SampledPlan], str]:
    """
    Return (SampledPlan, '') of trajectory points, or (None, reason).

    t (K,) s, q (K, 4); qd, qdd (K, 4) or None (then a C2 cubic spline through q, at rest at
    both ends). start: a MotionState put at t = 0 when t[0] > 0 (the trajectory is reached from
    it), or that replaces the first point when t[0] == 0.
    """
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.size < 1 or (t.size < 2 and (start is None or t[0] == 0.0)):
        return None, 'trajectory.points: need at least 2 points (or 1 after time 0)'
    if t[0] < 0.0 or not np.all(np.diff(t) > 0.0):
        return None, 'trajectory.points: time_from_start must be >= 0 and strictly increasing'
    if qd is None:
        from scipy.interpolate import CubicSpline
        tt, qq = t, q
        v0 = np.zeros(4)
        if start is not None and t[0] > 0.0:
            tt, qq = np.concatenate([[0.0], t]), np.vstack([start.q, q])
            v0 = np.asarray(start.qd, dtype=float)
        spline = CubicSpline(tt, qq, axis=0, bc_type=((1, v0), (1, np.zeros(4))))
        t, q = tt, qq
        qd, qdd = spline(t, 1), spline(t, 2)
        qd[-1] = 0.0        # the clamped end condition: 0 up to rounding
        qdd[-1] = 0.0
    else:
        qd = np.asarray(qd, dtype=float)
        qdd = np.asarray(qdd, dtype=float)
        if start is not None and t[0] > 0.0:
            t = np.concatenate([[0.0], t])
            q, qd, qdd = (np.vstack([getattr(start, f), a])
                          for f, a in (('q', q), ('qd', qd), ('qdd', qdd)))
    if start is not None and t[0] == 0.0:
        far = np.abs(q[0] - start.q)
        if far.max() > START_TOLERANCE_RAD:
            j = int(np.argmax(far))
            return None, (f'trajectory.points[0] is at t = 0 but {MOTOR_JOINTS[j]} = '
                          f'{float(q[0, j])!r} is {far[j]:.4g} rad from the current reference '
                          f'{float(start.q[j])!r} (at most {START_TOLERANCE_RAD:g}; or start '
                          f'it later)')
        q, qd, qdd = q.copy(), qd.copy(), qdd.copy()
        q[0], qd[0], qdd[0] = start.q, start.qd, start.qdd
    if np.any(qd[-1] != 0.0) or np.any(qdd[-1] != 0.0):
        return None, 'trajectory.points[-1]: the last point must be at rest (velocities and ' \
            'accelerations 0)'
    return tj.SampledPlan(t, q, qd, qdd, profile='follow_trajectory'), ''


def check_plan_limits(desc, plan) -> str:
    """'' when the plan stays within the position, parallelogram, velocity and accel limits."""
    reason, message = tj.check_path(desc, plan)
    if reason:
        return message
    lim = tj.KinematicLimits.from_description(desc)
    t = np.append(np.arange(0.0, plan.duration_s, LIMIT_CHECK_DT_S), plan.duration_s)
    _, qd, qdd = plan.sample_arrays(t)
    for name, values, bound, unit in (('velocity', qd, lim.velocity, 'rad/s'),
                                      ('acceleration', qdd, lim.acceleration, 'rad/s^2')):
        over = np.abs(values) > bound * (1.0 + 1e-9)
        if over.any():
            k, j = (int(v[0]) for v in np.nonzero(over))
            return (f'trajectory: {MOTOR_JOINTS[j]} {name} {float(values[k, j]):.6g} {unit} at '
                    f't = {float(t[k]):.3f} s beyond its limit {float(bound[j]):g} {unit}')
    return ''


def tolerance_violation(expected: ArrayLike, measured: ArrayLike,
                        tolerance: ArrayLike) -> Tuple[int, np.ndarray]:
    """
    Return (j, error): the first motor j whose |expected - measured| > tolerance, else -1.

    expected, measured, tolerance (4,) in motor order; a tolerance of 0 leaves that motor
    unchecked; error = expected - measured (4,).
    """
    err = np.asarray(expected, dtype=float) - np.asarray(measured, dtype=float)
    tol = np.asarray(tolerance, dtype=float)
    over = (tol > 0.0) & (np.abs(err) > tol)
    return (int(np.argmax(over)) if over.any() else -1), err
