"""
What a drive may be commanded: the range check of a motor reference and the torque clamp.

One owner for both ideas; dynamics_node and the simulator (simulation.py) call them.

* :func:`validate_reference` — a reference (q, qd, qdd) in motor order is refused, with the
  field, joint and value named, when a position is outside the joint limits or the
  parallelogram range (the limit check of the model, not a second one), or a velocity or an
  acceleration exceeds ``REFERENCE_LIMIT_FACTOR`` times its configured limit, or a value is
  not finite.
* :func:`saturate` — a torque vector clipped to each drive's peak torque
  (``design.drives.<joint>.peak_torque_nm``, :func:`peak_torques`); :func:`saturation_message`
  says which drive was clipped and from what.

Why ``REFERENCE_LIMIT_FACTOR = 50``: the factor separates a fault from a plan. Our planners
stay within 1x the velocity limits (speed_scale <= 1), but the configured accelerations are a
derating, not what the motors give: at peak torque the drives can accelerate a joint to at
most 29.5x its configured acceleration limit anywhere in the limit box (joint4: 295 rad/s^2
against 10; joint1 with the arm folded: 174 rad/s^2 against 6; largest |qdd_i| over
sum_j |inv(A)_ij| peak_j + |inv(A) g|_i, checked by the tests), which a torque-limited
time-optimal profile may ask for. 50 leaves room above that (a lighter payload, an identified
model) while bounding every torque the model computes from an accepted reference: at 50x the
velocity limits the Coriolis terms reach about 1.8e4 N.m, finite, and clamped to the peak
before any drive sees it. The issue's references (1e200 rad/s, 1e308 rad/s^2) are 1e199 and
1e307 times the limits.
"""

import math
from typing import Sequence

import numpy as np

from .description import MOTOR_JOINTS, RobotDescription
from .limits import check_limits

REFERENCE_LIMIT_FACTOR = 50.0
REFERENCE_FIELDS = ('q', 'qd', 'qdd')


def validate_reference(desc: RobotDescription, q, qd, qdd,
                       fields: Sequence[str] = REFERENCE_FIELDS) -> str:
    """
    Return '' when a drive may follow the motor reference (q, qd, qdd), else the reason.

    '' when the motor reference (q, qd, qdd), each (4,) in motor order, is one a drive may
    follow, else the reason naming the field (``fields``: the caller's names of the three
    vectors), the joint and the value, e.g.
    ``qd (joint2) = 1e+200 rad/s: beyond 50 x its velocity limit 2 rad/s``.
    A wrong shape raises ValueError (a programmer error). Cheap on the accepted path (the
    1 kHz-capable feedforward calls it on every reference).
    """
    values = [_four_floats(x, name) for name, x in zip(fields, (q, qd, qdd))]
    if not math.isfinite(sum(values[0]) + sum(values[1]) + sum(values[2])):
        for name, v in zip(fields, values):      # NaN/inf (or huge values summing to inf)
            for joint, x in zip(MOTOR_JOINTS, v):
                if not math.isfinite(x):
                    return f'{name} ({joint}) = {x!r}: not finite'
    reason, message = check_limits(desc, q if type(q) is np.ndarray else np.asarray(values[0]))
    if reason:
        return f'{fields[0]}: {message}'
    bounds = _bounds(desc)
    for name, v, (attr, unit, limits, allowed) in zip(fields[1:], values[1:], bounds):
        for joint, x, limit, high in zip(MOTOR_JOINTS, v, limits, allowed):
            if not -high <= x <= high:
                return (f'{name} ({joint}) = {x!r} {unit}: beyond {REFERENCE_LIMIT_FACTOR:g} x '
                        f'its {attr} limit {limit:g} {unit}')
    return ''


def _four_floats(x, name):
    if type(x) is np.ndarray and x.shape == (4,):
        return x.tolist()
    v = np.asarray(x, dtype=float)
    if v.shape != (4,):
        raise ValueError(f'{name}: expected shape (4,) in motor order {MOTOR_JOINTS}, '
                         f'got {v.shape}')
    return v.tolist()


_BOUNDS = {}        # id(description) -> (description, bounds): the scaled limits, once each


def _bounds(desc):
    """((attr, unit, limits, k x limits) for velocity and acceleration) of a description."""
    entry = _BOUNDS.get(id(desc))
    if entry is None or entry[0] is not desc:
        bounds = []
        for attr, unit in (('velocity', 'rad/s'), ('acceleration', 'rad/s^2')):
            limits = tuple(getattr(desc.limits[j], attr) for j in MOTOR_JOINTS)
            bounds.append((attr, unit, limits,
                           tuple(REFERENCE_LIMIT_FACTOR * x for x in limits)))
        entry = _BOUNDS[id(desc)] = (desc, tuple(bounds))
    return entry[1]


def peak_torques(robot) -> np.ndarray:
    """Each drive's peak torque (N.m), motor order, from design.drives of the robot config."""
    return np.asarray(robot.inertial_model.drive_vector('peak_torque_nm'), dtype=float)


def saturate(tau, peak_torque_nm, out=None):
    """
    Clip tau to [-peak, +peak] per drive.

    tau clipped to [-peak, +peak] per drive: an array (``out``: write into it), or a list
    of floats with peak_torque_nm a list too (the simulator's per-step form, 10x cheaper than
    np.clip on 4 values). A non-finite entry is not a torque: ValueError naming it (a clip
    would pass NaN through).
    """
    if type(tau) is list:
        clipped = [min(max(t, -p), p) for t, p in zip(tau, peak_torque_nm)]
        if math.isfinite(sum(clipped)):
            return clipped
        tau = np.array(clipped)
    else:
        tau = np.clip(tau, -peak_torque_nm, peak_torque_nm, out=out)
    if not np.isfinite(tau).all():
        i = np.argwhere(~np.isfinite(tau))[0]
        raise ValueError(f'tau[{", ".join(str(int(k)) for k in i)}]: non-finite torque '
                         f'{float(tau[tuple(i)])!r}')
    return tau


def saturation_message(tau, peak_torque_nm, joints: Sequence[str] = MOTOR_JOINTS) -> str:
    """
    Return '' when no drive exceeds its peak torque, else which one exceeds it most.

    '' when every |tau_i| <= its peak, else which drive exceeds it most (relative to its
    peak) and by what, e.g. ``joint1 torque 14.250 N.m beyond the drive's peak 9.000 N.m``.
    """
    tau = np.asarray(tau, dtype=float)
    peak = np.asarray(peak_torque_nm, dtype=float)
    over = np.abs(tau) / peak
    i = int(np.argmax(over))
    if not over[i] > 1.0:
        return ''
    return f"{joints[i]} torque {tau[i]:.3f} N.m beyond the drive's peak {peak[i]:.3f} N.m"
