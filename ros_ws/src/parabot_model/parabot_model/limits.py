"""
The motor joints' position windows and the parallelogram range: the one check of both.

A configuration q (motor order, ``desc.motor_joints``) is within limits when every motor angle
lies in its window ``limits.<joint>.position`` and the parallelogram angle
psi = joint2 - joint5 lies in ``parallelogram: [min_angle, max_angle]``, each to
:data:`LIMIT_TOL_RAD` (a limit hit exactly, to rounding, counts as inside).
:func:`check_limits` answers for one configuration with a :class:`LimitCheck` (reason and a
message naming the joint and the value); :func:`within_limits` is the same rule vectorised
over (N, 4). :func:`feasible_polygon` is the set of (theta2, theta5) this rule allows.

The module reads only ``desc.limits``, ``desc.parallelogram_range`` and ``desc.motor_joints``,
so the loader (description.py) can check its named configurations with it.
"""

import math
from typing import NamedTuple

import numpy as np

REASON_OK = ''
REASON_JOINT_LIMITS = 'joint_limits'          # a motor angle outside its window
REASON_PARALLELOGRAM = 'parallelogram_limit'  # psi outside [min_angle, max_angle] (or crossed)
REASON_INVALID_INPUT = 'invalid_input'        # NaN / inf
LIMIT_TOL_RAD = 1e-12      # a limit hit exactly (to rounding) still counts as inside


def format_outside(value: float, lower: float, upper: float, min_digits: int = 3):
    """
    Return (value, lower, upper) as strings with the fewest significant digits that show it.

    The same number of digits (at least `min_digits`) for all three, the fewest with which the
    printed value still lies outside the printed [lower, upper] (``0.429`` outside
    ``[-2.79, -0.349]``; a value 1e-9 beyond a limit gets the ten or so digits that show it);
    the rejection messages of the limits, the IK and the planners print numbers this way
    instead of 17 digits. A value that is not outside (or NaN) prints with `min_digits`.
    """
    for digits in range(min_digits, 18):
        text = tuple(_float_text(x, digits) for x in (value, lower, upper))
        if not float(text[1]) <= float(text[0]) <= float(text[2]):
            return text
    return tuple(_float_text(x, min_digits) for x in (value, lower, upper))


def _float_text(x, digits):
    """Return x with `digits` significant digits, still looking like a float (10.0, not 10)."""
    text = f'{float(x):.{digits}g}'
    return text if any(c in text for c in '.en') else text + '.0'


class LimitCheck(NamedTuple):
    """
    The answer of :func:`check_limits`: a reason and a message.

    ``reason`` is '' (within limits) or one of the REASON_* constants; ``message`` names the
    joint (or the parallelogram angle) and the value.
    """

    reason: str
    message: str

    @property
    def ok(self) -> bool:
        return not self.reason


def _motor_vector(desc, q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (4,) or q.ndim > 2:
        raise ValueError(f'q: expected shape (4,) or (N, 4) in motor order '
                         f'{desc.motor_joints}, got {q.shape}')
    return q


def check_limits(desc, q) -> LimitCheck:
    """
    Whether motor angles q (4,) are within the joint windows and the parallelogram range.

    A non-finite angle gives REASON_INVALID_INPUT, then the first joint outside its window
    REASON_JOINT_LIMITS (``joint2 = 0.1 outside its limits [-2.8, -0.3]``), then psi outside
    the range REASON_PARALLELOGRAM (``parallelogram angle joint2 - joint5 = 0.1 outside
    [0.35, 2.79]``). Raises ValueError only for a shape other than (4,).
    """
    q = _motor_vector(desc, q)
    if q.ndim != 1:
        raise ValueError(f'q: expected shape (4,), got {q.shape} (within_limits takes (N, 4))')
    values = q.tolist()
    joints = desc.motor_joints
    for joint, v in zip(joints, values):
        if not math.isfinite(v):
            return LimitCheck(REASON_INVALID_INPUT, f'{joint} = {v!r} is not finite')
    for joint, v in zip(joints, values):
        lim = desc.limits[joint]
        if not lim.lower - LIMIT_TOL_RAD <= v <= lim.upper + LIMIT_TOL_RAD:
            v, lo, hi = format_outside(v, lim.lower, lim.upper)
            return LimitCheck(REASON_JOINT_LIMITS, f'{joint} = {v} outside its limits '
                                                   f'[{lo}, {hi}]')
    psi = values[1] - values[2]
    pmin, pmax = desc.parallelogram_range
    if not pmin - LIMIT_TOL_RAD <= psi <= pmax + LIMIT_TOL_RAD:
        psi, lo, hi = format_outside(psi, pmin, pmax)
        return LimitCheck(REASON_PARALLELOGRAM, f'parallelogram angle joint2 - joint5 = '
                                                f'{psi} outside [{lo}, {hi}]')
    return LimitCheck(REASON_OK, '')


def within_limits(desc, q):
    """
    Apply the rule of :func:`check_limits` as a bool, vectorised.

    q (4,) -> bool, q (N, 4) -> (N,) bool array (a row with NaN is False).
    """
    q = _motor_vector(desc, q)
    if q.ndim == 1:
        return check_limits(desc, q).ok
    joints = desc.motor_joints
    lo = np.array([desc.limits[j].lower for j in joints]) - LIMIT_TOL_RAD
    hi = np.array([desc.limits[j].upper for j in joints]) + LIMIT_TOL_RAD
    psi = q[:, 1] - q[:, 2]
    pmin, pmax = desc.parallelogram_range
    with np.errstate(invalid='ignore'):
        return (np.all((q >= lo) & (q <= hi), axis=1) & (psi >= pmin - LIMIT_TOL_RAD)
                & (psi <= pmax + LIMIT_TOL_RAD))


def feasible_polygon(desc) -> np.ndarray:
    """
    Vertices (theta2, theta5) of the set these limits allow, counter-clockwise.

    The (joint2, joint5) limit box clipped by min_angle <= theta2 - theta5 <= max_angle
    (Sutherland–Hodgman; convex). Vertices closer than 1e-9 rad are merged; (K, 2), K = 0 when
    the range and the box do not meet.
    """
    a, b = desc.limits['joint2'].lower, desc.limits['joint2'].upper
    c, d = desc.limits['joint5'].lower, desc.limits['joint5'].upper
    pmin, pmax = desc.parallelogram_range
    poly = [(a, c), (b, c), (b, d), (a, d)]
    # half-planes g(t2, t5) >= 0
    for g in (lambda p: (p[0] - p[1]) - pmin, lambda p: pmax - (p[0] - p[1])):
        out = []
        for i, p in enumerate(poly):
            q = poly[(i + 1) % len(poly)]
            gp, gq = g(p), g(q)
            if gp >= 0.0:
                out.append(p)
            if (gp >= 0.0) != (gq >= 0.0):
                s = gp / (gp - gq)
                out.append((p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])))
        poly = out
    merged = []
    for p in poly:
        if not merged or math.dist(p, merged[-1]) > 1e-9:
            merged.append(p)
    if len(merged) > 1 and math.dist(merged[0], merged[-1]) <= 1e-9:
        merged.pop()
    return np.array(merged, dtype=float).reshape(-1, 2)
