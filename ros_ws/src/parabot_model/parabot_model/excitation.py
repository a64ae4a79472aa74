"""
Exciting trajectories for the identification: periodic Fourier series in the motor joints (pure).

Swevers et al.'s finite Fourier series, per motor joint k, fundamental w = 2 pi / period_s::

    q_k(t)  = q0_k + sum_l [ a_kl / (w l) sin(w l t) - b_kl / (w l) (cos(w l t) - 1) ]
    qd_k(t) = sum_l [ a_kl cos(w l t) + b_kl sin(w l t) ]
    qdd_k(t) = sum_l w l [ -a_kl sin(w l t) + b_kl cos(w l t) ]

so q(0) = q(period) = q0 (the start pose); sum_l a_kl = 0 and sum_l l b_kl = 0 make it start and
end at rest (qd = qdd = 0), enforced by projecting the coefficients (:func:`at_rest`). The
coefficients are optimised (:func:`optimise`) for the condition number of the base regressor
(regressor.py) on samples of one period, under the joint position limits and the parallelogram
range (limits.within_limits, with a margin), the velocity and acceleration limits and the
drives' peak torque of the model (a fraction of each), by a penalty on the violations and
scipy's L-BFGS-B; cond(W) before and after is returned. A period plays as a
trajectory.SampledPlan (:meth:`Fourier.plan`), repeated ``periods`` times.
"""

from dataclasses import dataclass
import math
import time
from typing import Callable, Optional, Tuple

import numpy as np

from .description import MOTOR_JOINTS
from .limits import within_limits
from .trajectory import SampledPlan

LIMIT_FRACTION = 0.8        # of the velocity, acceleration and peak torque limits
POSITION_MARGIN_RAD = 0.05  # inside the joint limits and the parallelogram range
DENSE_SAMPLES = 1000        # the optimum is checked on this many samples of a period


@dataclass(frozen=True)
class Fourier:
    """A Fourier excitation: q0 (4,), a, b (4, L) rad/s, period_s, periods played."""

    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray
    period_s: float
    periods: int = 1

    @property
    def duration_s(self) -> float:
        return self.period_s * self.periods

    def sample(self, t) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, qd, qdd (N, 4) at times t (N,) s."""
        t = np.asarray(t, dtype=float)
        w = 2.0 * math.pi / self.period_s
        L = self.a.shape[1]
        wl = w * np.arange(1, L + 1)                         # (L,)
        arg = t[:, None] * wl[None, :]                       # (N, L)
        s, c = np.sin(arg), np.cos(arg)
        q = self.q0 + s @ (self.a / wl).T - (c - 1.0) @ (self.b / wl).T
        qd = c @ self.a.T + s @ self.b.T
        qdd = (-s * wl) @ self.a.T + (c * wl) @ self.b.T
        return q, qd, qdd

    def plan(self, rate_hz: float = 100.0) -> SampledPlan:
        """Return the excitation as a SampledPlan sampled at rate_hz (quintic Hermite between)."""
        n = int(math.ceil(self.duration_s * rate_hz))
        t = np.linspace(0.0, self.duration_s, n + 1)
        q, qd, qdd = self.sample(t)
        qd[-1] = 0.0
        qdd[-1] = 0.0
        return SampledPlan(t, q, qd, qdd, profile='excitation')

    def as_dict(self) -> dict:
        return {'q0': self.q0.tolist(), 'a': self.a.tolist(), 'b': self.b.tolist(),
                'period_s': self.period_s, 'periods': self.periods}


def at_rest(a: np.ndarray, b: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Project the coefficients on sum_l a_kl = 0 and sum_l l b_kl = 0 (start/end at rest)."""
    L = a.shape[1]
    ones = np.ones(L) / math.sqrt(L)
    ls = np.arange(1, L + 1, dtype=float)
    ls /= np.linalg.norm(ls)
    return a - np.outer(a @ ones, ones), b - np.outer(b @ ls, ls)


@dataclass(frozen=True)
class ExcitationResult:
    """The optimised excitation, cond(W) of the start and the optimum, and a feasibility note."""

    excitation: Fourier
    cond_initial: float
    cond_optimised: float
    violation: float          # 0 when every limit holds on the samples
    evaluations: int
    seconds: float


def _limits(robot):
    lim = [robot.description.limits[j] for j in MOTOR_JOINTS]
    return (np.array([x.velocity for x in lim]), np.array([x.acceleration for x in lim]),
            np.array([x.lower for x in lim]), np.array([x.upper for x in lim]))


def violation(robot, q, qd, qdd, tau=None) -> float:
    """
    Return the sum of the squared relative limit violations of samples (0 when feasible).

    Positions (with POSITION_MARGIN_RAD) and the parallelogram range, LIMIT_FRACTION of the
    velocity, acceleration and peak torque limits (tau: the model's torques of the samples).
    """
    vmax, amax, lo, hi = _limits(robot)
    pmin, pmax = robot.description.parallelogram_range
    m = POSITION_MARGIN_RAD
    psi = q[:, 1] - q[:, 2]
    v = 0.0
    v += np.sum(np.maximum(0.0, lo + m - q) ** 2) + np.sum(np.maximum(0.0, q - hi + m) ** 2)
    v += np.sum(np.maximum(0.0, pmin + m - psi) ** 2)
    v += np.sum(np.maximum(0.0, psi - pmax + m) ** 2)
    v += np.sum(np.maximum(0.0, np.abs(qd) / (LIMIT_FRACTION * vmax) - 1.0) ** 2)
    v += np.sum(np.maximum(0.0, np.abs(qdd) / (LIMIT_FRACTION * amax) - 1.0) ** 2)
    if tau is not None:
        peak = robot.dynamics.peak_torque
        v += np.sum(np.maximum(0.0, np.abs(tau) / (LIMIT_FRACTION * peak) - 1.0) ** 2)
    return float(v)


def initial(robot, harmonics: int = 5, period_s: float = 10.0, seed: int = 0,
            amplitude: float = 0.3) -> Fourier:
    """Return a random start (at rest at the robot's home), scaled down until limits hold."""
    rng = np.random.default_rng(seed)
    vmax = _limits(robot)[0]
    a = rng.normal(size=(4, harmonics)) * vmax[:, None] * amplitude / math.sqrt(harmonics)
    b = rng.normal(size=(4, harmonics)) * vmax[:, None] * amplitude / math.sqrt(harmonics)
    a, b = at_rest(a, b)
    q0 = np.asarray(robot.home, dtype=float)
    ex = Fourier(q0, a, b, period_s)
    for _ in range(40):
        q, qd, qdd = ex.sample(np.linspace(0.0, period_s, 200))
        if violation(robot, q, qd, qdd, robot.motor_torques(q, qd, qdd)) == 0.0 \
                and bool(np.all(within_limits(robot.description, q))):
            return ex
        ex = Fourier(q0, 0.8 * ex.a, 0.8 * ex.b, period_s)
    raise ValueError('no feasible start for the excitation (limits too tight?)')


def condition_number(robot, base, ex: Fourier, n_samples: int = 150, regressor=None) -> float:
    """Return cond of the base regressor stacked over n_samples of one period."""
    from .regressor import Regressor
    reg = regressor or Regressor(robot)
    t = np.linspace(0.0, ex.period_s, n_samples, endpoint=False)
    Wb = base.columns(reg.matrix(*ex.sample(t))).reshape(-1, base.count)
    return float(np.linalg.cond(Wb))


def optimise(robot, base, start: Fourier, n_samples: int = 120, max_iter: int = 30,
             time_budget_s: float = 60.0, penalty: float = 1e3,
             progress: Optional[Callable[[str], None]] = None,
             max_evaluations: Optional[int] = None) -> ExcitationResult:
    """
    Minimise log cond(W_base) over the Fourier coefficients, under the limits (module doc).

    L-BFGS-B on the free coefficients (the projection at_rest inside), stopped after max_iter
    iterations, max_evaluations or once time_budget_s has passed (checked at every
    evaluation); returns the best feasible point met (the start if none), scaled down by 2 %
    steps until the limits hold on DENSE_SAMPLES samples of a period as well.
    """
    from scipy.optimize import minimize
    from .regressor import Regressor
    reg = Regressor(robot)
    t = np.linspace(0.0, start.period_s, n_samples, endpoint=False)
    shape = start.a.shape
    n = start.a.size
    t0 = time.monotonic()
    best = {'f': math.inf, 'x': None, 'cond': math.inf}

    class _Stop(Exception):
        pass

    count = [0]

    def unpack(x):
        a, b = at_rest(x[:n].reshape(shape), x[n:].reshape(shape))
        return Fourier(start.q0, a, b, start.period_s, start.periods)

    def cost(x):
        if best['x'] is not None and (time.monotonic() - t0 > time_budget_s or (
                max_evaluations is not None and count[0] >= max_evaluations)):
            raise _Stop
        count[0] += 1
        ex = unpack(x)
        q, qd, qdd = ex.sample(t)
        tau = robot.motor_torques(q, qd, qdd)
        v = violation(robot, q, qd, qdd, tau)
        Wb = base.columns(reg.matrix(q, qd, qdd)).reshape(-1, base.count)
        c = float(np.linalg.cond(Wb))
        f = math.log(c) + penalty * v
        if v == 0.0 and f < best['f']:
            best.update(f=f, x=x.copy(), cond=c)
        return f

    def callback(xk):
        if progress is not None:
            progress(f'excitation: cond(W) {best["cond"]:.1f} after {count[0]} evaluations')
        if time.monotonic() - t0 > time_budget_s:
            raise _Stop

    x0 = np.concatenate([start.a.ravel(), start.b.ravel()])
    cond0 = condition_number(robot, base, start, n_samples, reg)
    cost(x0)
    try:
        minimize(cost, x0, method='L-BFGS-B', callback=callback,
                 options={'maxiter': max_iter, 'eps': 1e-4})
    except _Stop:
        pass
    x = best['x'] if best['x'] is not None else x0
    ex = unpack(x)
    # the limits held on the optimiser's samples: make sure they hold between them too
    dense = np.linspace(0.0, start.period_s, DENSE_SAMPLES)
    for _ in range(50):
        q, qd, qdd = ex.sample(dense)
        v = violation(robot, q, qd, qdd, robot.motor_torques(q, qd, qdd))
        if v == 0.0:
            break
        ex = Fourier(ex.q0, 0.98 * ex.a, 0.98 * ex.b, ex.period_s, ex.periods)
    return ExcitationResult(ex, cond0, condition_number(robot, base, ex, n_samples, reg), v,
                            count[0], time.monotonic() - t0)


def save(result: ExcitationResult, path, seed: int) -> None:
    """Write the optimised excitation as YAML (what make identify plays)."""
    import yaml
    ex = result.excitation
    text = ('# parabot excitation for the identification: a Fourier series per motor joint\n'
            '# (parabot_model.excitation), q0 = home, a and b in rad/s, motor order joint1,\n'
            '# joint2, joint5, joint4. Optimised by `python -m parabot_model.excitation`:\n'
            f'# cond(W) of the base regressor {result.cond_initial:.1f} (start, seed {seed}) -> '
            f'{result.cond_optimised:.1f} ({result.evaluations} evaluations).\n')
    data = {'period_s': float(ex.period_s), 'q0': [float(x) for x in ex.q0],
            'a': [[float(x) for x in row] for row in ex.a],
            'b': [[float(x) for x in row] for row in ex.b],
            'seed': int(seed), 'cond_initial': float(result.cond_initial),
            'cond_optimised': float(result.cond_optimised)}
    from pathlib import Path
    Path(path).write_text(text + yaml.safe_dump(data, sort_keys=False))


def load(path, periods: int = 1) -> Tuple[Fourier, dict]:
    """Read an excitation written by save(): (Fourier, the raw mapping). ValueError if bad."""
    import yaml
    from pathlib import Path
    raw = yaml.safe_load(Path(path).read_text())
    try:
        a, b = np.array(raw['a'], dtype=float), np.array(raw['b'], dtype=float)
        q0 = np.array(raw['q0'], dtype=float)
        period = float(raw['period_s'])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f'{path}: not an excitation file ({exc!r})') from None
    if a.shape != b.shape or a.ndim != 2 or a.shape[0] != 4 or q0.shape != (4,) \
            or not period > 0.0 or not (np.isfinite(a).all() and np.isfinite(b).all()):
        raise ValueError(f'{path}: a, b must be 4 x L, q0 4 values, period_s > 0')
    a, b = at_rest(a, b)
    return Fourier(q0, a, b, period, periods), raw


def main(argv=None):
    """Optimise an excitation and write it: python -m parabot_model.excitation OUT.yaml."""
    import argparse
    from .regressor import base_parameters
    from .robot import load_robot
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument('out')
    p.add_argument('--config', default=None)
    p.add_argument('--period-s', type=float, default=8.0)
    p.add_argument('--harmonics', type=int, default=5)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--budget-s', type=float, default=120.0)
    args = p.parse_args(argv)
    robot = load_robot(args.config)
    base = base_parameters(robot)
    start = initial(robot, args.harmonics, args.period_s, args.seed)
    res = optimise(robot, base, start, max_iter=200, time_budget_s=args.budget_s,
                   progress=lambda text: print(text, flush=True))
    print(f'cond(W) {res.cond_initial:.1f} -> {res.cond_optimised:.1f} ({res.evaluations} '
          f'evaluations, {res.seconds:.1f} s)')
    save(res, args.out, args.seed)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
