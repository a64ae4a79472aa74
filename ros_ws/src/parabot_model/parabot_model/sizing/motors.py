"""
Motor check (thesis §4.7.3): peak and RMS torques against the GM9236 ratings.

Peak and RMS torque of motors 1, 2, 5 over the demanding trajectories and the worst static
poses, against the GM9236 ratings.

- peak: max |tau| over every sample of every move and every static pose of the grid, against
  the peak output torque of design.drives (9 N.m, thesis §4.7.3); margin = rating / peak - 1.
- RMS: per move sqrt(mean tau^2) over the move (uniform samples in time), the largest over
  the moves, against the continuous rating of sizing.motor (ASSUMED, see config). When the RMS
  of motion exceeds it, the motor can still run that move a fraction (Tc / Trms)^2 of the time
  if it carries no torque at rest (the thesis's irreversible gears hold the arm, §1.4.3): that
  fraction is reported as the allowed duty cycle.
"""

from dataclasses import dataclass
import math
from typing import Dict, Sequence

import numpy as np

from .dynamic import Move
from ..description import MOTOR_JOINTS

CHECKED_MOTORS = MOTOR_JOINTS[:3]      # joint1, joint2, joint5: the arm motors (not the wrist)


@dataclass(frozen=True)
class MotorVerdict:
    joint: str
    peak_nm: float
    peak_where: str
    rms_nm: float
    rms_where: str
    static_peak_nm: float
    peak_rating_nm: float
    continuous_rating_nm: float

    @property
    def peak_margin(self):
        return self.peak_rating_nm / self.peak_nm - 1.0 if self.peak_nm > 0 else math.inf

    @property
    def rms_margin(self):
        return self.continuous_rating_nm / self.rms_nm - 1.0 if self.rms_nm > 0 else math.inf

    @property
    def static_margin_continuous(self):
        """Return the margin holding the worst static pose, against the continuous rating."""
        if self.static_peak_nm == 0.0:
            return math.inf
        return self.continuous_rating_nm / self.static_peak_nm - 1.0

    @property
    def duty_cycle(self):
        """Largest fraction of time the worst move can be run (1 = continuously)."""
        if self.rms_nm == 0.0:
            return 1.0
        return min(1.0, (self.continuous_rating_nm / self.rms_nm) ** 2)

    @property
    def verdict(self):
        if self.peak_nm > self.peak_rating_nm:
            return 'FAIL: peak torque above the rating'
        if self.rms_nm > self.continuous_rating_nm:
            return (f'peak OK; RMS above the continuous rating: duty cycle <= '
                    f'{100 * self.duty_cycle:.0f} % (needs the arm held by its gears at rest)')
        return 'OK'


def rms(values, t_s):
    """Time RMS of samples on a uniform or non-uniform grid (trapezoid)."""
    values, t_s = np.asarray(values, dtype=float), np.asarray(t_s, dtype=float)
    T = t_s[-1] - t_s[0]
    if T <= 0.0:
        return float(np.sqrt(np.mean(values ** 2)))
    return float(np.sqrt(np.trapezoid(values ** 2, t_s) / T))


def motor_verdicts(move_names: Sequence[str], move_times: Sequence[np.ndarray],
                   move_torques: Sequence[np.ndarray], static_torques: np.ndarray,
                   static_names: Sequence[str], peak_rating: Dict[str, float],
                   continuous_rating_nm: float) -> Dict[str, MotorVerdict]:
    """move_torques: per move (N, 4) motor order; static_torques (P, 4)."""
    out = {}
    for joint in CHECKED_MOTORS:
        k = MOTOR_JOINTS.index(joint)
        peak, where, best_rms, rms_where = 0.0, '', 0.0, ''
        for name, t, tau in zip(move_names, move_times, move_torques):
            i = int(np.argmax(np.abs(tau[:, k])))
            if abs(tau[i, k]) > peak:
                peak, where = float(abs(tau[i, k])), f'{name} at t = {t[i]:.2f} s'
            r = rms(tau[:, k], t)
            if r > best_rms:
                best_rms, rms_where = r, name
        static_peak = 0.0
        if len(static_torques):
            i = int(np.argmax(np.abs(static_torques[:, k])))
            static_peak = float(abs(static_torques[i, k]))
            if static_peak > peak:
                peak, where = static_peak, f'static pose {static_names[i]}'
        out[joint] = MotorVerdict(joint=joint, peak_nm=peak, peak_where=where, rms_nm=best_rms,
                                  rms_where=rms_where, static_peak_nm=static_peak,
                                  peak_rating_nm=peak_rating[joint],
                                  continuous_rating_nm=continuous_rating_nm)
    return out


def scaled_moves(moves, scale):
    """
    Return the same paths run with accelerations times `scale`.

    Durations / sqrt(scale), velocities times sqrt(scale).
    """
    r = math.sqrt(scale)
    return [Move(m.name, m.t_s / r, m.q, m.qd * r, m.qdd * scale) for m in moves]


def acceleration_scale(robot, moves, static_peak_nm: Dict[str, float],
                       peak_rating: Dict[str, float], tol=1e-3, s_max=4.0):
    """
    Find the largest acceleration-limit factor s <= s_max the motors' peak ratings allow.

    Largest factor s <= s_max on the joint acceleration limits (velocities by sqrt(s)) for
    which motors 1, 2, 5 stay within their peak rating on every move; 0 if a static pose
    already exceeds it. Bisection on s (the peak grows with s).
    """
    if any(static_peak_nm[j] > peak_rating[j] for j in CHECKED_MOTORS):
        return 0.0
    q = np.concatenate([m.q for m in moves])
    qd = np.concatenate([m.qd for m in moves])
    qdd = np.concatenate([m.qdd for m in moves])
    idx = [MOTOR_JOINTS.index(j) for j in CHECKED_MOTORS]
    limit = np.array([peak_rating[j] for j in CHECKED_MOTORS])

    def ok(s):
        tau = robot.motor_torques(q, qd * math.sqrt(s), qdd * s)[:, idx]
        return bool(np.all(np.max(np.abs(tau), axis=0) <= limit))

    if ok(s_max):
        return s_max
    lo, hi = 0.0, s_max
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo
